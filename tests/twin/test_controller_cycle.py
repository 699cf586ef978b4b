"""The controller's 1 ms cycle reads the path's set points a second at a time: the same poses."""

from __future__ import annotations

import mujoco
import numpy as np
from dummyarm import params as hw
from dummyarm.twin.controller import SEGMENT_CYCLES
from dummyarm.twin.sim import PATH_CHUNK_CYCLES, Twin


def test_the_cycle_s_set_points_are_the_path_s_and_carry_their_quaternion():
    twin = Twin(hw.load(), speed_fraction=0.4)
    path = twin.start_motion()
    start = twin.time_s
    checked = 0
    for _ in range(PATH_CHUNK_CYCLES + 50):  # across a chunk boundary
        t_s = twin.time_s - start
        sp, direct = twin.setpoint(), path.setpoint(t_s)
        np.testing.assert_allclose(sp.position_m, direct.position_m, atol=1e-12)
        np.testing.assert_allclose(sp.rotation, direct.rotation, atol=1e-12)
        np.testing.assert_allclose(sp.velocity, direct.velocity, atol=1e-12)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(sp.rotation).ravel())
        conj = sp.conj_quat * np.sign(sp.conj_quat[0] * quat[0])  # q and -q are one rotation
        np.testing.assert_allclose(conj, quat * (1.0, -1.0, -1.0, -1.0), atol=1e-9)
        twin.step()
        checked += 1
    assert checked > PATH_CHUNK_CYCLES
    assert np.linalg.norm(twin.setpoint().position_m - path.start_m) > 1e-3  # the set point moved


def test_the_physics_follows_the_path_along_chords_of_its_set_points():
    """Along the path the controller writes the set point every SEGMENT_CYCLES cycles and MuJoCo's
    activations carry it on: the set point the physics used is the path's at each write and
    within the chord's sag (a T^2 / 8, well under 0.1 mm here at 16x the paper's speed) between."""
    twin = Twin(hw.load(), speed_fraction=0.4)
    path = twin.start_motion()
    start = twin.time_s
    ctrl = twin.controller
    springs = [twin.model.actuator(f"spring_{a}").id for a in ("x", "y", "z")]
    twin.advance(2.0)  # into the line, where the set point accelerates
    moved_from = twin.last_setpoint.position_m.copy()
    worst_m, worst_rad = 0.0, 0.0
    for cycle in range(3 * SEGMENT_CYCLES + 7):
        stepped_s = twin.time_s - start
        twin.step()
        grasp = twin.data.site_xpos[twin.grasp_site]  # mj_step's kinematics: the step's start
        applied, direct = twin.last_setpoint, path.setpoint(stepped_s)
        offset_m = float(np.linalg.norm(applied.position_m - direct.position_m))
        turn = applied.rotation @ direct.rotation.T
        angle_rad = float(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
        if cycle % SEGMENT_CYCLES == 0:
            assert offset_m < 1e-12 and angle_rad < 1e-7
        worst_m, worst_rad = max(worst_m, offset_m), max(worst_rad, angle_rad)
        # the spring's force is k (x_d - x) with the chord's x_d
        spring_n = twin.data.actuator_force[springs]
        np.testing.assert_allclose(spring_n, ctrl.k_diag[:3] * (applied.position_m - grasp), atol=1e-6)
    assert 1e-9 < worst_m < 1e-4 and worst_rad < 1e-3
    assert np.linalg.norm(twin.last_setpoint.position_m - moved_from) > 1e-3  # it moved
