"""Physics sanity of the twin: the arm rests on the table, the impedance is K x = f, free lifts track."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import scipy.linalg
from dummyarm import params as hw
from dummyarm.robot.lbr_application import MAX_SPEED_RAD_S, SPEED_FRACTION
from dummyarm.twin.controller import CartesianImpedance
from dummyarm.twin.lbr import robot_only_mjcf
from dummyarm.twin.motion import plan
from dummyarm.twin.setpoint import ImpedanceConfig, Setpoint
from dummyarm.twin.sim import N_ROBOT, Twin


@pytest.fixture(scope="module")
def twin():
    return Twin(hw.load())


def _contacts_with_table(t: Twin) -> set[str]:
    table = t.model.geom("table").id
    names = set()
    n = t.data.ncon
    for g1, g2 in zip(t.data.contact.geom1[:n], t.data.contact.geom2[:n], strict=True):
        other = g2 if g1 == table else g1 if g2 == table else None
        if other is not None:
            names.add(t.model.geom(other).name)
    return names


def test_released_arm_falls_onto_the_table_and_rests(twin):
    twin.reset()
    twin.data.qpos[twin.dummy_qpos[[2, 3]]] = np.radians([30.0, 15.0])  # lifted, then let go
    twin.data.qvel[:] = 0.0
    twin.settle_dummy(2.5)
    q = twin.dummy_q
    assert np.degrees(q[2]) < -9.0  # back down at the shoulder's extension stop
    assert np.max(np.abs(twin.data.qvel[twin.dummy_dof])) < 1e-2  # at rest
    assert "wrist_block" in _contacts_with_table(twin)
    wrist_z = twin.data.geom_xpos[twin.model.geom("wrist_block").id][2]
    assert wrist_z == pytest.approx(twin.layout.block_radius_m, abs=2e-3)  # lying on the surface
    twin.reset()


def _robot_only_at(q: np.ndarray, qd: np.ndarray) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(robot_only_mjcf())
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, qd
    mujoco.mj_forward(model, data)
    return model, data


def test_the_controller_sees_only_the_robot(twin):
    """The scene's robot rows (M, J, g, bias) are those of a model of the robot alone."""
    twin.reset()
    twin.advance(0.05)
    mujoco.mj_forward(twin.model, twin.data)
    q, qd = twin.robot_q, twin.data.qvel[:N_ROBOT].copy()
    rm, rd = _robot_only_at(q, qd)
    scene_m = np.zeros((twin.model.nv, twin.model.nv))
    mujoco.mj_fullM(twin.model, twin.data, scene_m)
    robot_m = np.zeros((N_ROBOT, N_ROBOT))
    mujoco.mj_fullM(rm, rd, robot_m)
    np.testing.assert_allclose(scene_m[:N_ROBOT, :N_ROBOT], robot_m, atol=1e-12)
    np.testing.assert_array_equal(scene_m[:N_ROBOT, N_ROBOT:], 0.0)  # no coupling to the dummy
    np.testing.assert_allclose(twin.data.qfrc_bias[:N_ROBOT], rd.qfrc_bias, atol=1e-9)
    # g(q) of eq. 12 is the motors' gravcomp: the robot model's bias at zero velocity
    rd.qvel[:] = 0.0
    mujoco.mj_forward(rm, rd)
    np.testing.assert_allclose(twin.data.qfrc_gravcomp[:N_ROBOT], rd.qfrc_bias, atol=1e-9)
    assert np.max(np.abs(rd.qfrc_bias)) > 10.0  # a real load, not zeros
    twin.reset()


def _eq12_directly(cfg: ImpedanceConfig, q, qd, posture, sp, damping) -> np.ndarray:
    """Eq. 12 less g, term by term on the robot-only model (the reference for the affine form)."""
    m, d = _robot_only_at(q, qd)
    site = m.site("grasp").id
    jp, jr = np.zeros((3, N_ROBOT)), np.zeros((3, N_ROBOT))
    mujoco.mj_jacSite(m, d, jp, jr, site)
    jac = np.vstack([jp, jr])
    mass = np.zeros((N_ROBOT, N_ROBOT))
    mujoco.mj_fullM(m, d, mass)
    m_inv = np.linalg.inv(mass)
    lam = np.linalg.inv(jac @ m_inv @ jac.T)  # eq. 7
    j_dyn_inv = m_inv @ jac.T @ lam  # eq. 6
    quat, rot_err = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, (d.site_xmat[site].reshape(3, 3) @ sp.rotation.T).ravel())
    mujoco.mju_quat2Vel(rot_err, quat, 1.0)
    x_e = np.concatenate([d.site_xpos[site] - sp.position_m, rot_err])
    limit = np.asarray(cfg.max_force_n + cfg.max_torque_nm)
    spring = np.clip(np.asarray(cfg.stiffness) * x_e, -limit, limit)
    wrench = lam @ sp.acceleration - damping @ (jac @ qd - sp.velocity) - spring  # mu xd_d = 0 here
    posture_tau = cfg.null_stiffness_nm_rad * (posture - q) - cfg.null_damping_nms_rad * qd
    return jac.T @ wrench + posture_tau - jac.T @ (j_dyn_inv.T @ posture_tau)


def test_the_refreshed_affine_form_is_eq_12(twin):
    twin.reset()
    twin.advance(0.2)
    mujoco.mj_step1(twin.model, twin.data)
    ctrl = twin.controller
    q, qd = twin.robot_q, twin.data.qvel[:N_ROBOT].copy()
    rot = twin.hold.rotation
    sp = Setpoint(twin.hold.position_m + np.array([0.01, -0.002, 0.02]), rot, acceleration=np.ones(6) * 0.1)
    ctrl._cycle = 0  # a refresh cycle: the model terms are those of this state
    tau = ctrl.torque(sp)
    expected = _eq12_directly(ctrl.config, q, qd, ctrl.posture_rad, sp, ctrl._damping)
    np.testing.assert_allclose(tau, expected, atol=1e-8)
    assert np.max(np.abs(expected)) > 1.0
    twin.reset()


def test_damping_is_symmetric_positive_and_critical_in_one_dimension(twin):
    ctrl = CartesianImpedance(twin.model, twin.data, ImpedanceConfig(damping_ratio=1.0))
    lam = np.diag([2.0, 3.0, 4.0, 0.1, 0.2, 0.3])
    d = ctrl.damping(np.linalg.inv(lam))
    np.testing.assert_allclose(d, d.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(d) > 0)
    # diagonal K and Lambda: each axis is a critically damped 1-D oscillator, D = 2 sqrt(k m)
    np.testing.assert_allclose(np.diag(d), 2 * np.sqrt(ctrl.k_diag * np.diag(lam)), rtol=1e-9)
    # a full Lambda: D is the same design, Q 2 zeta sqrt(w) Q^T with K Phi = Lambda Phi diag(w)
    a = np.random.default_rng(1).normal(size=(6, 6))
    lam = a @ a.T + 6 * np.eye(6)
    d = ctrl.damping(np.linalg.inv(lam))
    w, phi = scipy.linalg.eigh(np.diag(ctrl.k_diag), lam)
    q = np.linalg.inv(phi).T
    np.testing.assert_allclose(d, q @ np.diag(2 * np.sqrt(w)) @ q.T, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("axis", "force_n"), [(0, 5.0), (1, 30.0), (2, -5.0)])
def test_impedance_holds_a_pose_against_a_load_with_k_x_equal_f(twin, axis, force_n):
    twin.reset(grasp=False)
    twin.settle_dummy(0.0)
    twin.set_grasp(False)
    start = twin.hold.position_m.copy()
    force = np.zeros(3)
    force[axis] = force_n
    body = twin.model.site_bodyid[twin.grasp_site]
    for _ in range(4000):  # 4 s: the overdamped response has settled
        twin.data.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(
            twin.model,
            twin.data,
            force,
            np.zeros(3),
            twin.data.site_xpos[twin.grasp_site],
            body,
            twin.data.qfrc_applied,
        )
        twin.step()
    twin.data.qfrc_applied[:] = 0.0
    deflection = twin.data.site_xpos[twin.grasp_site] - start
    expected = force_n / twin.controller.config.stiffness[axis]
    assert deflection[axis] == pytest.approx(expected, rel=0.03)
    others = np.delete(deflection, axis)
    assert np.max(np.abs(others)) < 0.05 * abs(expected) + 2e-4
    twin.reset()


def test_lifting_with_no_arm_follows_the_commanded_line():
    t = Twin(hw.load(), speed_fraction=0.1)
    t.set_grasp(False)
    path = t.start_motion()
    worst_track = worst_line = 0.0
    u = path.delta_m / np.linalg.norm(path.delta_m)
    for _ in range(round(path.duration_s * 0.5 / 0.001)):
        t.step()
        p = t.data.site_xpos[t.grasp_site]
        worst_track = max(worst_track, float(np.linalg.norm(p - t.last_setpoint.position_m)))
        rel = p - path.start_m
        worst_line = max(worst_line, float(np.linalg.norm(rel - rel.dot(u) * u)))
    assert np.linalg.norm(t.data.site_xpos[t.grasp_site] - path.start_m) > 0.3  # it really moved
    assert worst_line < 0.0005
    assert worst_track < 0.001


def test_motion_is_timed_by_the_speed_limit(twin):
    twin.reset()
    jp, jr = np.zeros((3, twin.model.nv)), np.zeros((3, twin.model.nv))
    mujoco.mj_jacSite(twin.model, twin.data, jp, jr, twin.grasp_site)
    jac = np.vstack([jp, jr])[:, :N_ROBOT]
    pos, rot = twin.site_pose(twin.grasp_site)
    path = plan(pos, rot, jac)
    limits = SPEED_FRACTION * np.asarray(MAX_SPEED_RAD_S)
    peak = 0.0
    for t_s in np.linspace(0.0, path.duration_s, 201):
        qd = np.linalg.pinv(jac) @ path.setpoint(t_s).velocity
        peak = max(peak, float(np.max(np.abs(qd) / limits)))
    assert peak == pytest.approx(1.0, rel=0.01)  # the fastest joint at exactly 2.5 % of its maximum


def test_a_joint_overlay_moves_the_set_point_by_j_dq():
    t = Twin(hw.load())
    t.set_grasp(False)
    start = t.data.site_xpos[t.grasp_site].copy()
    jp, jr = np.zeros((3, t.model.nv)), np.zeros((3, t.model.nv))
    mujoco.mj_jacSite(t.model, t.data, jp, jr, t.grasp_site)
    dq = np.zeros(N_ROBOT)
    dq[0] = 0.05  # the client asks for A1 + 0.05 rad
    expected = jp[:, :N_ROBOT] @ dq  # ~2 cm, in the compliant plane
    t.joint_overlay = lambda _t: dq
    t.advance(3.0)
    moved = t.data.site_xpos[t.grasp_site] - start
    np.testing.assert_allclose(moved, expected, atol=0.1 * np.linalg.norm(expected))
    t.joint_overlay = lambda _t: None  # an echo: back to the held pose
    t.advance(3.0)
    assert np.linalg.norm(t.data.site_xpos[t.grasp_site] - start) < 1e-3
