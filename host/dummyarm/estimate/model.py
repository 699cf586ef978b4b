"""The arm models the estimators fit, as scikit-image's measure models: `params` and `residuals(path)`.

A fitted model scores any grasp path, not only the one it came from: `residuals(path)` is the
distance (mm) of each sample's elbow from the humerus's circle (in S) or sphere (3D) about the
shoulder, eq. 30 read backwards:

    r_i = |x_hG,i - l_h2 u_i - S| - l_h1

with u_i the forearm's unit axis ((cos psi, sin psi) in S, the gripper's measured axis in 3D).
`params` is (l_h1, l_h2, shoulder...) in mm, the joint fit's parameter vector theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError


def residuals(theta: np.ndarray, xz_mm: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """r_i = |x_hG,i - l_h2 n_i - S| - l_h1 (mm), the joint model's misfit per sample."""
    e = xz_mm - theta[1] * normal - theta[2:]
    return np.sqrt(np.einsum("ij,ij->i", e, e)) - theta[0]


def jacobian(theta: np.ndarray, xz_mm: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """d r_i / d theta, (N, 2 + D)."""
    e = xz_mm - theta[1] * normal - theta[2:]
    u = e / np.sqrt(np.einsum("ij,ij->i", e, e))[:, None]
    jac = np.empty((xz_mm.shape[0], theta.size))
    jac[:, 0] = -1.0
    jac[:, 1] = -np.einsum("ij,ij->i", u, normal)
    jac[:, 2:] = -u
    return jac


class Misfit:
    """`residuals` and `jacobian` of theta on fixed samples, for one least-squares solve.

    least_squares asks for the Jacobian at the point whose residuals it has just computed: the
    offsets and distances of that theta are kept, so each iteration computes them once (the
    values are those of the functions above, bit for bit). In S (D = 2) they are computed on
    contiguous coordinate columns, which halves their cost: numpy works an (N, 2) array's rows
    two values at a time, and with two terms the sums are einsum's own.
    """

    def __init__(self, xz_mm: np.ndarray, normal: np.ndarray) -> None:
        self.xz_mm, self.normal = xz_mm, normal
        self._key = b""
        self._e = self._dist = np.zeros(0)
        self._planar = xz_mm.shape[1] == 2
        if self._planar:
            self._x, self._z = np.ascontiguousarray(xz_mm[:, 0]), np.ascontiguousarray(xz_mm[:, 1])
            self._nx, self._nz = np.ascontiguousarray(normal[:, 0]), np.ascontiguousarray(normal[:, 1])

    def _offsets(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = theta.tobytes()
        if key != self._key:
            if self._planar:
                _, l2, sx, sz = theta.tolist()
                ex, ez = self._x - l2 * self._nx - sx, self._z - l2 * self._nz - sz
                self._key, self._e, self._dist = key, (ex, ez), np.sqrt(ex * ex + ez * ez)
            else:
                e = self.xz_mm - theta[1] * self.normal - theta[2:]
                self._key, self._e, self._dist = key, e, np.sqrt(np.einsum("ij,ij->i", e, e))
        return self._e, self._dist

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        return self._offsets(theta)[1] - theta[0]

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        e, dist = self._offsets(theta)
        jac = np.empty((dist.size, theta.size))
        jac[:, 0] = -1.0
        if self._planar:
            ux, uz = e[0] / dist, e[1] / dist
            jac[:, 1] = -(ux * self._nx + uz * self._nz)
            jac[:, 2], jac[:, 3] = -ux, -uz
            return jac
        u = e / dist[:, None]
        jac[:, 1] = -np.einsum("ij,ij->i", u, self.normal)
        jac[:, 2:] = -u
        return jac


@dataclass(frozen=True)
class PlanarArm:
    """Eq. 1's arm in the sagittal plane S: the humerus l_h1, the forearm l_h2 and the shoulder (mm).

    NaN where an estimator could not tell a value (HT and LS without an elbow circle).
    """

    l1_mm: float
    l2_mm: float
    shoulder_x_mm: float
    shoulder_z_mm: float

    @property
    def params(self) -> np.ndarray:
        """(l_h1, l_h2, shoulder x, shoulder z) in mm."""
        return np.array([self.l1_mm, self.l2_mm, self.shoulder_x_mm, self.shoulder_z_mm])

    def residuals(self, path: GraspPath) -> np.ndarray:
        """(N,) mm: each sample's elbow (eq. 21) off the humerus's circle about the shoulder (eq. 30)."""
        if not isinstance(path, GraspPath):
            raise DummyarmError(f"a planar arm scores a GraspPath, not {type(path).__name__}")
        return residuals(self.params, path.xz_mm, path.normal)


@dataclass(frozen=True)
class SphereArm:
    """The arm with a spherical shoulder in 3D (x, y, z in S's axes, y out of S), mm."""

    l1_mm: float
    l2_mm: float
    shoulder_x_mm: float
    shoulder_y_mm: float
    shoulder_z_mm: float

    @property
    def params(self) -> np.ndarray:
        """(l_h1, l_h2, shoulder x, y, z) in mm."""
        return np.array([self.l1_mm, self.l2_mm, self.shoulder_x_mm, self.shoulder_y_mm, self.shoulder_z_mm])

    def residuals(self, path: GraspPath3D | GraspPath) -> np.ndarray:
        """(N,) mm: each sample's elbow off the humerus's sphere about the shoulder (a path in S: y = 0)."""
        if isinstance(path, GraspPath):
            n = len(path)
            xyz = np.column_stack((path.x_mm, np.zeros(n), path.z_mm))
            axis = np.column_stack((np.cos(path.psi_rad), np.zeros(n), np.sin(path.psi_rad)))
        elif isinstance(path, GraspPath3D):
            xyz, axis = path.xyz_mm, path.forearm_axis
        else:
            raise DummyarmError(f"a 3D arm scores a GraspPath3D or GraspPath, not {type(path).__name__}")
        return residuals(self.params, xyz, axis)
