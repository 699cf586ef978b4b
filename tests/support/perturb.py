"""What a real bench adds to a clean grasp path: noise, outliers, gaps, a slipping grasp, backlash.

Each function takes a path and its truth and returns both, sample for sample, so the estimators
can be scored on paths their own models did not make (the twin's, `dummyarm.twin.paths`) with
the faults a lab sees. Lengths in mm, angles in rad unless the name says otherwise.
"""

from __future__ import annotations

import numpy as np
from dummyarm.arm.path import GraspPath
from dummyarm.arm.truth import Truth


def _take(path: GraspPath, truth: Truth, keep: np.ndarray) -> tuple[GraspPath, Truth]:
    p = GraspPath(path.t_s[keep], path.x_mm[keep], path.z_mm[keep], path.psi_rad[keep])
    t = Truth(
        truth.l1_mm,
        truth.l2_mm,
        truth.shoulder_x_mm,
        truth.shoulder_z_mm,
        truth.q1_rad[keep],
        truth.q2_rad[keep],
    )
    return p, t


def lift_deg(truth: Truth) -> np.ndarray:
    """The humerus's rise above its rest, per sample (deg)."""
    return np.rad2deg(truth.q1_rad - truth.q1_rad[0])


def truncate_to_lift(path: GraspPath, truth: Truth, lift_max_deg: float) -> tuple[GraspPath, Truth]:
    """The path up to the sample where the elbow has risen `lift_max_deg` (a shorter identification)."""
    rise = lift_deg(truth)
    over = np.flatnonzero(rise >= lift_max_deg)
    n = len(path) if over.size == 0 else int(over[0]) + 1
    return _take(path, truth, np.arange(n))


def add_noise(
    path: GraspPath, truth: Truth, rng: np.random.Generator, position_mm: float, psi_rad: float
) -> tuple[GraspPath, Truth]:
    """White noise on the robot's measured position (per axis) and orientation."""
    n = len(path)
    p = GraspPath(
        path.t_s,
        path.x_mm + rng.normal(0.0, position_mm, n),
        path.z_mm + rng.normal(0.0, position_mm, n),
        path.psi_rad + rng.normal(0.0, psi_rad, n),
    )
    return p, truth


def add_outliers(
    path: GraspPath,
    truth: Truth,
    rng: np.random.Generator,
    fraction: float,
    size_mm: tuple[float, float] = (20.0, 80.0),
) -> tuple[GraspPath, Truth]:
    """A share of the samples displaced by size_mm in a random direction (a bad pose message)."""
    n = len(path)
    idx = rng.choice(n, max(1, round(fraction * n)), replace=False)
    ang = rng.uniform(0, 2 * np.pi, idx.size)
    d = rng.uniform(*size_mm, idx.size)
    x, z = path.x_mm.copy(), path.z_mm.copy()
    x[idx] += d * np.cos(ang)
    z[idx] += d * np.sin(ang)
    return GraspPath(path.t_s, x, z, path.psi_rad), truth


def drop_gap(path: GraspPath, truth: Truth, at_lift_deg: float, n_samples: int) -> tuple[GraspPath, Truth]:
    """n_samples lost from where the elbow has risen `at_lift_deg` (a stalled link)."""
    rise = lift_deg(truth)
    start = int(np.argmax(rise >= at_lift_deg)) if np.any(rise >= at_lift_deg) else len(path) // 2
    keep = np.ones(len(path), dtype=bool)
    keep[start : start + n_samples] = False
    return _take(path, truth, np.flatnonzero(keep))


def slip(path: GraspPath, truth: Truth, slip_mm: float) -> tuple[GraspPath, Truth]:
    """The grasp slides outward along the forearm by slip_mm as the elbow lifts (truth keeps l2 at rest)."""
    rise = lift_deg(truth)
    progress = np.clip(rise / max(float(rise.max()), 1e-9), 0.0, 1.0)
    d = slip_mm * progress
    p = GraspPath(
        path.t_s, path.x_mm + d * np.cos(path.psi_rad), path.z_mm + d * np.sin(path.psi_rad), path.psi_rad
    )
    return p, truth


def backlash(path: GraspPath, truth: Truth, play_rad: float) -> tuple[GraspPath, Truth]:
    """Play in the grasp: the measured forearm angle lags the true one by up to half the play."""
    half = play_rad / 2.0
    psi = path.psi_rad.copy()
    seen = psi[0]
    for i in range(psi.size):  # hysteresis: the reading moves only once the play is taken up
        seen = min(max(seen, psi[i] - half), psi[i] + half)
        psi[i] = seen
    return GraspPath(path.t_s, path.x_mm, path.z_mm, psi), truth


def record_slowly(
    path: GraspPath, truth: Truth, rate_factor: int, rests: tuple[tuple[float, float], ...]
) -> tuple[GraspPath, Truth]:
    """The same motion logged rate_factor times as often, with rests: (at this fraction of it, rest_s).

    Between samples the pose is interpolated linearly; during a rest the robot holds the pose it
    had reached. What a long recording at a high rate looks like (noise is added separately).
    """
    n = len(path)
    dt = float(np.median(np.diff(path.t_s))) / rate_factor
    s = np.linspace(0.0, n - 1.0, (n - 1) * rate_factor + 1)  # positions in the original samples
    for frac, rest_s in sorted(rests, reverse=True):
        at = int(frac * (s.size - 1))
        s = np.concatenate((s[:at], np.full(round(rest_s / dt), s[at]), s[at:]))
    idx = np.arange(n)
    t = path.t_s[0] + dt * np.arange(s.size)
    cols = [np.interp(s, idx, c) for c in (path.x_mm, path.z_mm, path.psi_rad, truth.q1_rad, truth.q2_rad)]
    p = GraspPath(t, *cols[:3])
    return p, Truth(truth.l1_mm, truth.l2_mm, truth.shoulder_x_mm, truth.shoulder_z_mm, cols[3], cols[4])
