"""fit3d's shoulder where the humerus rolls while the elbow is straight (estimate/dummy_chain.py's
anchor): the path is the twin's MJCF under MuJoCo's forward kinematics, seated turned +30 deg, with
the joints the twin's world-frame impedance gave it there (docs/identify.md): as the forearm turns
about the resting elbow, the humerus rolls 27 deg about its own axis and the pronation undoes it at
the ring before the elbow bends 10 deg, then the roll relaxes to a few degrees through the lift and
the sweep. The grasp cannot show the roll, the shoulder's point at the start moves by the rotation
axis's lever times it, and fit3d, reading the joints from 10 deg of bend back to the start, flagged
a shoulder 11 mm off determined."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from dummyarm.arm.path import GraspPath3D
from dummyarm.estimate import estimate

from tests.support.dummy_scene import dummy_scene

N = 1500
HEADING_DEG = 30.0


def _joints(roll_deg: float, rotation_deg: float = 0.0) -> np.ndarray:
    """(N, 5) abduction, rotation, flexion, elbow, pronation (rad), as the turned twin's run went:
    the forearm turns to 28 deg about the resting elbow, rolling the humerus by `roll_deg` between
    8 and 11 deg of elbow (pronation against it), the roll relaxes to a third of it by 25 deg;
    the humerus lifts to 45 deg, then the arm sweeps 15 deg sideways."""
    s = np.linspace(0.0, 3.0, N)
    turn, lift, sweep = np.clip(s, 0, 1), np.clip(s - 1, 0, 1), np.clip(s - 2, 0, 1)
    elbow = 28.0 * turn
    rolled = np.interp(elbow, [0.0, 8.0, 11.0, 25.0, 28.0], [0.0, 0.0, 1.0, 1.0 / 3.0, 1.0 / 3.0])
    roll = roll_deg * rolled * (1.0 - 0.6 * lift)
    straight = np.interp(elbow, [0.0, 11.0, 25.0], [1.0, 1.0, 0.0])  # pronation undoes it at the ring
    q = np.column_stack(
        (
            15.0 * sweep,
            rotation_deg + roll,
            -10.0 + 55.0 * lift,
            elbow,
            -roll * straight,
        )
    )
    return np.radians(q)


def turned_path(
    l1_mm: float, l2_mm: float, roll_deg: float, noise_deg: float = 0.02, seed: int = 0
) -> tuple[GraspPath3D, np.ndarray]:
    """(3D path in S with 0.05 mm and `noise_deg` of noise, the shoulder's point at the start in S)."""
    model, data = dummy_scene(l1_mm, l2_mm, HEADING_DEG)
    q = _joints(roll_deg)
    ring, axis = np.empty((N, 3)), np.empty((N, 3))
    shoulder = None
    for i in range(N):
        data.qpos[:5] = q[i]
        mujoco.mj_kinematics(model, data)
        ring[i] = data.site("ring").xpos
        axis[i] = data.site("ring").xmat.reshape(3, 3)[:, 0]  # the forearm's axis, elbow -> hand
        if shoulder is None:
            shoulder = data.site("shoulder").xpos.copy()
    # S as arm/frame.py sets it at the grasp: x the forearm's axis made horizontal, z up
    x_hat = axis[0] * np.array([1.0, 1.0, 0.0])
    x_hat /= np.linalg.norm(x_hat)
    rows = np.vstack((x_hat, np.cross([0.0, 0.0, 1.0], x_hat), [0.0, 0.0, 1.0]))
    xyz = (ring - ring[0]) @ rows.T * 1000.0
    sh = (shoulder - ring[0]) @ rows.T * 1000.0
    axis = axis @ rows.T
    rng = np.random.default_rng(seed)
    xyz = xyz + rng.normal(0.0, 0.05, xyz.shape)
    axis = axis + rng.normal(0.0, np.radians(noise_deg), axis.shape)
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    return GraspPath3D(np.arange(N) * 0.05, xyz, axis), sh


def _shoulder_error_mm(r, shoulder: np.ndarray) -> float:
    return float(np.linalg.norm(np.array([r.shoulder_x_mm, r.shoulder_y_mm, r.shoulder_z_mm]) - shoulder))


@pytest.mark.parametrize(("l1", "l2"), [(300.0, 200.0), (270.0, 180.0)])
def test_the_forearms_turn_shows_a_roll_while_the_elbow_is_straight(l1: float, l2: float) -> None:
    """The plane's normal is taken from 10 deg of bend; before, the forearm's turn about the
    resting elbow shows the elbow's axis, rolled. Without it, this shoulder came out 11 mm off and
    flagged determined."""
    path, shoulder = turned_path(l1, l2, roll_deg=27.0)
    r = estimate(path, "fit3d")
    err = _shoulder_error_mm(r, shoulder)
    assert err < 1.5
    assert r.shoulder_determined and r.diagnostics["shoulder_radius_mm"] >= err
    assert abs(r.l1_mm - l1) < 1.0 and abs(r.l2_mm - l2) < 0.5


@pytest.mark.parametrize(("l1", "l2"), [(300.0, 200.0), (270.0, 180.0)])
def test_a_roll_no_turn_can_show_leaves_the_shoulder_undetermined(l1: float, l2: float) -> None:
    """At the issue's 0.1 deg of orientation noise the forearm's turn while straight is within
    the noise: the roll is unseen, the shoulder 11 mm off, and fit3d must not call it determined
    (it did)."""
    path, shoulder = turned_path(l1, l2, roll_deg=27.0, noise_deg=0.1)
    r = estimate(path, "fit3d")
    assert _shoulder_error_mm(r, shoulder) > 5.0  # the roll moved the shoulder's point, unseen
    assert not r.shoulder_determined
    assert "rolled" in r.flags["shoulder"].reason
    for name, truth in (("l1", l1), ("l2", l2)):  # the lengths are not flagged beyond their error
        if r.flags[name].determined:
            assert abs(getattr(r, f"{name}_mm") - truth) < 0.5 * r.tolerance_mm


def test_a_humerus_that_holds_its_rotation_keeps_its_shoulder_determined() -> None:
    path, shoulder = turned_path(300.0, 200.0, roll_deg=0.0)
    r = estimate(path, "fit3d")
    assert _shoulder_error_mm(r, shoulder) < 1.5
    assert r.shoulder_determined and r.l1_determined and r.l2_determined
    assert r.diagnostics["anchor_allowance_mm"] < 2.5  # the anchor window's conditioning alone
