"""What every estimator does to its input path first: check its units, list its gaps, bound its size."""

from __future__ import annotations

import numpy as np

from dummyarm.arm.path import LENGTH_UNITS_MM, MIN_GAP_S, GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate.decimate import arc_length_means, unwrap_chunked

MAX_ESTIMATION_SAMPLES = 20000  # longer paths are decimated by arc length first (`decimate`)


# What an arm's lengths can be, mm. The dummy's (params.toml: l_h1 250-350, l_h2 170-220) lie well
# inside a person's, whose humerus or grasp distance is at most about SEGMENT_MAX_MM; so the grasp
# is at most 2 SEGMENT_MAX_MM from the shoulder, and two grasp points at most twice that apart.
SEGMENT_MAX_MM = 450.0
PATH_SPAN_MAX_MM = 4.0 * SEGMENT_MAX_MM
# A path's extent over the forearm's turn is about the grasp distance l_h2 (a turn about the elbow)
# or more (the humerus moving too): along its widest axis at least 2 l_h2 sin(turn / 2) /
# (turn sqrt 3), 0.37 l_h2 for a turn of 180 deg, 62 mm for the dummy's shortest l_h2. Below this
# the unit is not mm.
TURN_RADIUS_MIN_MM = 25.0
MIN_TURN_RAD = np.deg2rad(5.0)  # below this there is no arc to scale by: the estimators say so
_UNIT_NAMES = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}


def extent(a: np.ndarray) -> float:
    """np.ptp of a 1-D array, the same value, without its wrapper (every estimate takes several)."""
    return float(a.max()) - float(a.min())


def _turn_rad(path: GraspPath | GraspPath3D, psi_range: tuple[float, float] | None = None) -> float:
    """The largest angle the forearm turns through: psi's unwrapped span, or the widest pair of axes.

    `psi_range`: psi's (min, max), if known: the span when no step of psi needs unwrapping.
    """
    if isinstance(path, GraspPath):
        psi = unwrap_chunked(path.psi_rad)
        if psi is path.psi_rad and psi_range is not None:
            return psi_range[1] - psi_range[0]
        return extent(psi)
    step = -(-len(path.t_s) // 400)  # 400 axes: the widest pair to well under a degree, 160 k dots
    u = path.forearm_axis[::step]
    return float(np.arccos(np.clip(np.min(u @ u.T), -1.0, 1.0)))


def check_units(path: GraspPath | GraspPath3D, length_unit: str = "mm") -> float:
    """A one-line error when psi or the lengths are plainly not in rad and the stated unit; else the turn.

    `path` is in mm and rad already (converted from `length_unit`, the unit the file was read in);
    the error names the option that reads it right. Too large: the path spans more than any arm
    reaches (PATH_SPAN_MAX_MM). Too small: its extent over the forearm's turn is below
    TURN_RADIUS_MIN_MM, no arm's grasp distance. Returns the largest angle (rad) the forearm turns
    through (a path in S: psi's unwrapped span).
    """
    return checked_extents(path, length_unit)[0]


def checked_extents(path: GraspPath | GraspPath3D, length_unit: str = "mm") -> tuple[float, float]:
    """`check_units`, returning (its turn, the extent along x plus along z in mm), each found once.

    A 3D path's second value is its extent along its widest axis.
    """
    if isinstance(path, GraspPath):
        psi_range = (float(path.psi_rad.min()), float(path.psi_rad.max()))
        psi_max = max(psi_range[1], -psi_range[0])  # max |psi|
        if psi_max > 2.0 * np.pi + 0.1:
            raise DummyarmError(
                f"psi reaches {psi_max:.1f}, beyond +-2 pi rad: it looks like degrees; pass --psi-unit deg "
                "(or convert psi to radians)"
            )
        x_mm, z_mm = extent(path.x_mm), extent(path.z_mm)
        extent_mm, both_mm = max(x_mm, z_mm), x_mm + z_mm
    else:
        psi_range = None
        extent_mm = both_mm = float(np.ptp(path.xyz_mm, axis=0).max())
    if extent_mm > PATH_SPAN_MAX_MM:
        fix = (
            f"are the lengths in mm? drop --length-unit {length_unit}"
            if length_unit != "mm"
            else "check the file's unit of length (mm expected)"
        )
        raise DummyarmError(
            f"the path spans {extent_mm / 1000.0:.3g} m, more than an arm can reach "
            f"({PATH_SPAN_MAX_MM / 1000.0:g} m): {fix}"
        )
    turn = _turn_rad(path, psi_range)
    if turn < MIN_TURN_RAD:
        return turn, both_mm
    radius_mm = extent_mm / turn  # about the forearm's length for an arc
    if radius_mm >= TURN_RADIUS_MIN_MM:
        return turn, both_mm
    k = LENGTH_UNITS_MM[length_unit]
    in_file = f"{extent_mm / k:.3g} {length_unit}"
    turn_deg = f"{np.rad2deg(turn):.0f} deg"
    for unit, k_unit in sorted(LENGTH_UNITS_MM.items(), key=lambda item: item[1]):
        if k_unit > k and radius_mm * k_unit / k >= TURN_RADIUS_MIN_MM:
            raise DummyarmError(
                f"the path spans only {in_file} for a {turn_deg} turn, too little for an arm: it looks "
                f"like {_UNIT_NAMES[unit]}; pass --length-unit {unit}"
            )
    raise DummyarmError(
        f"the path spans only {in_file} for a {turn_deg} turn, too little for an arm in any unit: "
        "check the file's x, z columns"
    )


def path_warnings(path: GraspPath) -> list[str]:
    """What every method reports about its input: rows dropped on reading, gaps with their times."""
    out = list(path.notes)
    t = path.t_s
    if path.gaps is None and not (t[1:] - t[:-1]).max() > MIN_GAP_S:  # np.diff's values
        return out  # no step is long enough to be a gap (`gap_mask`), without its median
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
