"""`fit`: l_h2, l_h1 and the shoulder jointly from the whole path in one model (eq. 30).

Every sample constrains the model: the elbow behind it, x_hG - l_h2 (cos psi, sin psi), lies
on the circle of radius l_h1 about the shoulder. That holds while the elbow rests on the table
(it is then the circle's point at q_h1 = 0) and while it lifts, so no phase has to be detected
and the shoulder is fitted, not chained from the elbow (the paper's stated weakness, Sec. V).
Residual r_i = |x_hG,i - l_h2 n_i - S| - l_h1, solved by scipy's least_squares: a robust pass
(soft-L1) from several starts, outliers beyond 5 robust sigmas dropped, then a plain pass, polished
by Gauss-Newton so its answer does not depend on which start won, whose heteroscedasticity-
consistent (sandwich) covariance, inflated by the residuals' correlation time, plus the grasp's
slip and play (a consider covariance, faults.py), gives the 95 % intervals.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import GraspPath
from dummyarm.arm.pose import joint_angles
from dummyarm.errors import DummyarmError
from dummyarm.estimate.decimate import unwrapped_span
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip, fault_covariance
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM, MARGIN_FIT_WITH_FAULTS, shoulder_radius_mm
from dummyarm.estimate.joint_solve import robust_sigma, scaled_condition, solve
from dummyarm.estimate.model import Misfit, PlanarArm, residuals
from dummyarm.estimate.numeric import correlation_time, lstsq_rank, row_medians
from dummyarm.estimate.paper import Z95, check_grasp_arc
from dummyarm.estimate.path import path_warnings, reduce_path
from dummyarm.estimate.quantiles import t975
from dummyarm.estimate.result import EstimateResult, build_result, timed

L2_GRID_MM = np.arange(50.0, 501.0, 2.0)  # the forearm lengths the initial profile tries
MAX_L1_HALFWIDTH_MM = 20.0  # the online lift advice's default target half-width for l_h1
SLIP_AUTOCORR = 0.5
MAX_START_SAMPLES = 1500  # the starting points and the robust pass use at most this many samples
ILL_CONDITION = 1e7  # scaled cond(J^T J) above it: the path leaves a flat valley (fit_joint_model)
# ... and at the first geometric start (l_h1 = 200 mm) above this: on the equality guard's paths it
# is 4e6-1e8 where the answer's is above ILL_CONDITION (lift5, lift10), at most 1.6e6 elsewhere
FLAT_AT_START = 1e6
PROFILE_CHUNK = 32  # candidate lengths scored at once by the starting profile
# The joint model's own misfit to a real arm (the grasp's compliance, the twin's contact): 1-sigma
# floors for (l1, l2, shoulder x, z[, y]) added to the covariance, so the 95 % intervals cover on
# the twin family (tests/bench/estimate_trust.py prints the coverage), not only on model paths.
MODEL_FLOOR_MM = np.array([0.5, 0.1, 0.5, 0.5, 0.5])
L1_MAX_MM = 2000.0  # bounds keep a short arc from running off to a straight line
L2_MAX_MM = 1000.0  # lag-1 residual autocorrelation above this: the model does not fit the path


@dataclass(frozen=True)
class JointModel:
    """theta = (l1_mm, l2_mm, shoulder position (2 or 3 coordinates, mm)) and its covariance (mm^2)."""

    theta: np.ndarray
    cov: np.ndarray
    sigma_mm: float  # rms residual of the inliers
    inliers: np.ndarray  # bool mask over the samples
    autocorr: float  # lag-1 autocorrelation of the residuals
    correlation_time: float  # samples; the covariance is inflated by it
    at_bound: bool = False  # a parameter ended on its bound: the path does not determine the model
    play_rad: float = 0.0  # the forearm-angle lag estimated from the residuals (faults.py)


def algebraic_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The algebraic circle (D = 2, eqs. 25-27) or sphere (D = 3) through (N, D) points: (centre, radius)."""
    mean = points.mean(axis=0)
    d = points - mean
    v = np.concatenate((d, -np.ones((d.shape[0], 1))), axis=1)
    w = np.einsum("ij,ij->i", d, d)
    u, rank = lstsq_rank(v, w)  # coplanar 3D points: the centre in their plane
    if rank < min(3, v.shape[1]):
        raise DummyarmError("the elbow samples are degenerate (collinear or coincident)")
    centre = u[:-1] / 2.0
    return centre + mean, float(np.sqrt(max(centre @ centre - u[-1], 1e-6)))


def _initial_guess(xz: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Profile over l_h2: the algebraic circle (eq. 25) through the elbow path each l_h2 implies.

    The elbow samples are linear in l_h2, so all candidates are solved at once; the one whose
    circle has the smallest median absolute geometric residual wins (robust to outliers). The
    circle of the winner is then re-fitted without the samples far off it.
    """
    dim, n = xz.shape[1], xz.shape[0]
    # the centred elbow samples of every candidate are d_k = a - l_k b, so the normal equations of
    # eq. 24 for every l_k are polynomials in l_k whose coefficients are sums over the samples:
    # those sums once (O(N)), then each candidate's small system (O(1))
    a, b = xz - xz.mean(axis=0), normal - normal.mean(axis=0)
    ll = L2_GRID_MM[:, None, None]
    aa, ab, bb = (np.einsum("ni,ni->n", p, q) for p, q in ((a, a), (a, b), (b, b)))
    vtv = np.empty((L2_GRID_MM.size, dim + 1, dim + 1))
    vtv[:, :dim, :dim] = a.T @ a - ll * (a.T @ b + b.T @ a) + ll**2 * (b.T @ b)
    side = -(a.sum(axis=0) - L2_GRID_MM[:, None] * b.sum(axis=0))
    vtv[:, :dim, dim] = vtv[:, dim, :dim] = side
    vtv[:, dim, dim] = n
    vtw = np.empty((L2_GRID_MM.size, dim + 1))
    # sum_n d_n |d_n|^2 with |d_n|^2 = aa - 2 l ab + l^2 bb, by powers of l
    coef = (aa @ a, -2.0 * (ab @ a) - aa @ b, bb @ a + 2.0 * (ab @ b), -(bb @ b))
    lv = L2_GRID_MM[:, None]
    vtw[:, :dim] = coef[0] + lv * (coef[1] + lv * (coef[2] + lv * coef[3]))
    vtw[:, dim] = -(aa.sum() - 2.0 * L2_GRID_MM * ab.sum() + L2_GRID_MM**2 * bb.sum())
    u = np.linalg.solve(vtv + 1e-9 * np.eye(dim + 1), vtw[:, :, None])[:, :, 0]
    centre = u[:, :dim] / 2.0
    radius = np.sqrt(np.maximum(np.sum(centre**2, axis=1) - u[:, dim], 1e-6))
    med = np.empty(L2_GRID_MM.size)
    best = np.inf  # the smallest median so far (a NaN circle, whose median argmin would pick, prunes none)
    prune = bool(np.isfinite(radius).all() and np.isfinite(centre).all())
    for c0 in range(0, L2_GRID_MM.size, PROFILE_CHUNK):  # a chunk's (K, N) temporaries stay in the cache
        ks = slice(c0, c0 + PROFILE_CHUNK)
        dist2 = np.zeros((L2_GRID_MM[ks].size, n))
        for j in range(dim):
            dj = np.multiply.outer(-L2_GRID_MM[ks], b[:, j])
            dj += a[:, j]
            dj -= centre[ks, j, None]
            dist2 += np.square(dj, out=dj)
        off = np.abs(np.sqrt(dist2, out=dist2) - radius[ks, None], out=dist2)
        # a row with fewer than `need` values <= best has its median above best: it cannot win the
        # argmin, so only the others' medians are taken (the same argmin, with its first-index ties)
        need = n // 2 + 1 if n % 2 else n // 2
        may = np.count_nonzero(off <= best, axis=1) >= need
        med[ks] = np.inf
        if may.any():
            rows = np.flatnonzero(may)
            med[c0 + rows] = row_medians(off[rows])
            best = min(best, float(med[ks].min())) if prune else best
    k = int(np.argmin(med))
    pts = xz - L2_GRID_MM[k] * normal
    keep = np.ones(pts.shape[0], dtype=bool)
    c, r = centre[k] + pts.mean(axis=0), float(radius[k])
    for _ in range(3):  # re-fit without the samples far off the circle (outliers)
        if keep.sum() <= dim + 1:
            break
        c, r = algebraic_sphere(pts[keep])
        geo_k = np.abs(np.linalg.norm(pts - c, axis=1) - r)
        keep = geo_k <= 3.0 * robust_sigma(geo_k[keep]) + 0.5
    return np.concatenate(([min(r, L1_MAX_MM / 2.0), L2_GRID_MM[k]], c))


def _starts(xz: np.ndarray, normal: np.ndarray) -> list[np.ndarray]:
    """Starting points for the robust solve: the profile's, and the task's own geometry.

    While most samples sit at the resting elbow, an algebraic circle can lock onto that cluster
    and a few outliers. The path itself says more: the arm starts extended along +x on the table
    (Sec. III-A), so the shoulder is about l_h1 behind the resting elbow; a few l_h1 are tried.
    """
    x0 = _initial_guess(xz, normal)
    rest = np.median(xz[: max(5, xz.shape[0] // 10)] - x0[1] * normal[: max(5, xz.shape[0] // 10)], axis=0)
    back = np.zeros(xz.shape[1])
    back[0] = 1.0
    starts = [x0] + [np.concatenate(([l1, x0[1]], rest - l1 * back)) for l1 in (200.0, 300.0, 450.0)]
    lo, hi = np.array([1.0, 1.0]) + 1e-6, np.array([L1_MAX_MM, L2_MAX_MM]) - 1e-6
    for x in starts:
        x[:2] = np.clip(x[:2], lo, hi)
    return starts


def fit_joint_model(
    xz: np.ndarray,
    normal: np.ndarray,
    x0: np.ndarray | None = None,
    warm_only: bool = False,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
) -> JointModel:
    """Solve the joint model on (N, D) grasp points and their (N, D) unit forearm axes.

    In S (D = 2) the axis is (cos psi, sin psi); in 3D (D = 3) the gripper's measured forearm
    axis. `x0` is tried as one more start (the online estimator passes its last solution);
    with `warm_only` it is the only start (a re-solve near a known answer). `grasp_slip_mm` is
    the slip along the forearm the intervals allow for (faults.py).
    """
    centre = xz.mean(axis=0)
    reach = L1_MAX_MM + L2_MAX_MM  # the shoulder is within an arm's reach of the path
    bounds = (
        np.concatenate(([1.0, 1.0], centre - reach)),
        np.concatenate(([L1_MAX_MM, L2_MAX_MM], centre + reach)),
    )
    # the starts and the robust pass need the path's shape, not all of a slow lift's samples
    step = -(-xz.shape[0] // MAX_START_SAMPLES)
    xs, ns = xz[::step], normal[::step]
    starts = [] if warm_only and x0 is not None else _starts(xs, ns)
    if x0 is not None:  # a warm start joins the others: it may come from a path not yet lifted
        starts.append(x0)
    # a near-coplanar 3D elbow path puts the algebraic sphere's centre far off: inside the bounds
    starts = [np.clip(x, np.add(bounds[0], 1e-6), np.subtract(bounds[1], 1e-6)) for x in starts]
    sigma0 = min(robust_sigma(residuals(x, xs, ns)) for x in starts)
    # a valley the path hardly constrains (a few degrees of elbow arc) has a floor flat for
    # millimetres: the polish would only pick another point of it, so there every start runs to its
    # end and least_squares' own answer stands. The first geometric start tells such a path already
    # (its conditioning is the arc's), sparing the quick pass; the answer's own conditioning settles it.
    flat = not scaled_condition(Misfit(xs, ns).jacobian(starts[min(1, len(starts) - 1)])) <= FLAT_AT_START
    theta, misfit, inliers = solve(xz, normal, xs, ns, starts, sigma0, bounds, quick=not flat)
    if not flat and scaled_condition(misfit.jacobian(theta)) > ILL_CONDITION:
        theta, misfit, inliers = solve(xz, normal, xs, ns, starts, sigma0, bounds, quick=False)
    xi, ni = misfit.xz_mm, misfit.normal
    r = misfit.residuals(theta)
    jac = misfit.jacobian(theta)
    n, p = jac.shape
    jtj = jac.T @ jac
    # not pinv: a direction the data cannot identify (coplanar 3D elbow samples) must show as an
    # infinite variance, not be projected away
    bread = np.linalg.inv(jtj) if np.linalg.cond(jtj) < 1e12 else np.full(jtj.shape, np.inf)
    meat = (jac * (r**2)[:, None]).T @ jac
    # HC1 sandwich; an infinite bread stays infinite (its product would be inf * 0 = NaN, with a
    # RuntimeWarning that reached the terminal when identify was stopped before the elbow lifted)
    cov = bread @ meat @ bread * (n / (n - p)) if np.isfinite(bread).all() else bread
    tau, rho = correlation_time(r)
    cov = cov * tau  # n samples carry the information of n / tau independent ones
    play = 0.0
    if np.isfinite(cov).all():  # the grasp's slip and play, which the residuals hide (faults.py)
        fault_cov, play = fault_covariance(theta, xi, ni, jac, r, tau, grasp_slip_mm)
        cov = cov + fault_cov
    lo, hi = bounds
    span = hi - lo
    at_bound = bool(np.any((theta - lo < 1e-3 * span) | (hi - theta < 1e-3 * span)))
    return JointModel(theta, cov, float(np.sqrt(np.mean(r**2))), inliers, rho, tau, at_bound, play)


def _ci(value: float, var: float, dof: int) -> tuple[float, float]:
    half = float(t975(dof) * np.sqrt(max(var, 0.0)))
    return (value - half, value + half)


@timed
def estimate_fit(
    path: GraspPath,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    x0: np.ndarray | None = None,
) -> EstimateResult:
    """The joint fit (eq. 30 over the whole path) with 95 % intervals; see the module docstring.

    `grasp_slip_mm` is the slip along the forearm (mm) the intervals allow for (faults.py); `x0`
    a start (l_h1, l_h2, shoulder x, z) tried beside the fit's own (the online estimator's last
    solution, `result.model.params`).
    """
    grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
    check_grasp_arc(path)
    work = reduce_path(path)
    model = fit_joint_model(work.xz_mm, work.normal, x0, grasp_slip_mm=grasp_slip_mm)
    l1, l2, sx, sz = (float(v) for v in model.theta)
    pose = joint_angles(path.xz_mm, path.psi_rad, l2, model.theta[2:4])
    dof = int(model.inliers.sum()) - 4
    model = dataclasses.replace(model, cov=model.cov + np.diag(MODEL_FLOOR_MM[:4]) ** 2)
    var = np.diag(model.cov)
    ci = [_ci(float(model.theta[k]), float(var[k]), dof) for k in range(4)]
    tq = t975(dof) / Z95
    halves = [(c[1] - c[0]) / 2.0 for c in ci]
    sh_radius = shoulder_radius_mm(model.cov[2:4, 2:4]) * tq
    arc_deg = float(np.rad2deg(unwrapped_span(pose[1])))  # chunked: q1 has a row per input sample
    bound = (
        ["the fit ended on a bound of its search (the path does not constrain it)"] if model.at_bound else []
    )
    hint = f" (elbow arc {arc_deg:.1f} deg; lift the elbow further)"
    if grasp_slip_mm > 0.0:
        hint += f"; the interval allows for a grasp slip of {grasp_slip_mm:g} mm (--grasp-slip-mm)"
    return build_result(
        "fit",
        PlanarArm(l1, l2, sx, sz),
        pose,
        0.0,  # `timed` sets the whole call's
        dict(zip(("l1", "l2", "shoulder_x", "shoulder_z"), ci, strict=True)),
        (halves[0], halves[1], sh_radius),
        {"l1": bound, "l2": bound, "shoulder": bound},
        tolerance_mm,
        fit_warnings(model) + path_warnings(path),
        {
            "elbow_arc_deg": arc_deg,
            "residual_rms_mm": model.sigma_mm,
            "outliers": float((~model.inliers).sum()),
            "residual_autocorr": model.autocorr,
            "correlation_time_samples": model.correlation_time,
            "play_deg": float(np.rad2deg(model.play_rad)),
            "grasp_slip_mm": grasp_slip_mm,
            "l1_halfwidth_mm": halves[0],
            "l2_halfwidth_mm": halves[1],
            "shoulder_radius_mm": sh_radius,
        },
        margin=MARGIN_FIT_WITH_FAULTS,
        l1_hint=hint,
    )


def fit_warnings(model: JointModel) -> list[str]:
    """What a joint fit (planar or 3D) tells about its samples: outliers left out, systematic residuals."""
    out = []
    n_out = int((~model.inliers).sum())
    if n_out:
        out.append(f"{n_out} outlier sample(s) left out of the fit")
    if model.autocorr > SLIP_AUTOCORR:
        out.append(
            f"the residuals are systematic (lag-1 autocorrelation {model.autocorr:.2f}): the grasp may "
            f"have slipped or the shoulder moved; intervals are widened "
            f"{np.sqrt(model.correlation_time):.1f}x for it"
        )
    return out
