"""The estimators' shortcuts for speed return what the calls they replace return (#22: same outputs)."""

import numpy as np
import pytest
from dummyarm.estimate.decimate import unwrap
from dummyarm.estimate.joint import _starts, fit_joint_model
from dummyarm.estimate.joint_solve import GN_STEPS, _polish, robust_sigma, solve
from dummyarm.estimate.model import Misfit, jacobian, residuals
from dummyarm.estimate.numeric import lstsq_rank, median, percentile, row_medians
from dummyarm.estimate.synthetic import PathSpec, synthetic_path
from scipy import optimize


def _angles(rng: np.random.Generator, n: int, kind: int) -> np.ndarray:
    a = np.cumsum(rng.normal(0.0, (0.1, 1.0, 3.0, 6.0)[kind % 4], n))
    if kind % 3 == 0:
        a = np.arctan2(np.sin(a), np.cos(a))  # atan2's angles: steps near +-2 pi
    if kind % 5 == 0:
        a = np.round(a / np.pi) * np.pi  # steps of exactly +-pi, np.unwrap's boundary case
    return a


def test_unwrap_is_numpys_bit_for_bit_with_and_without_jumps():
    rng = np.random.default_rng(0)
    for trial in range(3000):
        a = _angles(rng, int(rng.integers(2, 400)), trial)
        assert np.array_equal(unwrap(a), np.unwrap(a)), trial
    a = np.array([0.0, 3.5, np.nan, 0.1])
    assert np.array_equal(unwrap(a), np.unwrap(a), equal_nan=True)


def test_percentile_and_median_are_numpys():
    rng = np.random.default_rng(1)
    for trial in range(2000):
        a = rng.exponential(1.0, int(rng.integers(1, 300)))
        if trial % 3 == 0:
            a = np.round(a, 1)  # ties
        assert median(a) == float(np.median(a))
        for q in (0.0, 5.0, 50.0, 95.0, 100.0):
            assert percentile(a, q) == float(np.percentile(a, q)), (trial, q)
    for n in (1, 2, 299, 300):
        rows = rng.exponential(1.0, (32, n))
        assert np.array_equal(row_medians(rows), np.median(rows, axis=1))


def test_lstsq_rank_is_numpys_lstsq_with_its_rank():
    rng = np.random.default_rng(2)
    for trial in range(500):
        v = rng.normal(0.0, 100.0, (int(rng.integers(4, 300)), int(rng.choice([3, 4]))))
        if trial % 4 == 0:
            v[:, 1] = 2.0 * v[:, 0]  # rank deficient: algebraic_sphere's degenerate check reads it
        w = rng.normal(0.0, 1e4, v.shape[0])
        x, rank = lstsq_rank(v, w)
        want, _, want_rank, _ = np.linalg.lstsq(v, w, rcond=None)
        assert np.array_equal(x, want) and rank == want_rank


@pytest.mark.parametrize("dim", [2, 3])
def test_misfit_is_the_module_functions_bit_for_bit(dim):
    rng = np.random.default_rng(dim)
    for trial in range(200):
        xz = rng.normal(0.0, 300.0, (int(rng.integers(5, 1500)), dim))
        axis = rng.normal(0.0, 1.0, xz.shape)
        axis /= np.linalg.norm(axis, axis=1)[:, None]
        if trial % 2:
            xz, axis = xz[::3], axis[::3]  # strided, as the solve's subsamples are
        theta = rng.normal(0.0, 200.0, 2 + dim)
        m = Misfit(xz, axis)
        assert np.array_equal(m.residuals(theta), residuals(theta, xz, axis))
        assert np.array_equal(m.jacobian(theta), jacobian(theta, xz, axis))


@pytest.mark.parametrize("seed", [100, 300, 500])
def test_gauss_newton_from_the_robust_minimum_reaches_least_squares_polished_minimum(seed):
    """The quick solve skips the plain least_squares where Gauss-Newton converges from the robust
    minimum: the answer must be the one least_squares then the polish reach."""
    path, _ = synthetic_path(PathSpec(l1_mm=300.0, l2_mm=200.0), seed=seed)
    xz, normal = path.xz_mm, path.normal
    model = fit_joint_model(xz, normal)  # the quick path on these arcs
    starts = _starts(xz, normal)
    centre, reach = xz.mean(axis=0), 3000.0
    bounds = (
        np.concatenate(([1.0, 1.0], centre - reach)),
        np.concatenate(([2000.0, 1000.0], centre + reach)),
    )
    sigma0 = min(robust_sigma(residuals(x, xz, normal)) for x in starts)
    theta, misfit, _ = solve(xz, normal, xz, normal, starts, sigma0, bounds, quick=True)
    assert np.allclose(theta, model.theta, rtol=0.0, atol=1e-9)
    robust = optimize.least_squares(
        misfit.residuals,
        starts[0],
        jac=misfit.jacobian,
        loss="soft_l1",
        f_scale=sigma0,
        x_scale="jac",
        bounds=bounds,
    )
    plain = optimize.least_squares(
        misfit.residuals, robust.x, jac=misfit.jacobian, bounds=bounds, x_scale="jac"
    )
    polished, converged = _polish(misfit, plain.x, bounds, GN_STEPS)
    assert converged
    assert np.max(np.abs(theta - polished)) < 1e-6
