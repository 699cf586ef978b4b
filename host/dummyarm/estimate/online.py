"""Online estimation: the joint fit (joint.py) updated sample by sample, for live use.

Interface (what a caller feeding a live robot uses, one call per sample):

    online = OnlineEstimator(tolerance_mm=10.0)
    state = online.update(t_s, x_mm, z_mm, psi_rad)   # O(1): an OnlineState, every sample
    result = online.result()                          # the batch fit on everything so far (costly)

`OnlineState` has the current l_h1, l_h2, shoulder, their 95 % half-widths and the same honest
flags as the batch fit (`flags.decide`). Until the grasp path has turned 10 deg nothing is
identifiable and the state's values are NaN.

How it stays cheap: a recursive Gauss-Newton update (recursive least squares on the joint
model's residual, linearised at the current estimate: one 4x4 rank-one update per sample, a
sample beyond 5 sigma skipped as an outlier) carries the estimate between re-solves, once the
last solve determined every parameter to +-50 mm (before the lift it would diverge). A re-solve
(`online_solve.solve`, this module's own Levenberg-Marquardt, not the batch fit's scipy) runs in
slices of WORK_PER_UPDATE points evaluated per sample, so it spreads over 10-40 samples instead
of costing one sample 50-400 ms; once done, the samples that came meanwhile are replayed onto
it, so the estimate is what an instantaneous solve would have given, a few samples late. A
re-solve starts when the number of samples has doubled (grown by 25 % while l_h1 is loose), or,
when 20 samples in a row do not fit the model (the lift began), once it has grown by 5 %: on a
slow lift the humerus may show only in the last 10 % of the samples. The re-solves' sample
counts grow geometrically, so the total work over N samples is O(N): the median update takes
about 0.1 ms, the mean 0.2-0.35 ms at 300 samples on a loaded machine, the slowest a few ms
(`tests/bench/estimate_online_bench.py`). LS's forearm circle is kept as eq. 24's running sums
(`grasp_radius_mm`), exact at every sample. The slip budget's consider covariance (every slip
shape of faults.py) is computed at each re-solve and refreshed at the current estimate after every
2 % more samples (O(N) each, so O(N) in all): the shapes follow the rise, which may come late.

Why one file of over 300 lines: the recursive update, the sliced re-solve and the replay of the
samples that came during it share one buffer and one parameter state; the solver itself is
`online_solve`.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import GraspPath
from dummyarm.errors import DummyarmError
from dummyarm.estimate.circle import Circle
from dummyarm.estimate.faults import (
    DEFAULT_GRASP_SLIP_MM,
    Z95,
    check_grasp_slip,
    slip_covariance,
    slip_shifts,
)
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM, Flag, decide, shoulder_radius_mm
from dummyarm.estimate.joint import L1_MAX_MM, L2_MAX_MM, MODEL_FLOOR_MM, estimate_fit
from dummyarm.estimate.model import jacobian, residuals
from dummyarm.estimate.numeric import correlation_time
from dummyarm.estimate.online_person import PersonBudget
from dummyarm.estimate.online_solve import STEP_WORK, Solution, solve
from dummyarm.estimate.paper import L1_PLAUSIBLE_MM
from dummyarm.estimate.result import EstimateResult
from dummyarm.estimate.shoulder_motion import widen
from dummyarm.estimate.tissue import block_tissue

SEED_PSI_SPAN_RAD = np.deg2rad(10.0)  # the first batch solve waits for this much turn
MIN_SEED_SAMPLES = 30
SEED_SAMPLES = 1000  # a batch re-solve uses at most this many evenly spaced samples
# A re-solve's work per sample, in points evaluated (online_solve.STEP_WORK counts a step's own
# overhead as that many points): about 0.3-0.6 ms on this machine, so a re-solve spreads over
# 10-40 samples and the mean update stays well under 1 ms.
WORK_PER_UPDATE = 5000
OUTLIER_SIGMAS = 5.0
# Before the elbow has lifted, l_h1 and the shoulder are unknown and a linearisation about the
# seed would diverge: updates start once every parameter's half-width is below this.
LINEAR_HALFWIDTH_MM = 50.0
MAX_REJECTED = 20
REJECTED_RESEED_GROWTH = 1.05  # a re-solve after MAX_REJECTED misfits waits for this growth
TIGHT_MM = 2.0  # below this l_h1 half-width and shoulder radius, re-solves go back to doubling
CLOSED_LOOP_RESEED_GROWTH = 1.10  # identify's loop: re-solve after 10 % more samples while loose
SLIP_REFRESH_GROWTH = 1.02  # the slip's consider covariance is refreshed after 2 % more samples


class _RunningCircle:
    """Eq. 24's V^T V and V^T W accumulated sample by sample (about the first sample, for conditioning)."""

    def __init__(self) -> None:
        self.origin: np.ndarray | None = None
        self.vtv = np.zeros((3, 3))
        self.vtw = np.zeros(3)

    def add(self, x: float, z: float) -> None:
        if self.origin is None:
            self.origin = np.array([x, z])
        dx, dz = x - self.origin[0], z - self.origin[1]
        v = np.array([dx, dz, -1.0])
        self.vtv += np.outer(v, v)
        self.vtw += v * (dx * dx + dz * dz)

    def circle(self) -> Circle | None:
        try:
            u = np.linalg.solve(self.vtv, self.vtw)
        except np.linalg.LinAlgError:
            return None
        r2 = (u[0] / 2) ** 2 + (u[1] / 2) ** 2 - u[2]
        if r2 <= 0 or self.origin is None:
            return None
        return Circle(float(np.sqrt(r2)), u[0] / 2 + self.origin[0], u[1] / 2 + self.origin[1], float("nan"))


@dataclass(frozen=True)
class OnlineState:
    """The estimate after `n_samples` samples (mm); NaN until the path has turned enough."""

    n_samples: int
    l1_mm: float
    l2_mm: float
    shoulder_x_mm: float
    shoulder_z_mm: float
    l1_halfwidth_mm: float
    l2_halfwidth_mm: float
    shoulder_radius_mm: float
    l1: Flag
    l2: Flag
    shoulder: Flag

    @property
    def l1_determined(self) -> bool:
        return self.l1.determined

    @property
    def l2_determined(self) -> bool:
        return self.l2.determined

    @property
    def shoulder_determined(self) -> bool:
        return self.shoulder.determined


class OnlineEstimator:
    """Feed samples with `update` (cheap, every sample); `result()` is the batch fit on all of them."""

    def __init__(
        self,
        tolerance_mm: float = DEFAULT_TOLERANCE_MM,
        grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
        loose_reseed_growth: float | None = None,
        shoulder_motion_mm: float = 0.0,
        tissue_mm: float = 0.0,
    ) -> None:
        """`loose_reseed_growth`: while l_h1 or the shoulder is wider than TIGHT_MM, re-solve once
        the samples grow by this factor (a closed loop that stops once both are tight wants the
        interval's shrinking seen soon); None keeps the doubling, which ends at the batch fit.
        `shoulder_motion_mm` and `tissue_mm`: a person's allowances, as `api.estimate`'s
        (online_person.py); 0, the dummy's, leaves every output as it was."""
        self.person = PersonBudget(shoulder_motion_mm, tissue_mm)
        self.tolerance_mm = tolerance_mm
        self._loose_growth = loose_reseed_growth
        # the slip along the forearm the intervals allow for, as the batch fit's (faults.py)
        self.grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
        self._slip_cov = np.zeros((4, 4))  # its consider covariance (_refresh_slip)
        self._slip_next = np.iinfo(np.int64).max  # the sample count of its next refresh
        self._buf = np.empty((256, 4))
        self._n = 0
        self._grasp = _RunningCircle()
        self._theta: np.ndarray | None = None
        self._linear = False  # the seed determines every parameter well enough to linearise about it
        self._at_bound = False
        self._seeded_at = 0
        self._rejected = 0  # outliers in a row: many mean the path left the model (the lift began)
        self._p = np.zeros((4, 4))  # (sum j j^T)^-1: the covariance per unit residual variance
        self._sum_r2 = 0.0
        self._n_fit = 0
        self._tau = 1.0
        self._next_seed = MIN_SEED_SAMPLES
        self._job: Generator[int, None, None] | None = None  # a re-solve in progress
        self._job_n = 0  # the samples it started from
        self._replaying = False  # the re-solve is replaying the samples that came during it
        self._psi_min = np.inf
        self._psi_max = -np.inf
        self._lo = np.array([1.0, 1.0, -np.inf, -np.inf])
        self._hi = np.array([L1_MAX_MM, L2_MAX_MM, np.inf, np.inf])

    def __len__(self) -> int:
        return self._n

    def grasp_radius_mm(self) -> float | None:
        """The LS forearm length l_h2 so far (eq. 27), from the running sums alone."""
        c = self._grasp.circle()
        return None if c is None else c.r_mm

    def update(self, t_s: float, x_mm: float, z_mm: float, psi_rad: float) -> OnlineState:
        """Add one sample (s, mm, mm, rad) and return the estimate so far."""
        row = (t_s, x_mm, z_mm, psi_rad)
        if not all(np.isfinite(v) for v in row):
            raise DummyarmError(f"online estimator: sample {self._n} has NaN/inf values")
        if self._n and t_s <= self._buf[self._n - 1, 0]:
            raise DummyarmError(f"online estimator: sample {self._n} is not later than the one before")
        if self._n == self._buf.shape[0]:
            self._buf = np.concatenate((self._buf, np.empty_like(self._buf)))
        self._buf[self._n] = row
        self._n += 1
        self._grasp.add(x_mm, z_mm)
        self._psi_min, self._psi_max = min(self._psi_min, psi_rad), max(self._psi_max, psi_rad)
        if self._theta is not None and not self._replaying:  # a replay reaches this sample itself
            self._step(np.array([[x_mm, z_mm]]), np.array([[np.cos(psi_rad), np.sin(psi_rad)]]))
        if (
            self._job is None
            and self._n >= self._next_seed
            and self._psi_max - self._psi_min >= SEED_PSI_SPAN_RAD
        ):
            self._seed()
        if self._job is not None:
            self._advance()
        elif self._linear and self._n >= self._slip_next:
            self._refresh_slip(self._n)
        return self.state()

    def _seed(self) -> None:
        """Start a re-solve on the samples so far; `_advance` runs it a slice per sample."""
        self._job = self._resolve(self._n, self._theta, self._linear)
        self._job_n = self._n

    def _resolve(self, n: int, warm: np.ndarray | None, warm_only: bool) -> Generator[int, None, None]:
        """Solve on the first n samples (at most SEED_SAMPLES evenly spaced), adopt it, replay the rest.

        Yields the work done (points evaluated). Until the solve is adopted the recursive update
        goes on with the old model; then the samples that came meanwhile are replayed onto the
        new one, as if the solve had taken no time, and the update of new samples waits for that.
        """
        b = self._buf[:n]
        step = -(-n // SEED_SAMPLES)  # the solve needs the path's shape, not every sample
        xz, nrm = b[::step, 1:3].copy(), np.column_stack((np.cos(b[::step, 3]), np.sin(b[::step, 3])))
        try:
            solution = yield from solve(xz, nrm, warm, warm_only)
        except DummyarmError:
            self._next_seed = 2 * n
            return
        self._adopt(solution)
        yield n
        self._replaying = True
        i = n
        while i < self._n:
            row = self._buf[i]
            self._step(row[None, 1:3], np.array([[np.cos(row[3]), np.sin(row[3])]]))
            i += 1
            yield STEP_WORK
        self._replaying = False

    def _advance(self) -> None:
        """Spend this sample's share of the re-solve (WORK_PER_UPDATE points)."""
        budget = WORK_PER_UPDATE
        try:
            while budget > 0:
                budget -= next(self._job)
        except StopIteration:
            self._job = None

    def _adopt(self, solution: Solution) -> None:
        """Re-seed the recursive update from a finished solve of the first `_job_n` samples."""
        b = self._buf[: self._job_n]
        xz, nrm = b[:, 1:3], np.column_stack((np.cos(b[:, 3]), np.sin(b[:, 3])))
        theta = solution.theta
        r = residuals(theta, xz, nrm)
        inl = np.abs(r - np.median(r)) <= OUTLIER_SIGMAS * max(1.4826 * float(np.median(np.abs(r))), 1e-3)
        jac = jacobian(theta, xz[inl], nrm[inl])
        jtj = jac.T @ jac
        self._p = np.linalg.inv(jtj) if np.linalg.cond(jtj) < 1e12 else np.eye(4) * 1e12
        self._theta = theta.copy()
        self._n_fit = int(inl.sum())
        self._sum_r2 = float(np.sum(r[inl] ** 2))
        self._tau = correlation_time(r[inl])[0]
        self._refresh_slip(self._job_n, inl)
        n = self._job_n  # the schedule counts from the samples the solve saw
        self._next_seed = 2 * n
        self._seeded_at = n
        hw = Z95 * np.sqrt(np.maximum(np.diag(self._p) * self._sum_r2 / self._n_fit * self._tau, 0.0))
        plausible = L1_PLAUSIBLE_MM[0] <= theta[0] <= L1_PLAUSIBLE_MM[1]  # not a circle at rest
        self._linear = bool(np.all(hw < LINEAR_HALFWIDTH_MM)) and not solution.at_bound and plausible
        self._at_bound = solution.at_bound
        self._rejected = 0
        if self._loose_growth is not None and self._linear and self._loose():
            # the budgeted slip's share (kept from this solve) still widens l_h1 or the shoulder:
            # only a re-solve sees how the arc has grown, so look again after 10 % more samples
            # (a closed-loop lift stops as soon as both are tight; still O(N) in all)
            self._next_seed = int(np.ceil(self._loose_growth * n))
        if not self._linear:  # l_h1 still loose: look again after 25 % more samples, not 100 %,
            # and after 5 % once a humerus shows (the lift is under way, perhaps in its last samples)
            growth = REJECTED_RESEED_GROWTH if plausible and not solution.at_bound else 1.25
            self._next_seed = int(np.ceil(growth * n))
        if theta[0] < L1_PLAUSIBLE_MM[0]:
            # the elbow has not lifted (a small l_h1 fits a resting elbow, with any l_h2: its
            # elbow path is a circle about the resting elbow): re-solve once the lift begins
            self._next_seed = np.iinfo(np.int64).max
        elif solution.at_bound:  # an arc too short yet (l_h1 ran to its bound): re-solve soon
            self._next_seed = int(np.ceil(1.25 * n))

    def _refresh_slip(self, n: int, inliers: np.ndarray | None = None) -> None:
        """How far a slip within the budget, of any shape the residuals do not rule out, moves
        theta (faults.slip_shifts), on the first n samples at the current theta. Refreshed as the
        samples grow by SLIP_REFRESH_GROWTH between re-solves: the shapes follow the rise and
        the elevation, and a longer arc shrinks what a slip can do (O(n) each, so O(N) in all)."""
        b = self._buf[:n]
        xz, nrm = b[:, 1:3], np.column_stack((np.cos(b[:, 3]), np.sin(b[:, 3])))
        theta = self._theta
        r = residuals(theta, xz, nrm)
        if inliers is None:
            sigma = max(1.4826 * float(np.median(np.abs(r - np.median(r)))), 1e-3)
            inliers = np.abs(r - np.median(r)) <= OUTLIER_SIGMAS * sigma
        jac = jacobian(theta, xz[inliers], nrm[inliers])
        shifts = slip_shifts(theta, xz[inliers], nrm[inliers], jac, r[inliers], self._tau, self.grasp_slip_mm)
        self._slip_cov = slip_covariance(shifts)
        if self.person.active:
            self.person.refresh(theta, xz[inliers], nrm[inliers])
        self._slip_next = int(np.ceil(SLIP_REFRESH_GROWTH * n))

    def _loose(self) -> bool:
        st = self.state()
        return bool(st.l1_halfwidth_mm > TIGHT_MM or st.shoulder_radius_mm > TIGHT_MM)

    def _step(self, xz: np.ndarray, nrm: np.ndarray) -> None:
        """One recursive Gauss-Newton update with the new sample (skipped if it is an outlier)."""
        theta = self._theta
        r = float(residuals(theta, xz, nrm)[0])
        sigma = np.sqrt(self._sum_r2 / max(self._n_fit, 1))
        if abs(r) > OUTLIER_SIGMAS * max(sigma, 0.05):
            self._rejected += 1
            if self._rejected > MAX_REJECTED:
                # the path left the last solve's model (the elbow began to lift): that is new
                # information, and on a slow lift all of it may come in the last 25 % of the
                # samples, so re-solve once the count has grown by 5 %; still O(N) in all
                self._next_seed = min(self._next_seed, int(np.ceil(REJECTED_RESEED_GROWTH * self._seeded_at)))
            return
        self._rejected = 0
        if not self._linear:  # the seed is kept until the next solve
            return
        j = jacobian(theta, xz, nrm)[0]
        pj = self._p @ j
        k = pj / (1.0 + j @ pj)
        self._theta = np.clip(theta - k * r, self._lo, self._hi)
        self._p = self._p - np.outer(k, pj)
        self._sum_r2 += r * r
        self._n_fit += 1

    def state(self) -> OnlineState:
        nan = float("nan")
        if self._theta is None:
            none = Flag(False, "not determined: the grasp path has not turned 10 deg yet")
            return OnlineState(self._n, nan, nan, nan, nan, np.inf, np.inf, np.inf, none, none, none)
        sigma2 = self._sum_r2 / max(self._n_fit - 4, 1)
        cov = self._p * sigma2 * self._tau + np.diag(MODEL_FLOOR_MM[:4]) ** 2 + self._slip_cov
        hw1, hw2 = (Z95 * float(np.sqrt(max(cov[k, k], 0.0))) for k in (0, 1))
        hw1, sh = self.person.widths(hw1, shoulder_radius_mm(cov[2:, 2:]))
        tol = self.tolerance_mm
        l1, l2, sx, sz = (float(v) for v in self._theta)
        bound = ["the last batch solve ended on a bound of its search"] if self._at_bound else []
        lifted = bound + (
            [f"l_h1 = {l1:.0f} mm is no humerus: the elbow has not lifted yet"]
            if l1 < L1_PLAUSIBLE_MM[0]
            else []
        )
        flags = self.person.flags(
            self.person.decide("l_h1", hw1, tol, lifted),
            decide("fit", "l_h2", hw2, tol, bound),
            self.person.decide("shoulder", sh, tol, lifted),
            tol,
        )
        return OnlineState(self._n, l1, l2, sx, sz, hw1, hw2, sh, *flags)

    def path(self) -> GraspPath:
        """Every sample so far as a path."""
        b = self._buf[: self._n]
        return GraspPath(b[:, 0].copy(), b[:, 1].copy(), b[:, 2].copy(), b[:, 3].copy())

    def result(self) -> EstimateResult:
        """The batch fit (`estimate_fit`) on every sample so far, warm-started from the online
        estimate, with a person's allowances as `api.estimate` makes them."""
        path = self.path()
        result = estimate_fit(
            path, x0=self._theta, tolerance_mm=self.tolerance_mm, grasp_slip_mm=self.grasp_slip_mm
        )
        result = widen(result, result.elbow_xz_mm, self.person.shoulder_motion_mm)
        return block_tissue(result, path.xz_mm, self.person.tissue_mm)
