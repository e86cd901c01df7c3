"""The tip's static compliance predicted from the model: drive-train springs and the probe (eq 77).

A force F at the probe ball winds up each drive train by (J^T F)_i / k_i, moving the ball by
J K^-1 J^T F (J: the ball's Jacobian over the link-side spring hinges); the compliant probe adds
1/K_probe along each of its slides. The servos hold the motors exactly (integral action), so they
add nothing at rest.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcetrace.sim.plant import Plant
from forcetrace.sim.profile import Profile


def tip_compliance_m_per_n(plant: Plant, profile: Profile) -> np.ndarray:
    """Static compliance of the probe ball at the current pose.

    Args:
        plant: The compiled workstation, at the pose of interest.
        profile: Drive stiffness [N m/rad], probe kind and stiffness [N/m].

    Returns:
        Compliance matrix C, shape (3, 3), in [m/N] in the base frame: deflection = C @ F.
    """
    m, d = plant.model, plant.data
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, plant.tip_site)
    j_spring = jac[:, plant.spring_dof]
    compliance = j_spring @ np.diag(1.0 / np.asarray(profile.drive_stiffness_nm_per_rad)) @ j_spring.T
    if profile.probe == "compliant":
        j_probe = jac[:, plant.probe_dof]
        compliance += j_probe @ j_probe.T / profile.probe_stiffness_n_per_m
    return compliance


def stiffness_along_n_per_m(compliance: np.ndarray, direction: np.ndarray) -> float:
    """Stiffness [N/m] seen by a force along `direction` (3,), against a rigid wall normal to it.

    The wall stops the ball along the direction only: F = K d with K = 1 / (u^T C u).
    """
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    return float(1.0 / (u @ compliance @ u))
