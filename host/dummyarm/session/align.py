"""Streams on one timeline: a pose stream sampled at another stream's times.

Both streams are already on the host clock (each device clock mapped by its
`dummyarm.timeline.DeviceTimeline`).
Positions are interpolated linearly, orientations by spherical linear interpolation (slerp);
query times outside the pose stream's span get no value (NaN and `valid` False), so an
alignment never extrapolates.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from dummyarm.errors import DummyarmError


def _strictly_increasing(t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices that keep the first of any repeated time (a stream can stamp two units alike)."""
    order = np.argsort(t_ns, kind="stable")
    t = t_ns[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    return order[keep], t[keep]


def poses_at(
    t_query_ns: np.ndarray, t_ns: np.ndarray, position_m: np.ndarray, quaternion_wxyz: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses (t_ns, (N, 3), (N, 4)) at `t_query_ns` -> (position (M, 3), quaternion (M, 4), valid (M,))."""
    t_query = np.asarray(t_query_ns, np.int64)
    idx, t = _strictly_increasing(np.asarray(t_ns, np.int64))
    if t.size < 2:
        raise DummyarmError(f"cannot interpolate poses from {t.size} distinct time(s)")
    # Work in seconds relative to the first pose: float64 keeps ns resolution there.
    ts = (t - t[0]) * 1e-9
    tq = (t_query - t[0]) * 1e-9
    valid = (t_query >= t[0]) & (t_query <= t[-1])
    pos = np.full((t_query.size, 3), np.nan)
    quat = np.full((t_query.size, 4), np.nan)
    p = np.asarray(position_m, float)[idx]
    for k in range(3):
        pos[valid, k] = np.interp(tq[valid], ts, p[:, k])
    if valid.any():
        slerp = Slerp(ts, Rotation.from_quat(np.asarray(quaternion_wxyz, float)[idx], scalar_first=True))
        quat[valid] = slerp(tq[valid]).as_quat(scalar_first=True)
    return pos, quat, valid


def values_at(t_query_ns: np.ndarray, t_ns: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scalar channels (N, K) at `t_query_ns`, linearly -> ((M, K), valid (M,)); the reverse alignment."""
    t_query = np.asarray(t_query_ns, np.int64)
    idx, t = _strictly_increasing(np.asarray(t_ns, np.int64))
    if t.size < 2:
        raise DummyarmError(f"cannot interpolate from {t.size} distinct time(s)")
    v = np.asarray(values, float)[idx].reshape(t.size, -1)
    ts, tq = (t - t[0]) * 1e-9, (t_query - t[0]) * 1e-9
    valid = (t_query >= t[0]) & (t_query <= t[-1])
    out = np.full((t_query.size, v.shape[1]), np.nan)
    for k in range(v.shape[1]):
        out[valid, k] = np.interp(tq[valid], ts, v[:, k])
    return out, valid
