"""A plain, loop-by-loop Algorithm 1 (the paper's pseudocode), the yardstick for the fast H.

Same resolutions as dummyarm.estimate.circle.hough_circle: centres along the outward normal
parametrised by r (not by s), the 1 mm grid by rounding half up on a 2**-16 mm fixed-point
lattice (Python integers, so every vote is exact), the argmax's ties to the smallest (r, s, t).
`hough_reference_s` is eq. 18 taken literally (s steps), kept to show why it is not used.
"""

from __future__ import annotations

import math

FRAC = 16


def hough_reference(points, normals, rho=500):
    """Return (r*, s*, t*, votes), filling a sparse accumulator A(r, s, t) one vote at a time."""
    one = 1 << FRAC
    acc: dict[tuple[int, int, int], int] = {}
    for (x, z), (nx, nz) in zip(points, normals, strict=True):
        px, pz = round(float(x) * one) + one // 2, round(float(z) * one) + one // 2
        ux, uz = round(float(nx) * one), round(float(nz) * one)
        for r in range(1, rho + 1):
            s = (px - r * ux) >> FRAC  # floor(x - r n_x + 1/2)
            t = (pz - r * uz) >> FRAC
            acc[(r, s, t)] = acc.get((r, s, t), 0) + 1
    best = max(acc.values())
    r, s, t = min(k for k, v in acc.items() if v == best)
    return r, s, t, best


def hough_reference_s(points, psis, rho=500):
    """Eq. 18 literally: s steps over the 1 mm grid, t on the normal, r from eq. 13, r <= rho."""
    acc: dict[tuple[int, int, int], int] = {}
    for (x, z), psi in zip(points, psis, strict=True):
        for s in range(math.floor(x) - rho, math.floor(x) + rho + 1):
            t = z + (s - x) * math.tan(psi)
            r = math.hypot(x - s, z - t)
            if r <= rho:
                key = (round(r), s, round(t))
                acc[key] = acc.get(key, 0) + 1
    best = max(acc.values())
    r, s, t = min(k for k, v in acc.items() if v == best)
    return r, s, t, best
