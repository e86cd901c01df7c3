"""Conversions between SI (used everywhere inside) and the paper's units (used at the edges).

The paper measures force in ounces of force, distance in tenths of a millimetre (its
fixed-point positions) and angles in degrees.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

NEWTONS_PER_OZF = 0.278013851
"""One ounce-force in [N] (avoirdupois ounce times standard gravity)."""

METRES_PER_TENTH_MM = 1e-4
"""One tenth of a millimetre in [m]: the paper's fixed-point distance unit."""


def ozf_to_newtons(f_ozf: ArrayLike) -> np.ndarray:
    """Force in [ozf] -> [N], any shape."""
    return np.asarray(f_ozf, dtype=float) * NEWTONS_PER_OZF


def newtons_to_ozf(f_n: ArrayLike) -> np.ndarray:
    """Force in [N] -> [ozf], any shape."""
    return np.asarray(f_n, dtype=float) / NEWTONS_PER_OZF


def metres_to_tenths_mm(d_m: ArrayLike) -> np.ndarray:
    """Distance in [m] -> [0.1 mm] as float (round or truncate at the call site)."""
    return np.asarray(d_m, dtype=float) / METRES_PER_TENTH_MM


def tenths_mm_to_metres(d_tenths: ArrayLike) -> np.ndarray:
    """Distance in [0.1 mm] -> [m], any shape."""
    return np.asarray(d_tenths, dtype=float) * METRES_PER_TENTH_MM


def degrees_to_radians(a_deg: ArrayLike) -> np.ndarray:
    """Angle in [deg] -> [rad], any shape."""
    return np.deg2rad(np.asarray(a_deg, dtype=float))


def radians_to_degrees(a_rad: ArrayLike) -> np.ndarray:
    """Angle in [rad] -> [deg], any shape."""
    return np.rad2deg(np.asarray(a_rad, dtype=float))
