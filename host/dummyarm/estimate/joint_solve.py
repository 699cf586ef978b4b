"""The joint model's least-squares solve (joint.py's eq. 30 model): a robust soft-L1 pass from
several starts, the outliers dropped, a plain pass, and its Gauss-Newton polish."""

from __future__ import annotations

import numpy as np
from scipy import optimize

from dummyarm.errors import DummyarmError
from dummyarm.estimate.model import Misfit, residuals
from dummyarm.estimate.numeric import lstsq, median

OUTLIER_SIGMAS = 5.0
BASIN_MM = 20.0  # a robust start this close to a minimum found is in its basin (_robust_solve)
BASIN_F_SCALE_MM = 1.0  # ... with soft-L1's scale at least this (mm) while they only look for a basin
BASIN_SAMPLES = 300  # the quick robust pass tells the basins apart on at most this many samples
POLISH_STEPS, POLISH_MM = 6, 1e-9  # the final solve's Gauss-Newton polish (_polish)
GN_STEPS = 20  # ... which, from the robust minimum, replaces the plain least_squares where it converges


def solve(
    xz: np.ndarray,
    normal: np.ndarray,
    xs: np.ndarray,
    ns: np.ndarray,
    starts: list[np.ndarray],
    sigma0: float,
    bounds: tuple[np.ndarray, np.ndarray],
    quick: bool,
) -> tuple[np.ndarray, Misfit, np.ndarray]:
    """The robust pass, the outliers dropped, the plain pass: (theta, its inliers' Misfit, inliers)."""
    dim = xz.shape[1]
    if quick:
        # the basins are told apart on at most BASIN_SAMPLES samples; the winner's robust minimum
        # on every sample is then one more (short) solve from inside it
        sub = -(-xs.shape[0] // BASIN_SAMPLES)
        robust = _robust_solve(Misfit(xs[::sub], ns[::sub]), starts, sigma0, bounds, BASIN_MM)
        if sub > 1:
            robust = _robust_solve(Misfit(xs, ns), [robust.x], sigma0, bounds, 0.0)
    else:
        robust = _robust_solve(Misfit(xs, ns), starts, sigma0, bounds, 0.0)
    r = residuals(robust.x, xz, normal)
    inliers = np.abs(r - median(r)) <= OUTLIER_SIGMAS * robust_sigma(r)
    if inliers.sum() < 2 * (dim + 2):
        raise DummyarmError(f"fit: only {int(inliers.sum())} samples agree with any arm model")
    misfit = Misfit(xz[inliers], normal[inliers])
    if quick:
        # Gauss-Newton from the robust minimum reaches the plain one by itself where every step
        # goes downhill and inside the bounds; elsewhere least_squares gets there first
        theta, converged = _polish(misfit, robust.x, bounds, GN_STEPS)
        if converged:
            return theta, misfit, inliers
    final = optimize.least_squares(  # bounded too: a short arc cannot run off to a straight line
        misfit.residuals, robust.x, jac=misfit.jacobian, bounds=bounds, x_scale="jac"
    )
    return (_polish(misfit, final.x, bounds, POLISH_STEPS)[0] if quick else final.x), misfit, inliers


def scaled_condition(jac: np.ndarray) -> float:
    """The condition number of J^T J with its columns scaled to unit norm (units drop out).

    NaN where a column is zero (a planar path in 3D seen from a start on its plane).
    """
    jtj = jac.T @ jac
    d = np.sqrt(np.diag(jtj))
    if not np.all(d > 0.0):
        return float("nan")
    return float(np.linalg.cond(jtj / np.outer(d, d)))


def _robust_solve(
    misfit: Misfit,
    starts: list[np.ndarray],
    sigma0: float,
    bounds: tuple[np.ndarray, np.ndarray],
    basin_mm: float,
) -> optimize.OptimizeResult:
    """The soft-L1 solve from every start; the lowest cost wins.

    A start whose iterate comes within `basin_mm` of a minimum already found is in that minimum's
    basin: it is stopped there (or not solved at all when it starts there), since it could only end
    at that minimum again (up to the solver's tolerance, which the final plain solve and its polish
    remove). Such a start runs only to learn its basin, with every parameter's scale 1 mm (they
    are all lengths) and soft-L1's scale at least BASIN_F_SCALE_MM: far from a minimum soft-L1
    weighs every sample as an outlier (sigma0 is hundredths of a mm on a clean twin path), the
    Jacobian's scale then starts the trust region at a few mm and the steps creep along the
    valley for tens of iterations. A start that reaches no known basin so is solved again from
    where it ended with the pass's own loss, so the costs compared are one loss's.
    """
    found: list[optimize.OptimizeResult] = []

    def near(x: np.ndarray) -> bool:
        return any(float(np.max(np.abs(x - f.x))) < basin_mm for f in found)

    def same_basin(x: np.ndarray) -> None:
        if near(x):
            raise StopIteration

    for x in starts:
        basins = bool(found) and basin_mm > 0.0
        if basins and near(x):
            continue
        sol = optimize.least_squares(
            misfit.residuals,
            x,
            jac=misfit.jacobian,
            loss="soft_l1",
            f_scale=max(sigma0, BASIN_F_SCALE_MM) if basins else sigma0,
            x_scale=1.0 if basins else "jac",
            bounds=bounds,
            callback=same_basin if basins else None,
        )
        if basins and sol.status != -2:  # a new basin: its minimum under the pass's own loss
            sol = optimize.least_squares(
                misfit.residuals,
                sol.x,
                jac=misfit.jacobian,
                loss="soft_l1",
                f_scale=sigma0,
                x_scale="jac",
                bounds=bounds,
            )
        if sol.status != -2:  # -2: stopped in a known basin
            found.append(sol)
    return min(found, key=lambda sol: sol.cost)


def _polish(
    misfit: Misfit, theta: np.ndarray, bounds: tuple[np.ndarray, np.ndarray], steps: int
) -> tuple[np.ndarray, bool]:
    """Gauss-Newton steps from theta until they stop moving it (< POLISH_MM): (theta, whether they did).

    least_squares stops within 1e-7..1e-4 mm of the minimum, where it stops depending on its
    start; the polish makes the answer the minimum's own. Every step taken lowers the cost; a step
    that would leave the bounds or raise the cost is not taken (a bounded answer is the solver's),
    and neither is one after `steps` steps: theta is then where the steps stopped.
    """
    r = misfit.residuals(theta)
    for _ in range(steps):
        step = lstsq(misfit.jacobian(theta), -r)
        nxt = theta + step
        if np.any(nxt <= bounds[0]) or np.any(nxt >= bounds[1]) or not np.all(np.isfinite(nxt)):
            break
        r_nxt = misfit.residuals(nxt)
        if r_nxt @ r_nxt > (r @ r) * (1.0 + 1e-12):  # a step uphill: the curvature is not GN's
            break
        theta, r = nxt, r_nxt
        if np.max(np.abs(step)) < POLISH_MM:
            return theta, True
    return theta, False


def robust_sigma(r: np.ndarray) -> float:
    return max(1.4826 * median(np.abs(r - median(r))), 1e-3)
