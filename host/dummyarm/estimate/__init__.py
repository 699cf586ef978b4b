"""Estimators of the arm's kinematics from the grasp path (paper Sec. III-C/D) and what uses them.

One input type (`dummyarm.arm.path.GraspPath`), one result base (`EstimateResult`: `PlanarResult`,
`SphereResult`) whose `model` (`PlanarArm`, `SphereArm`) has `params` and `residuals(path)`; every
estimator is
`estimate_xx(path, *, tolerance_mm, grasp_slip_mm, ...)`:

- `estimate_ht` (Upsilon_HT, eq. 20, Algorithm 1), `estimate_ls` (Upsilon_LS, eq. 28),
  `estimate_fit` (the joint model of eq. 30 with 95 % intervals), `estimate(path, method)`;
- `lift_needed` (observability), `OnlineEstimator`, `estimate_fit_3d` (sphere variant);
- `table1_metrics`/`table1_row`, `SafetyMonitor`. The arm model they fit (the frame S, the
  path type, eqs. 29/30, the truth) is `dummyarm.arm`.
"""

from dummyarm.estimate.api import METHODS, estimate
from dummyarm.estimate.joint import estimate_fit
from dummyarm.estimate.metrics import TABLE1_COLUMNS, Table1Metrics, table1_metrics, table1_row
from dummyarm.estimate.model import PlanarArm, SphereArm
from dummyarm.estimate.observability import lift_needed
from dummyarm.estimate.online import OnlineEstimator
from dummyarm.estimate.paper import estimate_ht, estimate_ls
from dummyarm.estimate.result import EstimateResult, PlanarResult, SphereResult
from dummyarm.estimate.safety import SafetyLimits, SafetyMonitor, SafetyReport
from dummyarm.estimate.sphere import estimate_fit_3d

__all__ = [
    "METHODS",
    "TABLE1_COLUMNS",
    "EstimateResult",
    "OnlineEstimator",
    "PlanarArm",
    "PlanarResult",
    "SafetyLimits",
    "SafetyMonitor",
    "SafetyReport",
    "SphereArm",
    "SphereResult",
    "Table1Metrics",
    "estimate",
    "estimate_fit",
    "estimate_fit_3d",
    "estimate_ht",
    "estimate_ls",
    "lift_needed",
    "table1_metrics",
    "table1_row",
]
