"""The controller's 1 kHz feedback as the robot's MuJoCo actuators: layout, gains, damping design.

`lbr.actuators()` lays the posture springs, the six Cartesian springs and the six dampers out
consecutively; `actuator_ids` and `check_robot_first` check the model matches what the controller's
array views assume, `configure` sets their constant gains, and `damping_from` is the
double-diagonalisation damping design (Albu-Schaeffer et al. 2003, ref. [47]) the controller
refreshes at 20 Hz. `conj_quat` is the set point's rotation as the grasp_error site wants it.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.linalg import lapack

from dummyarm.twin import lbr
from dummyarm.twin.setpoint import ImpedanceConfig

FEEDBACK = (
    ("posture", [j.name for j in lbr.JOINTS]),
    ("spring", list(lbr.CARTESIAN_AXES)),
    ("damper", [str(i) for i in range(6)]),
)


def actuator_ids(model: mujoco.MjModel, pattern: str, names: list[str]) -> list[int]:
    """The ids of the named feedback actuators, which `lbr.actuators()` lays out consecutively."""
    ids = [model.actuator(pattern.format(name)).id for name in names]
    if ids != list(range(ids[0], ids[0] + len(ids))):
        raise ValueError(f"the actuators {pattern.format('*')} must be consecutive")
    return ids


def check_robot_first(model: mujoco.MjModel) -> None:
    """The controller's views assume the LBR's joints are dofs 0..6 of their own kinematic tree."""
    for i, joint in enumerate(lbr.JOINTS):
        jid = model.joint(f"lbr_{joint.name}").id
        if model.jnt_dofadr[jid] != i:
            raise ValueError(f"the LBR's joint {joint.name} must be dof {i} of the model")
    robot_root = model.body_rootid[model.dof_bodyid[0]]
    if np.any(model.body_rootid[model.dof_bodyid[len(lbr.JOINTS) :]] == robot_root):
        raise ValueError("the LBR must be a kinematic tree of its own, separate from the dummy")


CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def conj_quat(rotation: np.ndarray) -> np.ndarray:
    """conj(quat(R)) = quat(R^T), (w, x, y, z)."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).ravel())
    quat[1:] *= -1.0
    return quat


def configure(
    m: mujoco.MjModel, cfg: ImpedanceConfig, posture: list[int], springs: list[int], dampers: list[int]
) -> None:
    """The actuators' constant gains from the configuration; the dampers start at zero."""
    k_diag = np.asarray(cfg.stiffness, float)
    k_n, d_n = cfg.null_stiffness_nm_rad, cfg.null_damping_nms_rad
    m.actuator_gainprm[posture, 0] = k_n
    m.actuator_biasprm[posture, :3] = (0.0, -k_n, -d_n)
    limit = np.asarray(cfg.max_force_n + cfg.max_torque_nm, float)
    m.actuator_gainprm[springs, 0] = k_diag
    m.actuator_biasprm[springs, :3] = 0.0
    m.actuator_biasprm[springs, 1] = -k_diag
    m.actuator_forcelimited[springs] = 1
    m.actuator_forcerange[springs] = np.stack([-limit, limit], axis=1)
    m.actuator_gainprm[dampers, 0] = 0.0
    m.actuator_biasprm[dampers, :3] = 0.0


def damping_from(chol: np.ndarray, k_diag: np.ndarray, damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Q and S of D = Q S Q^T (`CartesianImpedance.damping`) from Lambda^-1's lower Cholesky factor
    L (upper triangle zero), stiffness K = diag(k_diag) and the damping ratio zeta."""
    w, psi, _ = lapack.dsyevd((chol.T * k_diag) @ chol)
    q, _ = lapack.dpotrs(chol, chol @ psi, lower=1)  # (L L^T)^-1 L Psi = L^-T Psi
    return q, 2.0 * damping_ratio * np.sqrt(np.maximum(w, 0.0))
