"""Decimation by arc length (estimate/decimate.py): long recordings, rests, varying speed, gaps."""

import numpy as np
import pytest
from dummyarm.arm.path import GraspPath
from dummyarm.estimate import estimate
from dummyarm.estimate.decimate import CHUNK_ROWS, _block_sums, unwrap_chunked, unwrapped_span
from dummyarm.estimate.path import MAX_ESTIMATION_SAMPLES, reduce_path
from dummyarm.estimate.synthetic import PathSpec, synthetic_path
from dummyarm.twin.paths import TwinPathSpec, twin_path

from tests.support.perturb import add_noise, record_slowly

REST_S = 60.0


@pytest.fixture(
    scope="module",
    params=[TwinPathSpec(300.0, 200.0, 130.0), TwinPathSpec(330.0, 180.0, 160.0)],
    ids=lambda s: f"{s.l1_mm:.0f}/{s.l2_mm:.0f}/K{s.stiffness_n_m:.0f}",
)
def slow_recording(request):
    """A twin lift logged 40x as often (~0.4 M rows), resting 60 s before it and 30 s in it."""
    path, truth = twin_path(request.param)
    slow, slow_truth = record_slowly(path, truth, 40, ((0.0, REST_S), (0.6, 30.0)))
    slow, _ = add_noise(slow, slow_truth, np.random.default_rng(1), 0.3, 0.002)
    return slow, truth


def test_a_rest_weighs_about_a_millimetre_of_path_not_its_duration(slow_recording):
    slow, _ = slow_recording
    work = reduce_path(slow)
    assert MAX_ESTIMATION_SAMPLES // 4 <= len(work) <= MAX_ESTIMATION_SAMPLES
    in_rest = (slow.t_s < slow.t_s[0] + REST_S - 1.0).mean()  # most of the rows are the first rest
    assert in_rest > 0.5
    rest_bins = int(np.sum(work.t_s < slow.t_s[0] + REST_S - 1.0))
    # by time, more than half of the points would sit at the resting pose; measured 28-33 of 6000-7850
    assert rest_bins <= 0.01 * len(work)


def test_estimates_from_a_decimated_recording_are_as_good_as_from_the_plain_one(slow_recording):
    slow, truth = slow_recording
    for method, l1_bound_mm in (("fit", 1.5), ("ht", 6.0)):
        r = estimate(slow, method)
        # measured on these two: fit |dl1| 0.03-0.66 mm (0.3-1.0 on the native-rate path), HT 0.8-3.4
        assert abs(r.l1_mm - truth.l1_mm) <= l1_bound_mm, method
        assert abs(r.l2_mm - truth.l2_mm) <= 0.5, method
        sh = float(np.hypot(r.shoulder_x_mm - truth.shoulder_x_mm, r.shoulder_z_mm - truth.shoulder_z_mm))
        assert sh <= l1_bound_mm + 1.0, method
        assert not r.l1_determined or abs(r.l1_mm - truth.l1_mm) <= r.tolerance_mm
    # the twin's grasp is a weld (docs/twin.md: < 0.5 mm between gripper and ring), so a 0.5 mm
    # slip budget is true of it; at the default budget (2.5 mm) this 22 deg lift is not determined
    assert estimate(slow, "fit", grasp_slip_mm=0.5).l1_determined


def test_points_are_even_along_the_path_whatever_the_speed():
    base, _ = synthetic_path(PathSpec(n_points=3000, lift_end_deg=35.0), seed=1)
    n = 100_000
    u = np.linspace(0.0, 1.0, n)
    warp = u + 0.45 * np.sin(2 * np.pi * u) / np.pi  # the speed varies 10x over the path
    s = warp * base.t_s[-1]
    cols = [np.interp(s, base.t_s, c) for c in (base.x_mm, base.z_mm, base.psi_rad)]
    work = reduce_path(GraspPath(np.linspace(0.0, 60.0, n), *cols))
    assert len(work) <= MAX_ESTIMATION_SAMPLES
    step = np.hypot(np.diff(work.x_mm), np.diff(work.z_mm))
    moving = step > 0.2 * np.median(step)  # the forearm phase and the lift, not the end points
    assert np.std(step[moving]) / np.mean(step[moving]) < 0.35
    dt = np.diff(work.t_s)[moving]
    assert dt.max() / dt.min() > 5.0  # evenly spaced in path, so unevenly in time


def test_a_gap_survives_decimation_and_splits_the_elbow_path():
    base, _ = synthetic_path(PathSpec(n_points=3000, lift_end_deg=35.0), seed=1)
    n = 60_000
    s = np.linspace(0.0, base.t_s[-1], n)
    cols = [np.interp(s, base.t_s, c) for c in (base.x_mm, base.z_mm, base.psi_rad)]
    keep = np.ones(n, dtype=bool)
    keep[int(0.8 * n) : int(0.8 * n) + 2000] = False  # a stalled link late in the lift
    t = np.linspace(0.0, 60.0, n)
    path = GraspPath(t[keep], *(c[keep] for c in cols))
    work = reduce_path(path)
    assert len(work) < len(path) and work.gaps is not None and work.gaps.sum() == 1
    i = int(np.flatnonzero(work.gaps)[0])
    assert work.t_s[i] < t[int(0.8 * n)] < work.t_s[i + 1]
    ht = estimate(path, "ht")
    assert any("1 gap(s) in the samples" in w for w in ht.warnings)
    assert any("split into 2 pieces" in w for w in ht.warnings)


def test_chunked_unwrap_and_block_sums_match_numpy_across_chunks():
    rng = np.random.default_rng(0)
    n = CHUNK_ROWS * 2 + 123
    psi = np.mod(np.cumsum(rng.normal(0.0, 0.3, n)), 2 * np.pi) - np.pi  # wraps many times
    assert np.allclose(unwrap_chunked(psi), np.unwrap(psi))
    # the span without the unwrapped array, with its extremes in different chunks
    drift = psi + np.linspace(0.0, 40.0, n)
    for a in (psi, np.angle(np.exp(1j * drift)), psi[: CHUNK_ROWS + 1], psi[:5]):
        assert unwrapped_span(a) == pytest.approx(np.ptp(np.unwrap(a)), abs=1e-9)
    starts = np.union1d(np.arange(0, n, 777), [n - 1])
    assert np.allclose(_block_sums([psi], starts, n)[:, 0], np.add.reduceat(psi, starts))
