"""What every estimator does to its input path first: check its units, list its gaps, bound its size."""

from __future__ import annotations

import numpy as np

from dummyarm.arm.path import GraspPath
from dummyarm.errors import DummyarmError
from dummyarm.estimate.decimate import arc_length_means, unwrap_chunked

MAX_ESTIMATION_SAMPLES = 20000  # longer paths are decimated by arc length first (`decimate`)


def check_units(path: GraspPath) -> None:
    """A one-line error when psi or the lengths are plainly not in rad and mm (the likely unit named)."""
    psi_max = float(np.max(np.abs(path.psi_rad)))
    if psi_max > 2.0 * np.pi + 0.1:
        raise DummyarmError(
            f"psi reaches {psi_max:.1f}, beyond +-2 pi rad: it looks like degrees; pass --psi-unit deg "
            "(or convert psi to radians)"
        )
    span = float(np.ptp(unwrap_chunked(path.psi_rad)))
    extent = max(float(np.ptp(path.x_mm)), float(np.ptp(path.z_mm)))
    if span < np.deg2rad(5.0):
        return  # no arc: the estimators say so
    radius = extent / span  # about the forearm's length for an arc, in the file's unit
    if radius < 1.0:
        raise DummyarmError(
            f"the path spans only {extent:.3g} length units for a {np.rad2deg(span):.0f} deg turn: "
            "it looks like metres (mm expected); pass --length-unit m"
        )
    if radius < 25.0:
        raise DummyarmError(
            f"the path spans only {extent:.3g} length units for a {np.rad2deg(span):.0f} deg turn: "
            "it looks like centimetres (mm expected); pass --length-unit cm"
        )


def path_warnings(path: GraspPath) -> list[str]:
    """What every method reports about its input: rows dropped on reading, gaps with their times."""
    out = list(path.notes)
    gaps = np.flatnonzero(path.gap_after)
    if gaps.size:
        listed = ", ".join(
            f"t = {path.t_s[i]:.2f} s ({path.t_s[i + 1] - path.t_s[i]:.2f} s)" for i in gaps[:5]
        )
        more = f" and {gaps.size - 5} more" if gaps.size > 5 else ""
        out.append(f"{gaps.size} gap(s) in the samples: {listed}{more}")
    return out


def reduce_path(path: GraspPath, max_samples: int = MAX_ESTIMATION_SAMPLES) -> GraspPath:
    """The path the estimators work on: unchanged up to max_samples, else decimated by arc length.

    Each point of a longer path is the mean of the samples along an equal length of path
    (`decimate.arc_length_means`), so a robot at rest or moving slowly does not weight the fit by
    the time it spent there. Bins never straddle a gap, and the result carries the gaps.
    Memory stays bounded and time linear however long the recording.
    """
    if len(path) <= max_samples:
        return path
    means, gaps, _ = arc_length_means(
        path.t_s, path.x_mm, path.z_mm, path.psi_rad, path.gap_after, max_samples
    )
    return GraspPath(means[:, 0], means[:, 1], means[:, 2], means[:, 3], notes=path.notes, gaps=gaps)
