"""Back off along -F and lift: the one definition of leaving the object, for the tracer's park
after a stop or at the end of a trace, the table search's retreat from the part it touched (and
its park after a stop), the shell's retreat after an abort, and the retrace's way on to and off
the stored contour.

Points are probe-centre points, (3,) [m] in the base frame; forces are the probe's force on the
object, (2,) or (3,) [N] in the base frame (pointing into the object, so -F points away).
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.paths import line_path

BACK_OFF_M = 0.003
"""How far the probe backs away from the object, against the contact force, before it lifts [m]."""

CONTACT_FRACTION = 0.25
"""A force above this fraction of F_contact_min counts as touching when deciding to back off."""


def touching(f_base_n: np.ndarray | None, f_contact_min_n: float) -> bool:
    """True if the force (2,)/(3,) [N] says the probe touches (above CONTACT_FRACTION of F_contact_min)."""
    return f_base_n is not None and float(np.hypot(f_base_n[0], f_base_n[1])) > CONTACT_FRACTION * f_contact_min_n


def backed_off(p_base_m: np.ndarray, f_base_n: np.ndarray, *, distance_m: float = BACK_OFF_M) -> np.ndarray:
    """p (3,) [m] moved distance_m [m] against the force's xy direction (p itself for no force)."""
    p = np.array(p_base_m, dtype=float)
    f_xy = np.asarray(f_base_n, dtype=float)[:2]
    p[:2] -= distance_m * f_xy / max(float(np.hypot(f_xy[0], f_xy[1])), 1e-12)
    return p


def park_path(p_here_m: np.ndarray, f_base_n: np.ndarray | None, *, lift_z_m: float,
              distance_m: float = BACK_OFF_M) -> np.ndarray:
    """Set points (k, 3) [m] off the object: a straight line back along -F (none if f is None),
    then straight up to lift_z_m [m] (or stay at the height if already above it)."""
    here = np.asarray(p_here_m, dtype=float)
    away = here.copy() if f_base_n is None else backed_off(here, f_base_n, distance_m=distance_m)
    return np.vstack([line_path(here, away), lift_path(away, lift_z_m=lift_z_m)])


def lift_path(p_here_m: np.ndarray, *, lift_z_m: float) -> np.ndarray:
    """Set points (k, 3) [m] straight up from p (3,) [m] to lift_z_m [m] (one set point at p
    itself if it is already at or above that height)."""
    here = np.asarray(p_here_m, dtype=float)
    return line_path(here, np.array([here[0], here[1], max(lift_z_m, float(here[2]))]))
