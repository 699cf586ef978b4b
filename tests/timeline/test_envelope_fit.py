"""The envelope's line (Moon, Skelly and Towsley's linear program) solved on the lower convex
hull, against scipy's HiGHS on the same program: never over a point, never lower at the mean time
than HiGHS's answer by more than HiGHS's own tolerance, and the slope within the drift bound."""

from __future__ import annotations

import numpy as np
import pytest
from dummyarm.timeline.envelope import _FLAT, Envelope
from scipy.optimize import linprog


def highs(xc, yc, max_drift):
    n, mean_x = len(xc), float(xc.mean())
    res = linprog(
        c=[-1.0, -mean_x + _FLAT, mean_x + _FLAT],
        A_ub=np.column_stack([np.ones(n), xc, -xc]),
        b_ub=yc,
        bounds=[(None, None), (0.0, max_drift), (0.0, max_drift)],
        method="highs",
    )
    assert res.success
    return float(res.x[0]), float(res.x[1] - res.x[2])


def objective(a, b, xc):
    return a + b * xc.mean() - _FLAT * abs(b)


@pytest.mark.parametrize("max_drift", [0.01, 0.001])
def test_the_hull_solution_is_the_programs_optimum(max_drift):
    rng = np.random.default_rng(11)
    for case in range(150):
        n = int(rng.integers(3, 81))
        x = np.sort(rng.uniform(0.0, rng.uniform(2.0, 30.0), n))
        drift = rng.uniform(-1.5, 1.5) * max_drift  # beyond the bound in a third of the cases
        y = drift * x + rng.exponential(rng.choice([1e-5, 2e-4, 3e-3]), n)
        if case % 5 == 0:
            y[rng.integers(0, n, 3)] += 0.01  # windows whose every sample came late
        if case % 7 == 0:
            x[1] = x[0]  # two minima at one device time
        xc, yc = x - x[-1], y - y.min()
        a, b = Envelope(max_drift=max_drift, window_s=0.25, history=80, latency_floor_s=1e-3)._envelope(
            xc, yc
        )
        ref_a, ref_b = highs(xc, yc, max_drift)

        assert abs(b) <= max_drift
        assert np.max(a + b * xc - yc) <= 1e-15, case  # under every minimum
        assert objective(a, b, xc) >= objective(ref_a, ref_b, xc) - 1e-7, case
        assert abs(b - ref_b) <= 1e-4 * max_drift + 1e-6, case
