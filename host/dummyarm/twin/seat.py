"""Where `identify --twin` seats the subject: so that the robot reaches the whole motion asked.

A lab seats the subject (or places the robot) so that the robot reaches the grasp, the lift and,
for `identify --3d`, the sideways sweep. The host does not know the seat (identify/ plans from the
grasp it is given), so the twin does what the lab does: before anything moves, it checks the
motion kinematically, from the arm it simulates and the protocol the operator asked for, and
moves the subject where the robot has room:

- the grasp on the ring of the resting arm (the robot's posture there is the seat's choice too,
  as a lab's operator hand-guides the robot onto the ring);
- eq. 3's line from that grasp (the host plans it, and refuses a line a joint cannot follow);
- the lift the active motion makes: the forearm turning about its resting elbow, then the humerus
  rising, with the impedance set point up to the host's force budget over the stiffness above the
  arm (the spring's lead that carries its weight, `identify.active`);
- with `--3d`, the sweep from there: that set point turned about the vertical through the shoulder
  by the asked angle, towards the asked side (`identify.sweep`), fast enough within the speed
  limit that the sweep does not starve near the end of the robot's reach.

Each pose is solved by the host's own IK (`identify.ik`, the posture held in its null space, each
pose from the last); the seat's margin is the least distance of any joint from its limit, and of
the elbow (A4) from stretched, over them all. The seat tried first is the usual one
(`mjcf.IDENTIFY_SHOULDER_XY_M`); where it lacks the margin, a grid of places on either side of the
robot is searched for the largest one (coarse, then finer about the best). No place with the
margin: a one-line error naming the posture, before any port opens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.arm.frame import frame_at_grasp
from dummyarm.errors import DummyarmError
from dummyarm.identify import ik
from dummyarm.identify.active import A4_MARGIN_DEG, FORCE_BUDGET_N
from dummyarm.identify.path import line_poses
from dummyarm.params import HardwareParams
from dummyarm.robot import kinematics, lbr_application
from dummyarm.robot.kinematics import JOINT_LIMITS_RAD, TcpTransform
from dummyarm.twin import mjcf

# every joint this far from its limit (2 deg beyond the host's IK, which refuses at 3), and A4 this
# far from where the active motion finds a set point out of the robot's reach (A4_MARGIN_DEG from
# stretched); 300/200 at abduction 0 has 5.5 deg with the arm along the robot's x axis
MARGIN_DEG = 5.0
# the sweep's slowest rate within the speed limits along its way (deg/s at the host's rate share):
# slower than this, a posture near the end of the robot's reach would starve it (identify.sweep)
SWEEP_RATE_MIN_DEG_S = 0.5
RATE_SHARE = 0.95  # identify.sweep's share of the limit
# the lift the check follows: the forearm turns to ELBOW_DEG about its resting elbow (phase A
# hands over at 45 deg at the latest, the runs at 20-35), then the humerus rises to LIFT_DEG with
# it (an abducted arm's lift ran to 61 deg before its sweep); the sweep is checked from every
# SWEEP_EVERY-th pose of the humerus' rise
ELBOW_DEG = 35.0
LIFT_DEG = 55.0
LIFT_POSES = 12
SWEEP_EVERY = 3
SWEEP_POSES = 5
LINE_POSES = 21
LEAD_M = FORCE_BUDGET_N / lbr_application.STIFFNESS_N_M[2]  # the set point above the arm at the budget
# the grid searched where the usual seat lacks the margin: the shoulder's (x, |y|) in m, the robot
# on either side of the arm
GRID_X_M = (-0.30, 0.40)
GRID_ABS_Y_M = (0.30, 0.80)
GRID_STEP_M = 0.10
FINE_STEP_M = 0.05
HEADING_DEG = 15.0
REFINE_WITHIN_DEG = 3.0
REFINE_BEST = 3
# the robot's posture IK starts from at the grasp: the tool pointing down over the dummy's side,
# A1 towards it (the robot's right, -y, or its left)
IK_SEED_RAD = np.array([-1.57, 0.9, 0.0, -1.3, 0.0, 0.9, -1.57])


@dataclass(frozen=True)
class Seat:
    """Where the shoulder's flexion axis stands on the table, and how the robot grasps from there."""

    shoulder_xy_m: tuple[float, float]
    heading_rad: float  # the subject turned about the vertical (0: the arm at rest along -x at abduction 0)
    robot_q_rad: np.ndarray  # the robot's joints at the grasp (the twin's IK starts here)
    margin_deg: float  # the least joint margin over the motion checked
    binding: str  # which part of the motion sets that margin
    moved: bool  # False: the usual seat had the margin

    def describe(self) -> dict:
        return {
            "shoulder_xy_m": [round(v, 3) for v in self.shoulder_xy_m],
            "heading_deg": round(math.degrees(self.heading_rad), 1) + 0.0,  # no "-0"
            "margin_deg": round(self.margin_deg, 1),
            "binding": self.binding,
            "moved": self.moved,
        }


@dataclass(frozen=True)
class Motion:
    """The motion to check, for a shoulder mount at the table's origin (world frame)."""

    grasp: np.ndarray  # 4x4: the ring of the resting arm, where the gripper takes it
    shoulder_m: np.ndarray  # the flexion axis's point at rest (the sweep's pivot)
    lift: list[np.ndarray]  # the commanded grasp poses of the lift, in order
    sweep_from: list[int]  # indices of `lift` the sweep is checked from
    sweep_rad: float  # signed, about the world's +z (S's ẑ): + towards +y of S; 0: no sweep


def motion(
    params: HardwareParams, abduction_rad: float, rotation_rad: float, sweep_deg: float | None
) -> Motion:
    """The grasp, the lift and the sweep for the dummy of `params` in its posture, at the origin."""
    model = mujoco.MjModel.from_xml_string(mjcf.scene(params, (0.0, 0.0)))
    data = mujoco.MjData(model)
    adr = [model.joint(j.name).qposadr[0] for j in params.joints[:4]]
    ring, shoulder = model.site("ring").id, model.site("shoulder").id
    lowest = math.radians(params.joints[2].range_deg[0])
    q1_rest, q2_rest = mjcf.layout(params, (0.0, 0.0)).rest_guess_rad(lowest)

    def pose(q1: float, q2: float) -> np.ndarray:
        data.qpos[:] = 0.0
        data.qpos[adr] = (abduction_rad, rotation_rad, q1, q2)
        mujoco.mj_kinematics(model, data)
        out = np.eye(4)
        out[:3, 3], out[:3, :3] = data.site_xpos[ring], data.site_xmat[ring].reshape(3, 3)
        return out

    grasp = pose(q1_rest, q2_rest)
    pivot = data.site_xpos[shoulder].copy()
    elbow = math.radians(ELBOW_DEG)
    lift = [pose(q1_rest, q2) for q2 in np.linspace(q2_rest, elbow, LIFT_POSES // 2)]
    turned = len(lift)
    lift += [pose(q1, elbow) for q1 in np.linspace(q1_rest, math.radians(LIFT_DEG), LIFT_POSES)[1:]]
    for i, p in enumerate(lift):  # the spring's lead grows as the arm's weight comes onto the grasp
        p[2, 3] += LEAD_M * min(1.0, i / 3)
    # a turn about +z takes S's x̂ (along the forearm, away from the shoulder) towards ŷ = ẑ × x̂
    sweep_rad = 0.0 if sweep_deg is None else math.radians(sweep_deg)
    return Motion(grasp, pivot, lift, list(range(turned - 1, len(lift), SWEEP_EVERY)), sweep_rad)


def turned(m: Motion, heading_rad: float) -> Motion:
    """`m` with the subject seated turned by `heading_rad` about the mount's vertical."""
    if not heading_rad:
        return m
    origin = np.zeros(3)
    return Motion(
        _about_vertical(m.grasp, origin, heading_rad),
        _about_vertical(np.eye(4), origin, heading_rad)[:3, :3] @ m.shoulder_m,
        [_about_vertical(p, origin, heading_rad) for p in m.lift],
        m.sweep_from,
        m.sweep_rad,
    )


def _about_vertical(pose: np.ndarray, pivot_m: np.ndarray, angle_rad: float) -> np.ndarray:
    turn = Rotation.from_rotvec(angle_rad * np.array([0.0, 0.0, 1.0])).as_matrix()
    out = pose.copy()
    out[:3, 3] = pivot_m + turn @ (pose[:3, 3] - pivot_m)
    out[:3, :3] = turn @ pose[:3, :3]
    return out


def joint_margin_deg(q: np.ndarray) -> float:
    """The least distance (deg) of any joint from its limit, and of A4 from where the active
    motion calls a set point out of the robot's reach (A4_MARGIN_DEG from stretched)."""
    limits_deg = np.degrees(np.min(JOINT_LIMITS_RAD - np.abs(q)))
    return float(min(limits_deg, abs(math.degrees(q[3])) - A4_MARGIN_DEG))


def sweep_rate_deg_s(q: np.ndarray, pose: np.ndarray, pivot_m: np.ndarray, tcp: TcpTransform) -> float:
    """The sweep's fastest rate at `q` with every joint within RATE_SHARE of the 2.5 % limit."""
    axis = np.array([0.0, 0.0, 1.0])
    twist = np.concatenate([np.cross(axis, pose[:3, 3] - pivot_m), axis])
    per_rad = np.abs(np.linalg.lstsq(kinematics.jacobian(q, tcp), twist, rcond=None)[0])
    limit = lbr_application.SPEED_FRACTION * np.asarray(lbr_application.MAX_SPEED_RAD_S)
    return math.degrees(float(np.min(RATE_SHARE * limit / np.maximum(per_rad, 1e-9))))


# The LBR iiwa 7's reach, to skip places IK need not try: its shoulder (A2) above the base, the
# upper arm and forearm (A2-A4, A4-A6) and the wrist centre (A6) to the TCP along the tool axis
# (robot.kinematics' chain); the lateral offsets of its joints cancel to within REACH_SLACK_M.
A2_HEIGHT_M = 0.34
LINK_M = 0.40
WRIST_TO_TCP_M = 0.276
REACH_SLACK_M = 0.015


def reach_bound_deg(m: Motion, shoulder_xy_m: tuple[float, float]) -> float:
    """An upper bound (deg) on the seat's margin from the robot's reach alone: every pose's wrist
    centre's distance from A2 sets A4 (2 L cos(A4 / 2)), whose margin the seat's cannot exceed.
    Cheap: it orders and prunes the places the IK tries."""
    poses = np.array([m.grasp, *m.lift])
    wrists = poses[:, :3, 3] - WRIST_TO_TCP_M * poses[:, :3, 2] + np.array([*shoulder_xy_m, -A2_HEIGHT_M])
    distance = np.linalg.norm(wrists, axis=1)
    widest = np.clip((distance - REACH_SLACK_M) / (2 * LINK_M), -1.0, 1.0)
    narrowest = np.clip((distance + REACH_SLACK_M) / (2 * LINK_M), -1.0, 1.0)
    a4_least = np.degrees(2 * np.arccos(widest))  # the most stretched A4 the slack allows
    a4_most = np.degrees(2 * np.arccos(narrowest))
    limit = math.degrees(JOINT_LIMITS_RAD[3])
    return float(np.min(np.minimum(a4_least - A4_MARGIN_DEG, limit - a4_most)))


class _Short(Exception):
    """The motion fails the check here (or falls under the margin to beat)."""

    def __init__(self, where: str) -> None:
        super().__init__(where)
        self.where = where


def check(
    m: Motion, shoulder_xy_m: tuple[float, float], seed_rad: np.ndarray, beat_deg: float = -math.inf
) -> tuple[float, str, np.ndarray]:
    """(margin deg, the part that sets it, the robot's grasp joints) for the mount at `shoulder_xy_m`.

    A part the robot cannot follow (a pose out of reach, a joint within the host's 3 deg, a sweep
    that starves) gives -inf; the check stops as soon as the margin falls under `beat_deg`.
    """
    tcp = TcpTransform()
    shift = np.array([*shoulder_xy_m, 0.0])
    state = {"margin": math.inf, "where": ""}

    def solve(target: np.ndarray, seed: np.ndarray, posture: np.ndarray, where: str) -> np.ndarray:
        try:
            q = ik.solve(target, seed, posture, tcp)
        except DummyarmError:
            raise _Short(where) from None
        margin = joint_margin_deg(q)
        if margin < state["margin"]:
            state["margin"], state["where"] = margin, where
            if margin < beat_deg:
                raise _Short(where)
        return q

    def placed(pose: np.ndarray) -> np.ndarray:
        out = pose.copy()
        out[:3, 3] += shift
        return out

    if reach_bound_deg(m, shoulder_xy_m) < max(beat_deg, 0.0):
        return -math.inf, "the robot's reach", seed_rad
    grasp = placed(m.grasp)
    try:
        q0 = solve(grasp, seed_rad, seed_rad, "the grasp")
        position, quat = kinematics.pose_to_position_quaternion(grasp)
        q = q0
        for target in line_poses(grasp, frame_at_grasp(position, quat), np.linspace(0.0, 1.0, LINE_POSES)):
            q = solve(target, q, q0, "eq. 3's line")
        q, pivot = q0, m.shoulder_m + shift
        for i, pose in enumerate(m.lift):
            target = placed(pose)
            q = solve(target, q, q0, "the lift")
            if not m.sweep_rad or i not in m.sweep_from:
                continue
            qa = q
            for angle in np.linspace(0.0, m.sweep_rad, SWEEP_POSES + 1)[1:]:
                swept = _about_vertical(target, pivot, angle)
                qa = solve(swept, qa, q0, "the sweep")
                if sweep_rate_deg_s(qa, swept, pivot, tcp) < SWEEP_RATE_MIN_DEG_S:
                    raise _Short("the sweep (its rate starves at the robot's reach)")
    except _Short as short:
        return -math.inf, short.where, seed_rad
    return state["margin"], state["where"], q0


def _seed(shoulder_xy_m: tuple[float, float]) -> np.ndarray:
    """IK_SEED_RAD for a dummy on the robot's right (-y); mirrored (A1, A3, A5, A7) on its left."""
    if shoulder_xy_m[1] <= 0.0:
        return IK_SEED_RAD.copy()
    return IK_SEED_RAD * np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def _grid(step_m: float, about: tuple[float, float] | None = None) -> list[tuple[float, float]]:
    if about is None:
        xs = np.arange(GRID_X_M[0], GRID_X_M[1] + 1e-9, step_m)
        ys = np.arange(GRID_ABS_Y_M[0], GRID_ABS_Y_M[1] + 1e-9, step_m)
        return [(float(x), float(side * y)) for side in (-1.0, 1.0) for x in xs for y in ys]
    x0, y0 = about
    return [(x0 + dx, y0 + dy) for dx in (-step_m, 0.0, step_m) for dy in (-step_m, 0.0, step_m) if dx or dy]


def headings_rad(abduction_rad: float) -> list[float]:
    """The turns of the subject tried: none, and towards the robot's usual view of the arm (the
    abducted arm turned back by half and all of its abduction; one and two HEADING_DEG either
    way at abduction 0); a lab turns the chair as well."""
    if not abduction_rad:
        return [math.radians(d) for d in (0.0, -HEADING_DEG, HEADING_DEG, -2 * HEADING_DEG, 2 * HEADING_DEG)]
    return [0.0, -abduction_rad / 2.0, -abduction_rad]


def _search(m0: Motion, headings: list[float], start: tuple) -> tuple:
    """The best (margin, binding, grasp joints, place, heading) over the grid and `headings`."""
    # coarse: every place and heading, most promising first by the reach's bound, keeping those
    # within REFINE_WITHIN_DEG of the best so far; fine: about the REFINE_BEST best of them
    coarse = [start]
    places = [(heading, turned(m0, heading), xy) for heading in headings for xy in _grid(GRID_STEP_M)]
    bounds = [reach_bound_deg(m, xy) for _, m, xy in places]
    for k in np.argsort(bounds)[::-1]:
        heading, m, xy = places[k]
        top = max(c[0] for c in coarse)
        if bounds[k] < top - REFINE_WITHIN_DEG or bounds[k] < 0.0:
            break
        found = check(m, xy, _seed(xy), beat_deg=top - REFINE_WITHIN_DEG)
        if found[0] > -math.inf:
            coarse.append((*found, xy, heading))
    coarse.sort(key=lambda c: -c[0])
    best = coarse[0]
    for _, _, _, around, heading in coarse[:REFINE_BEST]:
        m = turned(m0, heading)
        for xy in _grid(FINE_STEP_M, around):
            found = check(m, xy, _seed(xy), beat_deg=best[0])
            if found[0] > best[0]:
                best = (*found, xy, heading)
    return best


def find_seat(
    params: HardwareParams,
    abduction_rad: float = 0.0,
    rotation_rad: float = 0.0,
    sweep_deg: float | None = None,
    usual_xy_m: tuple[float, float] = mjcf.IDENTIFY_SHOULDER_XY_M,
    heading_rad: float | None = None,
) -> Seat:
    """The seat for this arm, posture and motion (`sweep_deg`: `identify --3d`'s), else a one-line error.

    `heading_rad` fixes the subject's turn about the vertical (a lab's own chair, `--seat-turn-deg`):
    only the place is searched then, at that turn; None: the turn is the search's too."""
    m0 = motion(params, abduction_rad, rotation_rad, sweep_deg)
    if heading_rad is not None:
        return _seat_turned(params, m0, heading_rad, abduction_rad, rotation_rad, sweep_deg, usual_xy_m)
    margin, where, q0 = check(m0, usual_xy_m, _seed(usual_xy_m))
    if margin >= MARGIN_DEG:
        return Seat(usual_xy_m, 0.0, q0, margin, where, moved=False)
    start = (margin, where, q0, usual_xy_m, 0.0)
    # the subject turned back by its whole abduction first (at abduction 0: not turned), so that
    # the arm lies along the robot's x axis as the sagittal one does; then the other headings.
    # With the arm turned off that axis (300/200 at 40 deg turned by 20, 270/180 at 0 by 30) the
    # twin's humerus rolled 90 deg about its own axis during the lift, the forearm's pronation
    # undoing it at the ring, and the lift stopped on force: not understood yet, so avoided
    best = _search(m0, [-abduction_rad], start)
    if best[0] < MARGIN_DEG:
        best = _search(m0, headings_rad(abduction_rad), start)
    margin, where, q0, xy, heading = best
    if margin < MARGIN_DEG:
        _refuse(params, abduction_rad, rotation_rad, sweep_deg, f"usual seat: {where}")
    return Seat((round(xy[0], 3), round(xy[1], 3)), heading, q0, margin, where, moved=True)


def _seat_turned(
    params: HardwareParams,
    m0: Motion,
    heading_rad: float,
    abduction_rad: float,
    rotation_rad: float,
    sweep_deg: float | None,
    usual_xy_m: tuple[float, float],
) -> Seat:
    """The seat at the operator's turn: the usual place if it has the margin there, else the grid's best."""
    m = turned(m0, heading_rad)
    margin, where, q0 = check(m, usual_xy_m, _seed(usual_xy_m))
    if margin >= MARGIN_DEG:
        return Seat(usual_xy_m, heading_rad, q0, margin, where, moved=bool(heading_rad))
    margin, where, q0, xy, _ = _search(m0, [heading_rad], (margin, where, q0, usual_xy_m, heading_rad))
    if margin < MARGIN_DEG:
        turn = f"turned {math.degrees(heading_rad):+g} deg (--seat-turn-deg)"
        _refuse(params, abduction_rad, rotation_rad, sweep_deg, f"{turn}; at the usual place: {where}")
    return Seat((round(xy[0], 3), round(xy[1], 3)), heading_rad, q0, margin, where, moved=True)


def _refuse(
    params: HardwareParams, abduction_rad: float, rotation_rad: float, sweep_deg: float | None, why: str
) -> None:
    motion_asked = "the lift" if sweep_deg is None else f"the lift and a {sweep_deg:+g} deg sweep"
    raise DummyarmError(
        f"the twin has no seat for this arm ({params.l1_mm:g}/{params.l2_mm:g} mm) at abduction "
        f"{math.degrees(abduction_rad):g} deg, rotation {math.degrees(rotation_rad):g} deg where the "
        f"LBR reaches {motion_asked} with every joint {MARGIN_DEG:g} deg inside its limits "
        f"({why}): try another posture, sweep or turn"
    )
