"""Every estimator on a handful of twin paths (physics, not our model): accuracy and honest flags.

The paths come from `dummyarm.twin.paths` (cached under build/twin_paths/, ~2 s each to make);
the bench (tests/bench/estimate_trust.py) runs the whole family of 450.
"""

import numpy as np
import pytest
from dummyarm.estimate import estimate
from dummyarm.twin.paths import TwinPathSpec, twin_path

from tests.support.perturb import add_noise, add_outliers, drop_gap, truncate_to_lift

SPECS = [
    TwinPathSpec(300.0, 200.0, 100.0),
    TwinPathSpec(330.0, 180.0, 160.0),
    TwinPathSpec(270.0, 190.0, 130.0),
]


@pytest.fixture(
    scope="module", params=SPECS, ids=lambda s: f"{s.l1_mm:.0f}/{s.l2_mm:.0f}/K{s.stiffness_n_m:.0f}"
)
def noisy(request):
    path, truth = twin_path(request.param)
    return add_noise(path, truth, np.random.default_rng(0), 0.3, 0.002)


def _fit_bound_mm(truth):
    """The issue's target for the fit (3 mm) holds at lifts >= 25 deg; at K100's 22 deg, 6 mm."""
    return 3.0 if np.rad2deg(np.ptp(truth.q1_rad)) >= 25.0 else 6.0


def _shoulder_error(r, t):
    return float(np.hypot(r.shoulder_x_mm - t.shoulder_x_mm, r.shoulder_z_mm - t.shoulder_z_mm))


def test_ht_and_fit_meet_the_targets_and_every_determined_value_is_within_tolerance(noisy):
    path, truth = noisy
    ht, fit, ls = (estimate(path, m) for m in ("ht", "fit", "ls"))
    # measured on these three (the CAD twin): HT |dl1| <= 1.5 at 41-53 deg lifts, 11.3 at K100's
    # 24 deg, which HT flags undetermined (its 95 % half-width there is 13 mm); |dl2| <= 1
    ht_bound_mm = 10.0 if np.rad2deg(np.ptp(truth.q1_rad)) >= 30.0 else 13.0
    assert abs(ht.l1_mm - truth.l1_mm) <= ht_bound_mm and abs(ht.l2_mm - truth.l2_mm) <= 2.0
    assert abs(fit.l1_mm - truth.l1_mm) <= _fit_bound_mm(truth) and _shoulder_error(fit, truth) <= 6.0
    assert abs(fit.l2_mm - truth.l2_mm) <= 0.5
    for r in (ht, fit, ls):
        errors = {"l1": abs(r.l1_mm - truth.l1_mm), "l2": abs(r.l2_mm - truth.l2_mm)}
        errors["shoulder"] = _shoulder_error(r, truth)
        for qty, err in errors.items():
            assert not getattr(r, f"{qty}_determined") or err <= r.tolerance_mm, (r.method, qty, err)
            assert r.reasons[qty]
    # the fit's intervals cover the truth on the twin (with its model-error floor)
    assert fit.l1_ci95_mm[0] <= truth.l1_mm <= fit.l1_ci95_mm[1]
    assert fit.l2_ci95_mm[0] <= truth.l2_mm <= fit.l2_ci95_mm[1]
    assert fit.l2_determined and ht.l2_determined


def test_an_8_degree_lift_determines_no_humerus(noisy):
    # the issue: at an 8 deg lift 3 of 8 HT runs were "determined", off by -121 to -266 mm
    path, _ = truncate_to_lift(*noisy, 8.0)
    for method in ("ht", "ls", "fit"):
        r = estimate(path, method)
        assert not r.l1_determined and not r.shoulder_determined, method
        assert "not determined" in r.reasons["l1"]


def test_a_gap_in_the_lift_is_reported_and_split_not_interpolated(noisy):
    # the issue: a 40-sample gap moved HT's l1 from 320 to 194 mm with no flag
    path, truth = drop_gap(*noisy, 10.0, 40)
    ht = estimate(path, "ht")
    assert any("1 gap(s) in the samples" in w for w in ht.warnings)
    assert any("split into 2 pieces" in w for w in ht.warnings)
    assert abs(ht.l1_mm - truth.l1_mm) <= 25.0  # measured up to +23 mm on the 22 deg lift
    assert not ht.l1_determined or abs(ht.l1_mm - truth.l1_mm) <= 10.0


def test_outliers_do_not_move_ht_or_the_fit(noisy):
    path, truth = add_outliers(*noisy, np.random.default_rng(1), 0.03)
    ht, fit = estimate(path, "ht"), estimate(path, "fit")
    assert abs(ht.l1_mm - truth.l1_mm) <= 12.0 and abs(ht.l2_mm - truth.l2_mm) <= 2.0
    assert abs(fit.l1_mm - truth.l1_mm) <= _fit_bound_mm(truth)
    assert any("outlier" in w for w in fit.warnings)
