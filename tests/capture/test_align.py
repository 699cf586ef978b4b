"""Aligning a pose stream to another stream's times: linear positions, slerp orientations."""

import numpy as np
import pytest
from dummyarm.errors import DummyarmError
from dummyarm.session.align import poses_at, values_at
from scipy.spatial.transform import Rotation


def test_positions_linear_orientations_slerp_and_no_extrapolation():
    t = np.array([0, 10_000_000, 20_000_000], np.int64)  # 100 Hz, ns
    position = np.array([[0.0, 0, 0], [1.0, 2, 3], [1.0, 2, 5]])
    angles = np.array([0.0, 0.8, 1.0])
    quat = Rotation.from_euler("z", angles[:, None]).as_quat(scalar_first=True)
    tq = np.array([-1, 0, 2_500_000, 15_000_000, 20_000_000, 20_000_001], np.int64)
    p, q, valid = poses_at(tq, t, position, quat)
    np.testing.assert_array_equal(valid, [False, True, True, True, True, False])
    np.testing.assert_allclose(p[2], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(p[3], [1.0, 2.0, 4.0])
    # Slerp about one axis is linear in the angle.
    np.testing.assert_allclose(
        Rotation.from_quat(q[valid], scalar_first=True).as_euler("xyz")[:, 2], [0.0, 0.2, 0.9, 1.0]
    )
    assert np.isnan(p[0]).all() and np.isnan(q[-1]).all()


def test_repeated_times_keep_the_first_and_values_align_the_other_way():
    t = np.array([0, 0, 10, 20], np.int64)
    v = np.array([[1.0], [9.0], [2.0], [4.0]])
    out, valid = values_at(np.array([5, 15], np.int64), t, v)
    assert valid.all()
    np.testing.assert_allclose(out[:, 0], [1.5, 3.0])


def test_too_few_poses_is_an_error():
    with pytest.raises(DummyarmError, match="1 distinct"):
        poses_at(np.array([0]), np.array([5, 5]), np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)))
