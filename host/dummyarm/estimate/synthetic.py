"""Synthetic identification paths with known truth, from our own forward kinematics (eq. 30).

Shaped like the paper's path (Section III-A, Fig. 5): the arm rests extended on the table
(q_h1 = q_h2 = 0), the forearm first turns about the resting elbow, then the elbow lifts about
the fixed shoulder while the forearm keeps turning towards vertical. The frame is the paper's
Sigma_S: the grasp point starts at the origin, so the shoulder is at (-(l1 + l2), 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.arm.pose import forward
from dummyarm.arm.truth import Truth

ADC_STEP_10BIT_RAD = 0.0047  # the dummy's joint resolution with a 10-bit ADC (paper, Sec. IV-A)


@dataclass(frozen=True)
class PathSpec:
    """How a synthetic path is made; angles in degrees, lengths in mm."""

    l1_mm: float = 300.0
    l2_mm: float = 200.0
    n_points: int = 300
    rate_hz: float = 100.0
    turn_fraction: float = 0.6  # share of the samples with the elbow on the table
    turn_end_deg: float = 70.0  # forearm angle when the elbow starts to lift
    lift_end_deg: float = 25.0  # humerus angle q_h1 at the end
    psi_end_deg: float = 88.0  # forearm angle at the end (near vertical, as the paper's path ends)
    noise_mm: float = 0.5  # robot position noise, per axis
    psi_noise_rad: float = 0.003  # robot orientation noise
    quantise_bits: int | None = 10  # the dummy's ADC (ground truth); None: exact
    outlier_fraction: float = 0.0  # samples displaced by 20-80 mm
    slip_mm: float = 0.0  # the grasp slides outward along the forearm by this much during the lift


def _ramp(n: int) -> np.ndarray:
    """A smooth 0 -> 1 profile (the robot's interpolated motion starts and ends at rest)."""
    return 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n))


def synthetic_path(spec: PathSpec = PathSpec(), seed: int = 0) -> tuple[GraspPath, Truth]:
    """A noisy grasp path and the dummy's sensed truth for it."""
    rng = np.random.default_rng(seed)
    n1 = max(2, round(spec.n_points * spec.turn_fraction))
    n2 = spec.n_points - n1
    turn = np.deg2rad(spec.turn_end_deg)
    psi = np.concatenate((turn * _ramp(n1), turn + (np.deg2rad(spec.psi_end_deg) - turn) * _ramp(n2 + 1)[1:]))
    q1 = np.concatenate((np.zeros(n1), np.deg2rad(spec.lift_end_deg) * _ramp(n2 + 1)[1:]))
    q2 = psi - q1
    shoulder = np.array([-(spec.l1_mm + spec.l2_mm), 0.0])
    lift_progress = np.concatenate((np.zeros(n1), _ramp(n2 + 1)[1:]))
    l2_t = spec.l2_mm + spec.slip_mm * lift_progress
    elbow, _, _ = forward(spec.l1_mm, 0.0, shoulder, q1, q2)
    grasp = elbow + l2_t[:, None] * np.column_stack((np.cos(psi), np.sin(psi)))
    grasp = grasp + rng.normal(0.0, spec.noise_mm, grasp.shape)
    psi_meas = psi + rng.normal(0.0, spec.psi_noise_rad, psi.shape)
    n_out = round(spec.outlier_fraction * spec.n_points)
    if n_out:
        idx = rng.choice(spec.n_points, n_out, replace=False)
        grasp[idx] += rng.uniform(20.0, 80.0, (n_out, 2)) * rng.choice([-1.0, 1.0], (n_out, 2))
    if spec.quantise_bits is not None:
        step = ADC_STEP_10BIT_RAD * 2.0 ** (10 - spec.quantise_bits)
        q1s, q2s = np.round(q1 / step) * step, np.round(q2 / step) * step
    else:
        q1s, q2s = q1, q2
    t = np.arange(spec.n_points) / spec.rate_hz
    path = GraspPath(t, grasp[:, 0], grasp[:, 1], psi_meas)
    truth = Truth(spec.l1_mm, spec.l2_mm, float(shoulder[0]), float(shoulder[1]), q1s, q2s)
    return path, truth


def synthetic_path_3d(
    spec: PathSpec = PathSpec(),
    yaw_end_deg: float = 20.0,
    seed: int = 0,
) -> tuple[GraspPath3D, np.ndarray]:
    """A path that leaves S: the arm's plane swings about the vertical by `yaw_end_deg` late in the lift.

    Returns the 3D path (mm, unit forearm axes) and the true shoulder (3,) in mm.
    """
    path, truth = synthetic_path(PathSpec(**{**vars(spec), "noise_mm": 0.0, "psi_noise_rad": 0.0}), seed)
    rng = np.random.default_rng(seed + 1)
    n1 = max(2, round(spec.n_points * spec.turn_fraction))
    # the swing starts halfway through the lift, so the elbow covers a patch of the sphere, not one
    # circle on it (a circle lies on infinitely many spheres)
    n_half = (spec.n_points - n1) // 2
    yaw = np.concatenate((np.zeros(spec.n_points - n_half), np.deg2rad(yaw_end_deg) * _ramp(n_half + 1)[1:]))
    q1 = np.concatenate((np.zeros(n1), np.deg2rad(spec.lift_end_deg) * _ramp(spec.n_points - n1 + 1)[1:]))
    psi = path.psi_rad
    shoulder = np.array([truth.shoulder_x_mm, 0.0, truth.shoulder_z_mm])

    def along(a: np.ndarray) -> np.ndarray:
        return np.column_stack((np.cos(a) * np.cos(yaw), np.cos(a) * np.sin(yaw), np.sin(a)))

    axis = along(psi)
    grasp = (
        shoulder
        + spec.l1_mm * along(q1)
        + spec.l2_mm * axis
        + rng.normal(0, spec.noise_mm, (spec.n_points, 3))
    )
    axis_meas = axis + rng.normal(0, spec.psi_noise_rad, axis.shape)
    return GraspPath3D(path.t_s, grasp, axis_meas), shoulder
