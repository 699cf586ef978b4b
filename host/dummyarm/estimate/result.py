"""The one result type every estimator returns, and the ground truth it is scored against."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class EstimateResult:
    """An identified arm model (eq. 1) and the limb pose it implies over the path.

    Lengths and positions in mm in the sagittal plane S, angles in rad. `elbow_xz_mm`, `q1_rad`
    and `q2_rad` follow the input path sample by sample (eqs. 21 and 29). Intervals are 95 %
    (lower, upper) pairs (HT and LS: from the geometric circle's covariance; fit: the joint
    model's). `l1_determined`, `l2_determined` and `shoulder_determined` are True only when that
    quantity is, with high confidence, within `tolerance_mm` of the truth (docs/method.md,
    "Honest flags"); `reasons` says why for each ("l1", "l2", "shoulder").
    """

    method: str
    l1_mm: float
    l2_mm: float
    shoulder_x_mm: float
    shoulder_z_mm: float
    elbow_xz_mm: np.ndarray
    q1_rad: np.ndarray
    q2_rad: np.ndarray
    runtime_s: float
    l1_ci95_mm: tuple[float, float] | None = None
    l2_ci95_mm: tuple[float, float] | None = None
    shoulder_x_ci95_mm: tuple[float, float] | None = None
    shoulder_z_ci95_mm: tuple[float, float] | None = None
    shoulder_y_ci95_mm: tuple[float, float] | None = None  # 3D variant only
    l1_determined: bool = True
    l2_determined: bool = True
    shoulder_determined: bool = True
    reasons: dict[str, str] = field(default_factory=dict)
    tolerance_mm: float = 10.0
    warnings: tuple[str, ...] = ()
    diagnostics: dict[str, float] = field(default_factory=dict)
    shoulder_y_mm: float | None = None  # 3D variant only: the shoulder's offset out of S
    theta: np.ndarray | None = None  # the solver's parameter vector (fit), to warm-start the next one

    @property
    def shoulder_xz_mm(self) -> np.ndarray:
        return np.array([self.shoulder_x_mm, self.shoulder_z_mm])

    def to_json(self) -> dict[str, object]:
        """The `--json` object (schema in docs/method.md); per-sample arrays are left out."""

        def num(v: float | None) -> float | None:  # JSON has no NaN: undetermined is null
            return None if v is None or not np.isfinite(v) else float(v)

        def pair(p: tuple[float, float] | None) -> list[float | None] | None:
            return None if p is None else [num(p[0]), num(p[1])]

        return {
            "method": self.method,
            "l1_mm": num(self.l1_mm),
            "l2_mm": num(self.l2_mm),
            "shoulder_x_mm": num(self.shoulder_x_mm),
            "shoulder_z_mm": num(self.shoulder_z_mm),
            "runtime_s": float(self.runtime_s),
            "l1_ci95_mm": pair(self.l1_ci95_mm),
            "l2_ci95_mm": pair(self.l2_ci95_mm),
            "shoulder_x_ci95_mm": pair(self.shoulder_x_ci95_mm),
            "shoulder_z_ci95_mm": pair(self.shoulder_z_ci95_mm),
            "l1_determined": bool(self.l1_determined),
            "l2_determined": bool(self.l2_determined),
            "shoulder_determined": bool(self.shoulder_determined),
            "determined_reason": dict(self.reasons),
            "tolerance_mm": float(self.tolerance_mm),
            "warnings": list(self.warnings),
            "shoulder_y_mm": num(self.shoulder_y_mm),
            "shoulder_y_ci95_mm": pair(self.shoulder_y_ci95_mm),
            "n_samples": int(self.q1_rad.size),
            "diagnostics": {k: num(v) for k, v in self.diagnostics.items()},
        }
