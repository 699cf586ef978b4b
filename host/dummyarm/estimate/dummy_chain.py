"""The dummy's shoulder as it is built, for fit3d: three hinges on offset axes, not a ball.

The dummy's shoulder is a serial chain (hardware/layout.py, the CAD's and the twin's MJCF's one
source, params.toml): abduction about a vertical axis, then humeral rotation about a horizontal
axis along the humerus, then flexion about the lateral axis through the shoulder's point F. The
three axes do not meet: abduction's is ~36 mm behind F, rotation's ~32 mm below it. So a sweep
off the plane moves F (by the lever times the turn), and the elbow path lies on no sphere about
one fixed point, which is what the ball model (sphere.py) assumes.

The chain fixes how F moves with the joints, and the grasp fixes the joints: the elbow's hinge is
parallel to flexion's, so the flexion axis is the normal of the plane of humerus and forearm,
y_arm = u x h / |u x h| (u the forearm's axis, h = E - F the humerus, E = x_hG - l_h2 u, eq. 21),
and y_arm = Rz(a) Rx(r) y gives abduction a (which absorbs the base's heading about the vertical)
and rotation r. With them, F_i = F_0 + d_i, d_i the chain's displacement of F from the first
sample's. d_i depends on F through h, which moves F by a fraction lever / l_h1 of any change:
a fixed-point iteration converges in a few steps. Taking d_i out of the path, x_i - d_i, leaves
the ball model about F_0 (eq. 30 on a sphere) with the same unknowns (l_h1, l_h2, F_0), so every
check and interval of fit3d runs unchanged. To first order the radial residual does not see an
error of d_i: d moves F along y_arm, across the humerus.

Where the arm is (nearly) straight, u x h has no direction, and the plane's normal tilts by the
humerus's own uncertainty over the bend. There the forearm's turn shows the plane instead: as it
turns about the resting elbow (the active motion's first phase), u moves about the elbow's axis,
which is flexion's, and a roll of the humerus about its own axis, u's direction while straight,
does not move it, so y_arm = u x du / |u x du| over a window. That is where the humerus can roll
unseen by the grasp (the pronation undoing it at the ring): seated turned +30 deg in the twin's
old world-frame impedance it rolled 27 deg between 8 and 11 deg of elbow, and the plane's
normal, taken from the first sample bent 10 deg back to the start, put the shoulder 13 mm off.
Where neither shows the plane (the arm resting still), the joints are the nearest seen sample's
(the shoulder joints held by their friction). Joint angles are averaged over a few neighbouring
samples, weighted by |u x h|^2 (|u x du|^2 scaled to meet it at MIN_TURN): the joints move
slowly against the noise of one sample's normal.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from dummyarm.errors import DummyarmError

MIN_BEND = np.sin(np.radians(10.0))  # |u x h| below this: the plane of the arm is not seen
WINDOW_SHARE = 1.0 / 200.0  # the joints' average: this share of the samples each side
ITERATIONS = 4  # of the fixed point for d given (l_h1, l_h2, F_0)
# the forearm's turn over a window (2 x WINDOW_SHARE of the samples) that shows the arm's plane
# where it is straight: at least this, and TURN_NOISE times the turn its measured noise makes
MIN_TURN = np.radians(0.5)
TURN_WINDOWS = 3  # the turn's baseline, in windows each side: u's noise over a longer turn
HUMERUS_SHARE = 0.1
TURN_NOISE = 20.0
EARLY_BEND = np.sin(np.radians(20.0))  # the anchor's check: the rotation seen until the elbow bends this


@dataclass(frozen=True)
class ShoulderChain:
    """The dummy's shoulder axes in its assembly frame at the zero pose (mm; F at the origin,
    +x along the humerus, +z up): a point of the vertical abduction axis and of the rotation axis
    along +x."""

    abduction_mm: np.ndarray
    rotation_mm: np.ndarray

    def offsets_mm(self, a: np.ndarray, r: np.ndarray) -> np.ndarray:
        """(N, 3): F minus the abduction axis's point, for abduction a and rotation r (rad)."""
        v = -self.rotation_mm  # F - R0 at the zero pose, turned by the rotation about x
        rot = np.stack(
            (np.full_like(r, v[0]), v[1] * np.cos(r) - v[2] * np.sin(r), v[1] * np.sin(r) + v[2] * np.cos(r)),
            1,
        )
        w = rot + (self.rotation_mm - self.abduction_mm)
        ca, sa = np.cos(a), np.sin(a)
        return np.stack((ca * w[:, 0] - sa * w[:, 1], sa * w[:, 0] + ca * w[:, 1], w[:, 2]), 1)


def _axis_is(got: object, want: tuple[float, float, float], name: str) -> None:
    if not np.allclose(np.abs(np.asarray(got, float)), np.abs(np.asarray(want)), atol=1e-9):
        raise DummyarmError(
            f"the dummy's {name} axis is {got}, not along {want}: fit3d's chain does not apply"
        )


@functools.lru_cache(maxsize=4)
def dummy_chain(params_file: str | None = None) -> ShoulderChain:
    """The chain of the parameter file (params.load: the packaged one by default), via the CAD's layout."""
    from dummyarm import params
    from dummyarm.hardware.layout import key_dimensions

    joints = key_dimensions(params.load(params_file))["joints"]
    _axis_is(joints["shoulder_abduction"]["axis"], (0.0, 0.0, 1.0), "abduction")
    _axis_is(joints["shoulder_rotation"]["axis"], (1.0, 0.0, 0.0), "rotation")
    _axis_is(joints["shoulder_flexion"]["axis"], (0.0, 1.0, 0.0), "flexion")
    flexion = np.asarray(joints["shoulder_flexion"]["origin_mm"], float)
    if abs(flexion[0]) > 1e-9 or abs(flexion[2]) > 1e-9:
        raise DummyarmError("the dummy's flexion axis is not the assembly frame's origin")
    return ShoulderChain(
        np.asarray(joints["shoulder_abduction"]["origin_mm"], float),
        np.asarray(joints["shoulder_rotation"]["origin_mm"], float),
    )


def _windowed(values: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(weighted mean of `values` rows, total weight) over WINDOW_SHARE of the samples each side."""
    n = values.shape[0]
    k = int(np.ceil(WINDOW_SHARE * n))
    lo = np.clip(np.arange(n) - k, 0, n)
    hi = np.clip(np.arange(n) + k + 1, 0, n)
    c = np.vstack(
        (
            np.zeros((1, values.shape[1] + 1)),
            np.cumsum(np.column_stack((values * weights[:, None], weights)), 0),
        )
    )
    s = c[hi] - c[lo]
    total = s[:, -1]
    return s[:, :-1] / np.maximum(total, 1e-300)[:, None], total


def joint_angles(
    elbow_mm: np.ndarray, axis: np.ndarray, shoulder_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(abduction incl. heading, rotation) in rad per sample, from the plane of humerus and forearm."""
    a, r, _ = _joints_seen(elbow_mm, axis, shoulder_mm)
    return a, r


def forearm_turn(axis: np.ndarray, humerus: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(u x du per sample over TURN_WINDOWS windows each side; its norm where the humerus's
    direction h turned by at most HUMERUS_SHARE of it, else 0; the least norm that shows the
    plane; |dh| / |du|). Where the humerus turns a straight forearm with it (abduction, flexion)
    u x du tilts from the elbow's axis by up to that share; h only gates, so that a poor arm early
    in the fit does not steer the joints (taking dh out of du made the fit run off)."""
    n = axis.shape[0]
    k = int(np.ceil(TURN_WINDOWS * WINDOW_SHARE * n))
    idx = np.arange(n)
    ahead, behind = np.clip(idx + k, 0, n - 1), np.clip(idx - k, 0, n - 1)
    du = axis[ahead] - axis[behind]
    m = np.cross(axis, du)
    share = np.linalg.norm(humerus[ahead] - humerus[behind], axis=1) / np.maximum(
        np.linalg.norm(du, axis=1), 1e-12
    )
    turn = np.where(share <= HUMERUS_SHARE, np.linalg.norm(m, axis=1), 0.0)
    # u's noise from its second differences (sigma sqrt(6) each): a window's turn carries sqrt(2) sigma
    sigma = (
        float(np.median(np.linalg.norm(np.diff(axis, 2, axis=0), axis=1))) / np.sqrt(6.0) if n > 2 else 0.0
    )
    return m, turn, max(float(MIN_TURN), TURN_NOISE * np.sqrt(2.0) * sigma), share


def _joints_seen(
    elbow_mm: np.ndarray, axis: np.ndarray, shoulder_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`joint_angles` and, per sample, whether its window saw the arm's plane (else the joints
    are the nearest seen sample's)."""
    h = elbow_mm - shoulder_mm
    n = np.cross(axis, h / np.linalg.norm(h, axis=1)[:, None])
    bend = np.linalg.norm(n, axis=1)
    y = n / np.maximum(bend, 1e-12)[:, None]
    w = np.where(bend >= MIN_BEND, bend**2, 0.0)
    m, turn, min_turn, _ = forearm_turn(axis, h / np.linalg.norm(h, axis=1)[:, None])
    by_turn = (bend < MIN_BEND) & (turn >= min_turn)
    y[by_turn] = m[by_turn] / turn[by_turn, None]
    w[by_turn] = turn[by_turn] ** 2 / 2.0  # u's noise twice over against the plane's once
    if not np.any(w > 0.0):  # a straight arm throughout: no plane; the humerus's heading, no rotation
        seen = np.zeros(h.shape[0], bool)
        return np.unwrap(np.arctan2(h[:, 1], h[:, 0])), np.zeros(h.shape[0]), seen
    # the elbow bends one way only (0-145 deg): a sample bent the other way against the mean (an arm
    # the fit has not found yet) keeps the lateral axis the arm's own, not turned by 180 deg
    mean = (y * w[:, None]).sum(axis=0)
    y = y * np.where(y @ mean < 0.0, -1.0, 1.0)[:, None]
    y, total = _windowed(y, w)
    seen = np.flatnonzero(total > 0.0)
    nearest = seen[np.clip(np.searchsorted(seen, np.arange(h.shape[0])), 0, seen.size - 1)]
    prev = seen[np.clip(np.searchsorted(seen, np.arange(h.shape[0])) - 1, 0, seen.size - 1)]
    pick = np.where(
        np.abs(prev - np.arange(h.shape[0])) < np.abs(nearest - np.arange(h.shape[0])), prev, nearest
    )
    # the resting start takes the window a window on from the first seen, all of it seen
    k = int(np.ceil(WINDOW_SHARE * h.shape[0]))
    pick[: seen[0]] = seen[min(int(np.searchsorted(seen, seen[0] + k)), seen.size - 1)]
    y = y[np.where(total > 0.0, np.arange(h.shape[0]), pick)]
    y = y / np.linalg.norm(y, axis=1)[:, None]
    return np.arctan2(-y[:, 0], y[:, 1]), np.arcsin(np.clip(y[:, 2], -1.0, 1.0)), total > 0.0


def displacement_mm(
    chain: ShoulderChain,
    xyz_mm: np.ndarray,
    axis: np.ndarray,
    theta: np.ndarray,
) -> np.ndarray:
    """(N, 3) d_i = F_i - F_0: how far the chain has moved the shoulder's point since sample 0,
    for the arm theta = (l_h1, l_h2, F_0 x, y, z)."""
    elbow = xyz_mm - theta[1] * axis
    d = np.zeros_like(xyz_mm)
    for _ in range(ITERATIONS):
        a, r = joint_angles(elbow, axis, theta[2:5] + d)
        o = chain.offsets_mm(a, r)
        d = o - o[0]
    return d


def anchor_allowance_mm(
    chain: ShoulderChain,
    xyz_mm: np.ndarray,
    axis: np.ndarray,
    theta: np.ndarray,
    shoulder_radius_mm: float,
) -> tuple[float, str | None]:
    """(how far the shoulder's point at the path's start may lie from fit3d's, mm; why, or None).

    The shoulder is reported at sample 0, its joints the anchor of every d_i: an error of the
    anchor's rotation moves F_0 by the rotation's lever times it, and no residual tells. Where the
    arm rests straight, the anchor is the first seen window's:
    - the forearm's turn (`forearm_turn`): its axis tilts from the elbow's by up to the humerus's
      share of the turn (abduction drifting as the forearm turns), and by u's noise over the turn;
    - else the plane's normal, first seen bent MIN_BEND: the humerus may have rolled before
      (the pronation undoing it at the ring). The path shows how far the rotation travels as the
      plane comes into view (to EARLY_BEND), which a humerus held by its friction does not and a
      rolling one did (seated turned in the twin's old world-frame impedance, 27 deg); that is
      taken as what it may have rolled unseen. The plane's normal itself tilts by the humerus's
      direction, known to within the shoulder's radius over l_h1, over the bend."""
    elbow = xyz_mm - theta[1] * axis
    d = displacement_mm(chain, xyz_mm, axis, theta)
    a, r, seen = _joints_seen(elbow, axis, theta[2:5] + d)
    if not seen.any():
        return 0.0, None
    h = elbow - (theta[2:5] + d)
    hu = h / np.linalg.norm(h, axis=1)[:, None]
    bend = np.linalg.norm(np.cross(axis, hu), axis=1)
    a0, r0 = a[:1], r[:1]
    lever = np.linalg.norm(chain.offsets_mm(a0, r0 + 1e-3) - chain.offsets_mm(a0, r0)) / 1e-3  # mm/rad
    tilt = np.arcsin(min(1.0, shoulder_radius_mm / max(float(theta[0]), 1e-9)))
    if bend[0] >= MIN_BEND:  # the anchor itself is seen bent
        return float(lever * tilt / bend[0]), None
    first = int(np.argmax(seen))
    _, turn, min_turn, share = forearm_turn(axis, hu)
    k = int(np.ceil(WINDOW_SHARE * axis.shape[0]))
    source = np.arange(first, min(first + 2 * k + 1, axis.shape[0]))  # the anchor's window
    source = source[(bend[source] < MIN_BEND) & (turn[source] >= min_turn)]
    if source.size:  # the forearm's turn showed the plane at the start: weighted as the joints are
        w = turn[source] ** 2
        sigma = min_turn / TURN_NOISE  # u's noise over a turn, sqrt(2) sigma (forearm_turn)
        bias = float(np.sum(w * np.arctan(share[source])) / w.sum())
        noise = 2.0 * float(np.sqrt(np.sum((w * sigma / turn[source]) ** 2)) / w.sum())
        return float(lever * np.sin(min(bias + noise, np.pi / 2))), None
    conditioning = lever * tilt / max(float(bend[first]), MIN_BEND)
    later = np.flatnonzero(bend[first:] >= EARLY_BEND)
    early = slice(first, first + (int(later[0]) if later.size else bend.size))
    roll = float(np.max(np.abs(r[early][seen[early]] - r0[0]), initial=0.0))
    moved = chain.offsets_mm(np.full(1, a0[0]), np.array([r0[0] + roll])) - chain.offsets_mm(a0, r0)
    travel = float(np.linalg.norm(moved))
    why = None
    if travel > conditioning:
        why = (
            f"the humerus rotation travels {np.degrees(roll):.0f} deg where the grasp shows it; "
            "it may have rolled as far while the elbow was straight, unseen"
        )
    return float(np.hypot(travel, conditioning)), why
