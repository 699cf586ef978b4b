"""After the stop the live view's estimated arm comes down with the dummy (eq. 29 on the grasp)."""

from __future__ import annotations

import math

import numpy as np
from dummyarm.arm.pose import forward
from dummyarm.identify.commander import StopRecord
from dummyarm.identify.online import Snapshot
from dummyarm.identify.view import IdentifyView

from tests.support.snapshots import determined_snapshot


def _snapshot(shoulder: np.ndarray, elbow: np.ndarray, grasp: np.ndarray) -> Snapshot:
    return determined_snapshot(
        shoulder_xz_mm=tuple(shoulder), elbow_xz_mm=tuple(elbow), grasp_xz_mm=tuple(grasp)
    )


def test_the_estimated_arm_follows_the_measured_grasp_down_after_the_stop():
    shoulder = np.array([-300.0, -40.0])
    q1, q2 = np.radians([20.0, 10.0]), np.radians([60.0, 80.0])  # lifted at the stop, then lower
    elbows, grasps, psis = forward(300.0, 200.0, shoulder, q1, q2)
    view = IdentifyView(None, None, 40.0)
    view.estimate(_snapshot(shoulder, elbows[0], grasps[0]), None, 5.0)
    view.sample(10.0, view.t0_host_ns, *grasps[0], 20.0, "lifting", None, psis[0])
    stop = StopRecord("determined", "", 0.5, 10.0)
    view.sample(10.01, view.t0_host_ns + 10**7, *grasps[1], 18.0, "lowering", stop, psis[1])
    first, last = view._arm["strip"]
    np.testing.assert_allclose(first[:, [0, 2]], [shoulder, elbows[0], grasps[0]], atol=1e-9)
    np.testing.assert_allclose(last[:, [0, 2]], [shoulder, elbows[1], grasps[1]], atol=1e-9)
    assert not math.isclose(last[1, 2], first[1, 2], abs_tol=1.0)  # the elbow came down
    assert view._arm["lengths"][1] == view._arm["lengths"][0]  # the same estimate, still determined


def test_before_the_stop_only_estimates_draw_the_arm():
    view = IdentifyView(None, None, 40.0)
    view.sample(1.0, view.t0_host_ns, 100.0, 50.0, 5.0, "lifting", None, 0.3)
    assert view._arm["strip"] == []
