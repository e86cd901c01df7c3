"""Parametric errors: the simulated arm's true geometry against the nominal one (paper, section 2).

The controller converts angles with the nominal `ArmGeometry` (lengths "measured using a steel
ruler", zero positions "inaccurately measured", gear ratios "taken for granted from the operator's
manual"); the simulated arm is built from a true geometry that differs by seeded random amounts.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.sim.profile import Profile


def true_geometry(nominal: ArmGeometry, profile: Profile, seed: int) -> ArmGeometry:
    """The simulated arm's real geometry: nominal plus seeded errors of the profile's size.

    The same (nominal, profile, seed) always gives the same arm; a profile with zero sigmas gives
    the nominal geometry itself.

    Args:
        nominal: The geometry the controller software uses.
        profile: Supplies length_sigma_m [m], zero_sigma_units [controller units] and
            gear_sigma_rel (relative).
        seed: Seed of the arm's errors (a numpy Generator of its own).

    Returns:
        The true geometry; its zero_units may be fractional [controller units].
    """
    if profile.length_sigma_m == profile.zero_sigma_units == profile.gear_sigma_rel == 0.0:
        return nominal
    rng = np.random.default_rng([seed, 0x6E6B])  # stream of its own: "nk" for the NNK arm
    lengths = np.array([nominal.l1, nominal.l2, nominal.l3, nominal.l4, nominal.l5])
    lengths = lengths + rng.normal(0.0, profile.length_sigma_m, 5)
    zeros = np.asarray(nominal.zero_units, float) + rng.normal(0.0, profile.zero_sigma_units, 5)
    gears = np.asarray(nominal.units_per_rad) * (1.0 + rng.normal(0.0, profile.gear_sigma_rel, 5))
    return replace(
        nominal,
        l1=float(lengths[0]), l2=float(lengths[1]), l3=float(lengths[2]),
        l4=float(lengths[3]), l5=float(lengths[4]),
        zero_units=tuple(float(z) for z in zeros),
        units_per_rad=tuple(float(g) for g in gears),
    )
