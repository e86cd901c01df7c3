"""Parametric errors: the simulated arm's true geometry against the nominal one (paper, section 2).

The controller converts angles with the nominal `ArmGeometry` (lengths "measured using a steel
ruler", zero positions "inaccurately measured", gear ratios "taken for granted from the operator's
manual"); the simulated arm is built from a true geometry that differs by seeded random amounts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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


@dataclass(frozen=True)
class Transmission:
    """The simulated arm's gear trains: the true geometry's linear mapping plus gear eccentricity.

    Each joint's gear train has an intermediate stage that turns ``turns`` times per turn of the
    joint; its eccentricity (a once-per-revolution error of that gear, paper section 4: "along
    with the eccentricity of the gears this will lead to nonlinear distortion") shifts the joint's
    output by ``amplitude sin(turns theta + phase)``. Over a part (the waist turns about 10 degrees
    round a 50 mm part at 0.3 m) that is a broad bend no rigid fit removes.

    Attributes:
        geometry: The true geometry (lengths, zero offsets, gear ratios).
        amplitude_rad: Eccentricity amplitude per joint, shape (5,), [rad].
        turns: Turns of the eccentric stage per joint turn, per joint (0: none).
        phase_rad: Phase of each eccentric stage, shape (5,), [rad].
    """

    geometry: ArmGeometry
    amplitude_rad: tuple[float, ...] = (0.0,) * 5
    turns: tuple[int, ...] = (0,) * 5
    phase_rad: tuple[float, ...] = (0.0,) * 5

    def _error_rad(self, theta_rad: np.ndarray) -> np.ndarray:
        """The eccentricity's output error at joint angles theta (5,) [rad], (5,) [rad]."""
        return np.asarray(self.amplitude_rad) * np.sin(np.asarray(self.turns) * theta_rad
                                                       + np.asarray(self.phase_rad))

    def output_rad(self, units: np.ndarray) -> np.ndarray:
        """Joint output angles (equation angles, (5,) [rad]) where the motors stand at
        encoder counts `units` (5,) [controller units]."""
        theta = self.geometry.from_controller(units)
        return theta + self._error_rad(theta)

    def encoder_units(self, output_rad: np.ndarray) -> np.ndarray:
        """The encoder counts, unrounded ((5,) [controller units]), of joint outputs at
        `output_rad` (5,) [rad]: `output_rad` inverted by fixed-point iteration (the error's
        slope, amplitude x turns, is far below one, so three rounds reach 1e-12 rad)."""
        theta = np.asarray(output_rad, float)
        for _ in range(3):
            theta = output_rad - self._error_rad(theta)
        return self.geometry.to_controller(theta, rounded=False)


def true_transmission(nominal: ArmGeometry, profile: Profile, seed: int) -> Transmission:
    """The simulated arm's gear trains: `true_geometry` and seeded eccentricities of the
    profile's size (`eccentricity_sigma_units` per joint, a uniform phase), on a random stream of
    their own so the geometry's errors are the same with or without them.

    Args:
        nominal: The geometry the controller software uses.
        profile: Supplies the sigmas and `eccentric_stage_turns`.
        seed: Seed of the arm's errors.
    """
    geometry = true_geometry(nominal, profile, seed)
    if profile.eccentricity_sigma_units == 0.0:
        return Transmission(geometry)
    rng = np.random.default_rng([seed, 0x6563])  # "ec": the eccentricities' own stream
    amplitude = (rng.normal(0.0, profile.eccentricity_sigma_units, 5)
                 / np.abs(np.asarray(geometry.units_per_rad)))
    phase = rng.uniform(0.0, 2.0 * np.pi, 5)
    return Transmission(geometry, amplitude_rad=tuple(float(a) for a in amplitude),
                        turns=tuple(int(n) for n in profile.eccentric_stage_turns),
                        phase_rad=tuple(float(p) for p in phase))
