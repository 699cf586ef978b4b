"""The dummy's shoulder as it is built, for fit3d: three hinges on offset axes, not a ball.

The dummy's shoulder is a serial chain (hardware/layout.py, the CAD's and the twin's MJCF's one
source, params.toml): abduction about a vertical axis, then humeral rotation about a horizontal
axis along the humerus, then flexion about the lateral axis through the shoulder's point F. The
three axes do not meet: abduction's is ~36 mm behind F, rotation's ~32 mm below it. So a sweep
off the plane moves F (by the lever times the turn), and the elbow path lies on no sphere about
one fixed point, which is what the ball model (sphere.py) assumes.

The chain fixes how F moves with the joints, and the grasp fixes the joints: the elbow's hinge is
parallel to flexion's, so the flexion axis is the normal of the plane of humerus and forearm,
y_arm = u x h / |u x h| (u the forearm's axis, h = E - F the humerus, E = x_hG - l_h2 u, eq. 21),
and y_arm = Rz(a) Rx(r) y gives abduction a (which absorbs the base's heading about the vertical)
and rotation r. With them, F_i = F_0 + d_i, d_i the chain's displacement of F from the first
sample's. d_i depends on F through h, which moves F by a fraction lever / l_h1 of any change:
a fixed-point iteration converges in a few steps. Taking d_i out of the path, x_i - d_i, leaves
the ball model about F_0 (eq. 30 on a sphere) with the same unknowns (l_h1, l_h2, F_0), so every
check and interval of fit3d runs unchanged. To first order the radial residual does not see an
error of d_i: d moves F along y_arm, across the humerus.

Where the arm is (nearly) straight, u x h has no direction: there the joints are the nearest
well-conditioned sample's (the arm rests as the lift starts, its shoulder joints held by their
friction). Joint angles are averaged over a few neighbouring samples, weighted by |u x h|^2: the
joints move slowly against the noise of one sample's normal.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from dummyarm.errors import DummyarmError

MIN_BEND = np.sin(np.radians(10.0))  # |u x h| below this: the plane of the arm is not seen
WINDOW_SHARE = 1.0 / 200.0  # the joints' average: this share of the samples each side
ITERATIONS = 4  # of the fixed point for d given (l_h1, l_h2, F_0)


@dataclass(frozen=True)
class ShoulderChain:
    """The dummy's shoulder axes in its assembly frame at the zero pose (mm; F at the origin,
    +x along the humerus, +z up): a point of the vertical abduction axis and of the rotation axis
    along +x."""

    abduction_mm: np.ndarray
    rotation_mm: np.ndarray

    def offsets_mm(self, a: np.ndarray, r: np.ndarray) -> np.ndarray:
        """(N, 3): F minus the abduction axis's point, for abduction a and rotation r (rad)."""
        v = -self.rotation_mm  # F - R0 at the zero pose, turned by the rotation about x
        rot = np.stack(
            (np.full_like(r, v[0]), v[1] * np.cos(r) - v[2] * np.sin(r), v[1] * np.sin(r) + v[2] * np.cos(r)),
            1,
        )
        w = rot + (self.rotation_mm - self.abduction_mm)
        ca, sa = np.cos(a), np.sin(a)
        return np.stack((ca * w[:, 0] - sa * w[:, 1], sa * w[:, 0] + ca * w[:, 1], w[:, 2]), 1)


def _axis_is(got: object, want: tuple[float, float, float], name: str) -> None:
    if not np.allclose(np.abs(np.asarray(got, float)), np.abs(np.asarray(want)), atol=1e-9):
        raise DummyarmError(
            f"the dummy's {name} axis is {got}, not along {want}: fit3d's chain does not apply"
        )


@functools.lru_cache(maxsize=4)
def dummy_chain(params_file: str | None = None) -> ShoulderChain:
    """The chain of the parameter file (params.load: the packaged one by default), via the CAD's layout."""
    from dummyarm import params
    from dummyarm.hardware.layout import key_dimensions

    joints = key_dimensions(params.load(params_file))["joints"]
    _axis_is(joints["shoulder_abduction"]["axis"], (0.0, 0.0, 1.0), "abduction")
    _axis_is(joints["shoulder_rotation"]["axis"], (1.0, 0.0, 0.0), "rotation")
    _axis_is(joints["shoulder_flexion"]["axis"], (0.0, 1.0, 0.0), "flexion")
    flexion = np.asarray(joints["shoulder_flexion"]["origin_mm"], float)
    if abs(flexion[0]) > 1e-9 or abs(flexion[2]) > 1e-9:
        raise DummyarmError("the dummy's flexion axis is not the assembly frame's origin")
    return ShoulderChain(
        np.asarray(joints["shoulder_abduction"]["origin_mm"], float),
        np.asarray(joints["shoulder_rotation"]["origin_mm"], float),
    )


def _windowed(values: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(weighted mean of `values` rows, total weight) over WINDOW_SHARE of the samples each side."""
    n = values.shape[0]
    k = int(np.ceil(WINDOW_SHARE * n))
    lo = np.clip(np.arange(n) - k, 0, n)
    hi = np.clip(np.arange(n) + k + 1, 0, n)
    c = np.vstack(
        (
            np.zeros((1, values.shape[1] + 1)),
            np.cumsum(np.column_stack((values * weights[:, None], weights)), 0),
        )
    )
    s = c[hi] - c[lo]
    total = s[:, -1]
    return s[:, :-1] / np.maximum(total, 1e-300)[:, None], total


def joint_angles(
    elbow_mm: np.ndarray, axis: np.ndarray, shoulder_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(abduction incl. heading, rotation) in rad per sample, from the plane of humerus and forearm."""
    h = elbow_mm - shoulder_mm
    n = np.cross(axis, h / np.linalg.norm(h, axis=1)[:, None])
    bend = np.linalg.norm(n, axis=1)
    y = n / np.maximum(bend, 1e-12)[:, None]
    w = np.where(bend >= MIN_BEND, bend**2, 0.0)
    if not np.any(w > 0.0):  # a straight arm throughout: no plane; the humerus's heading, no rotation
        return np.unwrap(np.arctan2(h[:, 1], h[:, 0])), np.zeros(h.shape[0])
    # the elbow bends one way only (0-145 deg): a sample bent the other way against the mean (an arm
    # the fit has not found yet) keeps the lateral axis the arm's own, not turned by 180 deg
    mean = (y * w[:, None]).sum(axis=0)
    y = y * np.where(y @ mean < 0.0, -1.0, 1.0)[:, None]
    y, total = _windowed(y, w)
    seen = np.flatnonzero(total > 0.0)
    nearest = seen[np.clip(np.searchsorted(seen, np.arange(h.shape[0])), 0, seen.size - 1)]
    prev = seen[np.clip(np.searchsorted(seen, np.arange(h.shape[0])) - 1, 0, seen.size - 1)]
    pick = np.where(
        np.abs(prev - np.arange(h.shape[0])) < np.abs(nearest - np.arange(h.shape[0])), prev, nearest
    )
    y = y[np.where(total > 0.0, np.arange(h.shape[0]), pick)]
    y = y / np.linalg.norm(y, axis=1)[:, None]
    return np.arctan2(-y[:, 0], y[:, 1]), np.arcsin(np.clip(y[:, 2], -1.0, 1.0))


def displacement_mm(
    chain: ShoulderChain,
    xyz_mm: np.ndarray,
    axis: np.ndarray,
    theta: np.ndarray,
) -> np.ndarray:
    """(N, 3) d_i = F_i - F_0: how far the chain has moved the shoulder's point since sample 0,
    for the arm theta = (l_h1, l_h2, F_0 x, y, z)."""
    elbow = xyz_mm - theta[1] * axis
    d = np.zeros_like(xyz_mm)
    for _ in range(ITERATIONS):
        a, r = joint_angles(elbow, axis, theta[2:5] + d)
        o = chain.offsets_mm(a, r)
        d = o - o[0]
    return d
