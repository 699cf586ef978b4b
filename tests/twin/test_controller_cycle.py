"""The controller's 1 ms cycle reads the path's set points a second at a time: the same poses."""

from __future__ import annotations

import mujoco
import numpy as np
from dummyarm import params as hw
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
