"""fit3d's model of the dummy's shoulder chain (estimate/dummy_chain.py) on paths the twin's
kinematics make: MuJoCo's forward kinematics of the twin's MJCF (the CAD's joint origins and axes),
not the estimator's own chain, turned through a lift and a sideways sweep that moves the shoulder's
point off the plane by the offset abduction and rotation axes."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from dummyarm.arm.path import GraspPath3D
from dummyarm.cli import main
from dummyarm.estimate import estimate
from dummyarm.estimate.dummy_chain import dummy_chain, joint_angles

from tests.support.dummy_scene import dummy_scene

N = 1200


def _joints(abduction_deg: float, sweep_deg: float, rotation_deg: float) -> np.ndarray:
    """(N, 4) abduction, rotation, flexion, elbow (rad): the forearm turns about the resting elbow,
    the humerus lifts, then the arm sweeps sideways while the humerus rotates a little."""
    s = np.linspace(0.0, 3.0, N)
    turn, lift, sweep = np.clip(s, 0, 1), np.clip(s - 1, 0, 1), np.clip(s - 2, 0, 1)
    q = np.column_stack(
        (
            abduction_deg + sweep_deg * sweep,
            rotation_deg * np.sin(np.pi * sweep),
            -10.0 + 55.0 * lift,
            40.0 * turn + 25.0 * lift - 10.0 * sweep,
        )
    )
    return np.radians(q)


def twin_sweep(l1_mm: float, l2_mm: float, abduction_deg: float = 0.0, seed: int = 0):
    """(3D path in S with 0.05 mm and 0.02 deg of noise, the shoulder's point at the start in S,
    the (N, 3) shoulder points, the (N, 4) joints) from the twin's MJCF."""
    model, data = dummy_scene(l1_mm, l2_mm)
    q = _joints(abduction_deg, 25.0, 6.0)
    ring, axis, shoulder = (np.empty((N, 3)) for _ in range(3))
    for i in range(N):
        data.qpos[:4] = q[i]
        mujoco.mj_kinematics(model, data)
        ring[i] = data.site("ring").xpos
        axis[i] = data.site("ring").xmat.reshape(3, 3)[:, 0]  # the forearm's axis, elbow -> hand
        shoulder[i] = data.site("shoulder").xpos
    # S: origin at the grasp, x along the extended arm (world -x), z up (arm/frame.py)
    to_s = np.diag([-1.0, -1.0, 1.0])
    xyz = (ring - ring[0]) @ to_s.T * 1000.0
    sh = (shoulder - ring[0]) @ to_s.T * 1000.0
    axis = axis @ to_s.T
    rng = np.random.default_rng(seed)
    xyz = xyz + rng.normal(0.0, 0.05, xyz.shape)
    axis = axis + rng.normal(0.0, np.radians(0.02), axis.shape)
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    return GraspPath3D(np.arange(N) * 0.05, xyz, axis), sh[0], sh, q


@pytest.mark.parametrize(("l1", "l2", "abduction"), [(300.0, 200.0, 0.0), (270.0, 180.0, 20.0)])
def test_the_chain_finds_the_dummys_shoulder_off_the_plane(l1: float, l2: float, abduction: float) -> None:
    path, shoulder, shoulders, _ = twin_sweep(l1, l2, abduction)
    assert np.linalg.norm(shoulders - shoulder, axis=1).max() > 8.0  # the sweep moved the shoulder's point
    r = estimate(path, "fit3d")
    got = np.array([r.shoulder_x_mm, r.shoulder_y_mm, r.shoulder_z_mm])
    assert abs(r.l1_mm - l1) < 1.0 and abs(r.l2_mm - l2) < 0.5
    assert np.linalg.norm(got - shoulder) < 1.5
    assert r.l1_determined and r.l2_determined and r.shoulder_determined
    assert r.l1_ci95_mm[0] <= l1 <= r.l1_ci95_mm[1]
    assert r.diagnostics["shoulder_moved_mm"] > 8.0
    # a ball (the person's model) on the same path: the moving point costs it the shoulder
    ball = estimate(path, "fit3d", subject="person")
    ball_at = np.array([ball.shoulder_x_mm, ball.shoulder_y_mm, ball.shoulder_z_mm])
    ball_err = np.linalg.norm(ball_at - shoulder)
    assert ball_err > 3.0 * np.linalg.norm(got - shoulder) and ball_err > 3.0
    assert not ball.shoulder_determined


def test_the_joints_read_off_the_grasp_are_the_twins() -> None:
    path, _, shoulders, q = twin_sweep(300.0, 200.0, 20.0)
    elbow = path.xyz_mm - 200.0 * path.forearm_axis
    a, r = joint_angles(elbow, path.forearm_axis, shoulders)
    bent = q[:, 3] > np.radians(12.0)
    # abduction is seen up to the base's heading (S is the arm's own); rotation as it is
    heading = np.median(a[bent] - q[bent, 0])
    assert np.degrees(np.abs(a[bent] - q[bent, 0] - heading)).max() < 0.5
    assert np.degrees(np.abs(r[bent] - q[bent, 1])).max() < 0.5
    assert abs(np.degrees(heading)) < 0.5  # this S is the twin's world turned about z, as at abduction 0


def test_the_chain_comes_from_the_parameter_file() -> None:
    chain = dummy_chain()
    # the CAD's layout: abduction's axis behind the flexion point, rotation's below it
    assert chain.abduction_mm[0] < -20.0 and chain.rotation_mm[2] < -20.0
    o = chain.offsets_mm(np.radians([0.0, 90.0]), np.zeros(2))
    lever = np.hypot(*(o[1] - o[0])[:2]) / np.sqrt(2.0)
    assert abs(lever + chain.abduction_mm[0]) < 1e-9  # a quarter turn of abduction swings F by its lever


def test_estimate_fit3d_takes_the_subject(tmp_path, capsys) -> None:
    path, shoulder, _, _ = twin_sweep(300.0, 200.0, 20.0)
    csv = tmp_path / "sweep3d.csv"
    rows = np.column_stack((path.t_s, path.xyz_mm, path.forearm_axis))
    np.savetxt(csv, rows, delimiter=",", header="t,x,y,z,ux,uy,uz", comments="")
    flags = {}
    for subject in ("dummy", "person"):
        assert main(["estimate", str(csv), "--method", "fit3d", "--subject", subject, "--json"]) == 0
        (got,) = json.loads(capsys.readouterr().out)
        at = np.array([got["shoulder_x_mm"], got["shoulder_y_mm"], got["shoulder_z_mm"]])
        flags[subject] = (got["shoulder_determined"], float(np.linalg.norm(at - shoulder)))
    assert flags["dummy"][0] and flags["dummy"][1] < 1.5  # the default is the dummy's chain
    assert not flags["person"][0]  # a ball, with its allowances
