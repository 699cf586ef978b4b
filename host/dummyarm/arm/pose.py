"""Limb pose in S from an identified model: inverse (eq. 29) and forward (eq. 30) kinematics."""

from __future__ import annotations

import numpy as np


def wrap_rad(a: np.ndarray) -> np.ndarray:
    """Angles folded into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


def elbow_from_grasp(xz_mm: np.ndarray, psi_rad: np.ndarray, l2_mm: float) -> np.ndarray:
    """The elbow behind each grasp sample, x_hE = x_hG - l_h2 (cos psi, sin psi) (eqs. 21, 30)."""
    psi = np.asarray(psi_rad, dtype=float)
    elbow = np.array(xz_mm, dtype=float)  # column by column: a long path's temporaries stay small
    elbow[:, 0] -= l2_mm * np.cos(psi)
    elbow[:, 1] -= l2_mm * np.sin(psi)
    return elbow


def joint_angles(
    xz_mm: np.ndarray, psi_rad: np.ndarray, l2_mm: float, shoulder_xz_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 29: (elbow (N, 2) mm, q_h1 (N,), q_h2 (N,) rad) from the grasp pose and the model.

    The paper writes arctan(x / y) of the elbow relative to the shoulder; with x along the arm
    and z up (eq. 30) that is atan2(z, x), which we use (full quadrant, no division by zero).
    """
    elbow = elbow_from_grasp(xz_mm, psi_rad, l2_mm)
    sx, sz = np.asarray(shoulder_xz_mm, dtype=float)
    q1 = np.arctan2(elbow[:, 1] - sz, elbow[:, 0] - sx)
    q2 = wrap_rad(np.asarray(psi_rad, dtype=float) - q1)
    return elbow, q1, q2


def forward(
    l1_mm: float, l2_mm: float, shoulder_xz_mm: np.ndarray, q1_rad: np.ndarray, q2_rad: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 30: (elbow (N, 2) mm, grasp (N, 2) mm, psi (N,) rad) from the joint angles."""
    q1 = np.asarray(q1_rad, dtype=float)
    psi = q1 + np.asarray(q2_rad, dtype=float)
    elbow = np.asarray(shoulder_xz_mm, dtype=float) + l1_mm * np.column_stack((np.cos(q1), np.sin(q1)))
    grasp = elbow + l2_mm * np.column_stack((np.cos(psi), np.sin(psi)))
    return elbow, grasp, psi
