"""The joint fit's 95 % intervals on twin paths (physics, not the fit's model) with the grasp's faults.

A modest slice of the trust bench's family (tests/bench/estimate_trust.py runs all 540 paths):
six twin runs (every humerus length, all three lifts; cached under build/twin_paths/, ~2 s each
to make), each with noise, slip, play, outliers and a gap. On the whole family, at the default
slip budget (2.5 mm), the fit covers 99.4 % (l_h1), 99.4 % (l_h2) and 99.3 % (shoulder); at a
0.5 mm budget 84.7, 99.4 and 84.7 % (40 % and 9 % of l_h1 with slips of 1 and 2 mm). Before the
faults entered the covariance it was 89, 89 and 84 % on the 450 paths without those slips.
"""

import numpy as np
import pytest
from dummyarm.estimate import estimate
from dummyarm.twin.paths import TwinPathSpec, twin_path

from tests.support.perturb import add_noise, add_outliers, backlash, drop_gap, slip

SPECS = [
    TwinPathSpec(270.0, 180.0, 100.0),
    TwinPathSpec(285.0, 200.0, 160.0),
    TwinPathSpec(300.0, 190.0, 130.0),
    TwinPathSpec(315.0, 180.0, 160.0),
    TwinPathSpec(330.0, 200.0, 130.0),
    TwinPathSpec(300.0, 200.0, 100.0),
]


def _cases(i, path, truth):
    rng = np.random.default_rng(100 + i)

    def noisy(p, t, mm=0.3, rad=0.002):
        return add_noise(p, t, rng, mm, rad)

    yield "noise", noisy(path, truth, 0.6, 0.004)
    yield "slip", noisy(*slip(path, truth, 0.5))
    yield "play", noisy(*backlash(path, truth, np.deg2rad(0.5)))
    yield "outliers", noisy(*add_outliers(path, truth, rng, 0.03))
    yield "gap", noisy(*drop_gap(path, truth, 10.0, 60))


@pytest.fixture(scope="module")
def fits():
    out = []
    for i, spec in enumerate(SPECS):
        path, truth = twin_path(spec)
        for case, (p, t) in _cases(i, path, truth):
            out.append((case, estimate(p, "fit"), t))
    return out


def _covered(r, t):
    return (
        r.l1_ci95_mm[0] <= t.l1_mm <= r.l1_ci95_mm[1],
        r.l2_ci95_mm[0] <= t.l2_mm <= r.l2_ci95_mm[1],
        r.shoulder_x_ci95_mm[0] <= t.shoulder_x_mm <= r.shoulder_x_ci95_mm[1]
        and r.shoulder_z_ci95_mm[0] <= t.shoulder_z_mm <= r.shoulder_z_ci95_mm[1],
    )


def test_the_fit_covers_the_truth_on_twin_paths_with_slip_play_outliers_and_gaps(fits):
    hits = np.array([_covered(r, t) for _, r, t in fits], dtype=float)
    # 30 paths at the default slip budget: measured 30/30 on all three (29/30 on l1 and the
    # shoulder at a 0.5 mm budget)
    assert np.all(hits.mean(axis=0) >= 0.9), hits.mean(axis=0)
    for case in ("slip", "play"):  # where the noise-only intervals covered 60-64 %; measured 6/6, 5/6
        sel = np.array([_covered(r, t) for c, r, t in fits if c == case], dtype=float)
        assert np.all(sel.mean(axis=0) >= 4 / 6), (case, sel.mean(axis=0))


def _median_halfwidths(fits):
    half = {c: [] for c in ("noise", "slip", "play", "outliers", "gap")}
    for case, r, _ in fits:
        half[case].append((r.l1_ci95_mm[1] - r.l1_ci95_mm[0]) / 2.0)
    return {c: float(np.median(v)) for c, v in half.items()}


def test_the_intervals_are_not_blown_up_to_cover(fits):
    # at a 0.5 mm slip budget (a grasp known not to slip) median l1 half-widths measured: noise
    # 5.4, slip and outliers 3.6, gap 4.1, play 13.6 mm
    weld = []
    for i, spec in enumerate(SPECS):
        path, truth = twin_path(spec)
        weld += [(case, estimate(p, "fit", grasp_slip_mm=0.5), t) for case, (p, t) in _cases(i, path, truth)]
    half = _median_halfwidths(weld)
    assert half["noise"] <= 8.0 and half["outliers"] <= 6.0, half
    assert half["slip"] <= 6.0 and half["play"] <= 20.0, half
    # at the default budget (2.5 mm) the slip's share dominates: measured 13.3-14.6, play 18.1 mm
    half = _median_halfwidths(fits)
    assert max(half[c] for c in ("noise", "slip", "outliers", "gap")) <= 17.0 and half["play"] <= 22.0, half


def test_play_is_seen_in_the_residuals_and_no_determined_value_is_off(fits):
    play = {c: [abs(r.diagnostics["play_deg"]) for cc, r, _ in fits if cc == c] for c in ("noise", "play")}
    # a 0.5 deg play lags the reading by 0.25 deg: measured 0.22 deg, and 0.02 deg without play
    assert np.median(play["play"]) >= 5.0 * np.median(play["noise"]), play
    assert 0.1 <= np.median(play["play"]) <= 0.4, play
    for _, r, t in fits:
        assert not r.l1_determined or abs(r.l1_mm - t.l1_mm) <= r.tolerance_mm
        assert not r.l1_determined or r.l1_ci95_mm[1] - r.l1_ci95_mm[0] <= 2.0 * r.tolerance_mm
