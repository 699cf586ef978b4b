"""Estimators by name: the one entry point the CLI, the online estimator and notebooks share."""

from __future__ import annotations

from collections.abc import Callable

from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM
from dummyarm.estimate.joint import estimate_fit
from dummyarm.estimate.paper import estimate_ht, estimate_ls
from dummyarm.estimate.plausible import block_implausible
from dummyarm.estimate.result import EstimateResult, timed
from dummyarm.estimate.shoulder_motion import check_shoulder_motion, widen
from dummyarm.estimate.sphere import estimate_fit_3d
from dummyarm.estimate.tissue import block_tissue, check_tissue

METHODS: dict[str, Callable[..., EstimateResult]] = {
    "ht": estimate_ht,
    "ls": estimate_ls,
    "fit": estimate_fit,
    "fit3d": timed(estimate_fit_3d),  # a path in S is taken as 3D with y = 0 (and reported planar)
}
METHODS_2D = ("ht", "ls", "fit")  # what `--method all` runs on a path in S


def estimate(
    path: GraspPath | GraspPath3D,
    method: str = "fit",
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    shoulder_motion_mm: float = 0.0,
    tissue_mm: float = 0.0,
    subject: str = "dummy",
    **options: object,
) -> EstimateResult:
    """Run one estimator by name: "ht", "ls", "fit" or "fit3d" (fit3d also takes a GraspPath3D).

    Every estimator takes the path and the same keywords: `tolerance_mm` (the flags' bound) and
    `grasp_slip_mm` (the slip of the grasp along the forearm the intervals allow for, faults.py);
    `shoulder_motion_mm` how far the shoulder may move over the lift (a person's: shoulder_motion.py;
    0, the dummy's fixed shoulder, leaves every output as it was); `tissue_mm` the give of a
    person's soft tissue at the grasp the planar methods' l_h2 flag allows for (tissue.py; 0, the
    dummy's rigid ring, leaves every output as it was); `subject` whose shoulder fit3d models
    ("dummy": the dummy's own chain of offset axes; "person": a ball joint, sphere.py); `options`
    are a method's own (`bin_mm` for ht, `x0` for fit, `chain` for fit3d: the dummy's shoulder
    chain, dummy_chain.py).
    """
    try:
        fn = METHODS[method]
    except KeyError:
        raise DummyarmError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}") from None
    shoulder_motion_mm = check_shoulder_motion(shoulder_motion_mm)
    slip = check_grasp_slip(grasp_slip_mm)
    tissue_mm = check_tissue(tissue_mm)
    if method == "fit3d":
        motion = shoulder_motion_mm
        result = fn(
            path,
            tolerance_mm=tolerance_mm,
            grasp_slip_mm=slip,
            shoulder_motion_mm=motion,
            subject=subject,
            **options,
        )
    else:
        result = fn(path, tolerance_mm=tolerance_mm, grasp_slip_mm=slip, **options)
        result = widen(result, result.elbow_xz_mm, shoulder_motion_mm)
        result = block_tissue(result, path.xz_mm, tissue_mm)
    return block_implausible(result)
