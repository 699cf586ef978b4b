"""The online estimator on twin paths: its own sliced solver against the batch fit (scipy), bounded work."""

import numpy as np
import pytest
from dummyarm.estimate import estimate_fit
from dummyarm.estimate.joint import fit_joint_model
from dummyarm.estimate.online import OnlineEstimator
from dummyarm.estimate.online_solve import STEP_WORK, solve
from dummyarm.twin.paths import TwinPathSpec, twin_path

from tests.support.perturb import add_noise, add_outliers

POINTS_PER_STEP_BOUND = 3500  # a profile block (3000 points) or a step on <= 1500 samples


@pytest.fixture(
    scope="module",
    params=[TwinPathSpec(300.0, 200.0, 130.0), TwinPathSpec(270.0, 190.0, 160.0)],
    ids=lambda s: f"{s.l1_mm:.0f}/{s.l2_mm:.0f}/K{s.stiffness_n_m:.0f}",
)
def twin(request):
    path, truth = twin_path(request.param)
    return add_noise(path, truth, np.random.default_rng(0), 0.3, 0.002)


def _run(gen):
    works = []
    try:
        while True:
            works.append(next(gen))
    except StopIteration as done:
        return done.value, works


@pytest.mark.parametrize("outliers", [0.0, 0.03])
def test_the_sliced_solver_and_the_batch_fit_agree_on_the_twin(twin, outliers):
    path, truth = twin
    if outliers:
        path, truth = add_outliers(path, truth, np.random.default_rng(1), outliers)
    xz, nrm = path.xz_mm, path.normal
    sliced, works = _run(solve(xz, nrm, None, False))
    batch = fit_joint_model(xz, nrm)
    # two implementations (LM from the profile and trimmed least squares; scipy's soft-L1 and
    # plain passes from four starts) of one model: measured within 0.001 mm of each other
    assert np.allclose(sliced.theta, batch.theta, atol=0.05)
    assert abs(sliced.theta[0] - truth.l1_mm) <= 3.0 and abs(sliced.theta[1] - truth.l2_mm) <= 0.5
    # every slice is small: the caller's budget per sample is never overrun by more than a step
    assert max(works) <= STEP_WORK + POINTS_PER_STEP_BOUND


def test_online_state_on_the_twin_ends_at_the_batch_fit_and_is_honest(twin):
    path, truth = twin
    online = OnlineEstimator()
    for row in zip(path.t_s, path.x_mm, path.z_mm, path.psi_rad, strict=True):
        state = online.update(*row)
    batch = estimate_fit(path)
    # measured: within 0.05 mm of the batch fit and 1.1 mm of the truth on these two
    assert state.l1_mm == pytest.approx(batch.l1_mm, abs=0.1)
    assert state.l2_mm == pytest.approx(batch.l2_mm, abs=0.05)
    assert abs(state.l1_mm - truth.l1_mm) <= 3.0
    assert state.l1_determined == batch.l1_determined
    assert not state.l1_determined or abs(state.l1_mm - truth.l1_mm) <= online.tolerance_mm


def test_updates_never_run_the_batch_fit(twin, monkeypatch):
    # the batch (scipy's least_squares) costs 50-400 ms; one in an update was the old mean's cost
    import scipy.optimize

    def forbidden(*args, **kwargs):
        raise AssertionError("the batch fit ran inside update()")

    monkeypatch.setattr(scipy.optimize, "least_squares", forbidden)
    path, _ = twin
    online = OnlineEstimator(grasp_slip_mm=0.5)  # the twin's grasp is a weld (docs/twin.md: < 0.5 mm)
    for row in zip(path.t_s, path.x_mm, path.z_mm, path.psi_rad, strict=True):
        state = online.update(*row)
    assert np.isfinite(state.l1_mm) and state.l1_determined
