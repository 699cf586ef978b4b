"""The identification motion of Section III-A: from the grasp x_G towards x_R of eq. 3.

The sagittal plane S is the world XZ plane with its origin at the grasp (Section IV-B: S parallel
to the robot's XZ plane). x_R = x_G + l_h0 (cos q_hf + 1, sin q_hf + 1) in S, psi_R = psi_G + pi/2,
the orientation turning about the axis normal to S (world +y, which lifts a forearm lying along
-x). The commanded pose follows the straight line with a minimum-jerk time law, timed so that no
robot joint is commanded faster than 2.5 % of its maximum speed (the paper's safety limit, KUKA's
relative joint velocity 0.025).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from dummyarm.robot.lbr_application import L_H0_M, MAX_SPEED_RAD_S, Q_HF_RAD, SPEED_FRACTION, x_r_offset_m
from dummyarm.twin.setpoint import Setpoint

MIN_JERK_PEAK = 1.875  # peak of ds/dt for the minimum-jerk profile over unit time


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class IdentificationPath:
    """The commanded line P_xd from the grasp pose to x_R, with its time law."""

    start_m: np.ndarray
    start_rotation: np.ndarray
    delta_m: np.ndarray  # x_R - x_G in the world frame
    delta_psi_rad: float
    duration_s: float

    @cached_property
    def _basis(self) -> np.ndarray:
        """Rows giving (x_d, R_d, v, a, conj q_d) as one product with
        (1, s, cos, sin, ds/dt, d2s/dt2, cos/2, sin/2) of the turn s dpsi.

        R_d = rot_y(s dpsi) R_0 = Y0 R_0 + cos(s dpsi) Yc R_0 + sin(s dpsi) Ys R_0 is linear in
        the cosine and sine, and so is its quaternion's conjugate in those of the half angle,
        conj(q_0) (cos, 0, -sin, 0): one small product per 1 ms cycle replaces the per-field
        arithmetic (the controller's pose error takes the quaternion).
        """
        twist = np.concatenate([self.delta_m, [0.0, self.delta_psi_rad, 0.0]])
        r0 = self.start_rotation
        y0, yc = np.diag([0.0, 1.0, 0.0]), np.diag([1.0, 0.0, 1.0])
        ys = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
        conj_q0 = np.empty(4)
        mujoco.mju_mat2Quat(conj_q0, np.ascontiguousarray(r0).ravel())
        conj_q0[1:] *= -1.0
        conj_q0_turned = np.empty(4)
        mujoco.mju_mulQuat(conj_q0_turned, conj_q0, np.array([0.0, 0.0, -1.0, 0.0]))
        basis = np.zeros((8, 28))
        basis[0, :12] = np.concatenate([self.start_m, (y0 @ r0).ravel()])
        basis[1, :3] = self.delta_m
        basis[2, 3:12] = (yc @ r0).ravel()
        basis[3, 3:12] = (ys @ r0).ravel()
        basis[4, 12:18] = twist
        basis[5, 18:24] = twist
        basis[6, 24:] = conj_q0
        basis[7, 24:] = conj_q0_turned
        return basis

    def setpoint(self, t_s: float) -> Setpoint:
        """The commanded pose at time t_s after the start (held at x_R afterwards)."""
        return self.setpoints(np.array([t_s]))[0]

    def setpoints(self, t_s: np.ndarray) -> list[Setpoint]:
        """`setpoint` at each of the times t_s, in one product (a stretch of 1 ms cycles at once)."""
        duration = self.duration_s
        u = np.clip(t_s / duration, 0.0, 1.0)
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))  # the minimum-jerk profile, Horner form
        moving = (t_s >= 0.0) & (t_s <= duration)
        rate = np.where(moving, 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration, 0.0)
        accel = np.where(moving, 60.0 * u * (1.0 + u * (-3.0 + 2.0 * u)) / duration**2, 0.0)
        angle = s * self.delta_psi_rad
        half = angle / 2
        row_terms = [
            np.ones_like(s),
            s,
            np.cos(angle),
            np.sin(angle),
            rate,
            accel,
            np.cos(half),
            np.sin(half),
        ]
        rows = np.stack(row_terms, axis=1)
        out = rows @ self._basis
        return [Setpoint(o[:3], o[3:12].reshape(3, 3), o[12:18], o[18:24], o[24:]) for o in out]


def plan(
    start_m: np.ndarray,
    start_rotation: np.ndarray,
    jacobian: np.ndarray,
    l_h0_m: float = L_H0_M,
    q_hf_rad: float = Q_HF_RAD,
    speed_fraction: float = SPEED_FRACTION,
) -> IdentificationPath:
    """The eq. 3 line from the grasp, timed by the joint speed limit at the grasp configuration.

    `jacobian` is the robot's 6x7 grasp-frame Jacobian at the start: the joint rates needed per
    unit of path, J^+ dX/ds, set the fastest admissible time law.
    """
    dx, dz, dpsi = x_r_offset_m(l_h0_m, q_hf_rad)
    delta = np.array([dx, 0.0, dz])
    twist = np.concatenate([delta, [0.0, dpsi, 0.0]])
    qd_per_unit_s = np.linalg.pinv(jacobian) @ twist
    limits = speed_fraction * np.asarray(MAX_SPEED_RAD_S)
    duration = MIN_JERK_PEAK * float(np.max(np.abs(qd_per_unit_s) / limits))
    return IdentificationPath(
        np.asarray(start_m, float), np.asarray(start_rotation, float), delta, dpsi, duration
    )
