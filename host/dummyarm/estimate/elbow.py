"""HT's elbow path, made time-aware for H (docs/method.md, "Ambiguities"): split at gaps,
robustly smoothed, resampled by length, with chord normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from dummyarm.arm.path import gap_mask
from dummyarm.estimate.circle import path_normals, thin_path
from dummyarm.estimate.numeric import median, percentile

ARC_STEP_MM = 1.0  # a slow elbow path is block-averaged to advance about this much per block
THIN_STEP_MM = 2.0  # then one point per this much path votes (equal weight per mm of arc)
REST_MM = 3.0  # elbow points this close to the resting elbow (plus 3 sigma of its scatter) do not vote


@dataclass(frozen=True)
class ElbowArc:
    """The elbow path prepared for voting: points 2 mm apart, normals where a chord exists."""

    points: np.ndarray  # (M, 2) mm
    normals: np.ndarray  # (M, 2), zero where `has_normal` is False
    has_normal: np.ndarray  # (M,) bool
    segments: int  # pieces the path was split into at time gaps
    index: np.ndarray  # (M,) the original sample each point sits at (for the l_h2 sensitivity)


def elbow_arc(t_s: np.ndarray, elbow_xz_mm: np.ndarray, gap_after: np.ndarray | None = None) -> ElbowArc:
    """The elbow path (eq. 21) made time-aware for H: split at gaps, robustly smoothed, resampled by length.

    1. Split at time gaps (`gap_after`, else found from t_s): nothing is interpolated across a
       gap; each piece is treated alone and their points vote together.
    2. Per piece, a 5-sample running median (a lone outlier cannot move the path), then block
       means of k samples, k chosen so a block advances about ARC_STEP_MM (a slow lift at 100 Hz
       moves the elbow hundredths of a mm per sample).
    3. Points within REST_MM (+ 3 sigma) of the resting elbow (the path's first 5 %) are left out.
    4. One point per THIN_STEP_MM of path (`thin_path`); normals from symmetric chords
       (`path_normals`), unbiased on a circle.
    """
    e = np.asarray(elbow_xz_mm, dtype=float)
    head = e[: max(5, e.shape[0] // 20)]
    rest = np.array([median(head[:, 0]), median(head[:, 1])])  # np.median(head, axis=0)'s values
    scatter = 1.4826 * median(np.hypot(head[:, 0] - rest[0], head[:, 1] - rest[1]))
    cuts = gap_starts(t_s) if gap_after is None else np.flatnonzero(gap_after) + 1
    pieces = np.split(np.arange(e.shape[0]), cuts)
    pts, idx, segs = [], [], 0
    for piece in pieces:
        if piece.size < 5:
            continue
        seg = median_filter(e[piece], size=(5, 1), mode="nearest")
        lag = min(20, seg.shape[0] - 1)
        step = np.hypot(*(seg[lag:] - seg[:-lag]).T) / lag
        speed = percentile(step, 95.0) if step.size else 0.0
        k = max(1, int(ARC_STEP_MM / speed)) if speed > 0 else 1
        n = (seg.shape[0] // k) * k
        if n < k:
            continue
        blocks = seg[:n].reshape(-1, k, 2).mean(axis=1)
        bidx = piece[:n].reshape(-1, k)[:, k // 2]
        away = np.hypot(*(blocks - rest).T) > REST_MM + 3.0 * scatter
        blocks, bidx = blocks[away], bidx[away]
        if blocks.shape[0] < 2:
            continue
        keep = thin_path(blocks, THIN_STEP_MM)
        pts.append(blocks[keep])
        idx.append(bidx[keep])
        segs += 1
    if not pts:
        return ElbowArc(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, bool), 0, np.zeros(0, int))
    normals, has = zip(*(path_normals(p) for p in pts), strict=True)
    return ElbowArc(
        np.concatenate(pts), np.concatenate(normals), np.concatenate(has), segs, np.concatenate(idx)
    )


def gap_starts(t_s: np.ndarray) -> np.ndarray:
    """Indices where a new gap-free piece starts (after a gap in the sample times)."""
    return np.flatnonzero(gap_mask(t_s)) + 1
