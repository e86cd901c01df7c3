"""The calibrated model of the arm's gear trains: a geometry plus gear eccentricity (beyond the paper).

The paper lists the parametric errors behind its edge distortion, "the length information of
the arm is approximate, as is the joint angle zero positions and as is the arm gear ratios ...
along with the eccentricity of the gears this will lead to nonlinear distortion" (section 4). A
geometry (`ArmGeometry`) carries the first three; `GearTrains` adds the fourth: each joint's gear
train has an intermediate stage that turns ``turns`` times per turn of the joint (the gear
train's design, the manual's tooth counts), and an eccentric gear in it shifts the joint's output
by a once-per-revolution error of that stage,

    theta_out = theta + (a cos(n theta) + b sin(n theta)) / units_per_rad,

theta the joint's equation angle from its encoder count through the geometry (eqs 1-5 read
backwards), n the stage's turns per joint turn, a and b the error's cosine and sine amplitudes in
controller units (an amplitude sqrt(a^2 + b^2) and a phase, fitted linearly as a and b).
Measuring goes counts -> theta_out; commanding inverts it (fixed point: the error's slope
n sqrt(a^2 + b^2) / units_per_rad is far below one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.errors import ForcetraceError
from forcetrace.improved.parameters import NNK_ECCENTRIC_STAGE_TURNS

_INVERSION_ROUNDS = 4
"""Fixed-point rounds of `GearTrains.encoder_units` (each multiplies the error by the slope,
about 1e-2 here: four rounds reach 1e-10 of the eccentricity)."""


class GearTrainError(ForcetraceError):
    """An eccentricity that does not fit the arm (not five joints, or not finite)."""


@dataclass(frozen=True)
class Eccentricity:
    """Once-per-revolution errors of each joint's eccentric gear stage.

    Attributes:
        turns: Turns of the eccentric stage per turn of the joint, per joint (five; 0: none).
        cos_units: Cosine amplitude a of each joint's error, (5,) [controller units].
        sin_units: Sine amplitude b of each joint's error, (5,) [controller units].
    """

    turns: tuple[int, ...] = NNK_ECCENTRIC_STAGE_TURNS
    cos_units: tuple[float, ...] = (0.0,) * 5
    sin_units: tuple[float, ...] = (0.0,) * 5

    def __post_init__(self) -> None:
        """Raises GearTrainError unless each field has five finite values."""
        for name in ("turns", "cos_units", "sin_units"):
            values = tuple(getattr(self, name))
            if len(values) != 5 or not np.all(np.isfinite(np.asarray(values, float))):
                raise GearTrainError(f"eccentricity {name} must be five finite numbers, got {values!r}")
            object.__setattr__(self, name, values)

    def error_units(self, theta_rad: ArrayLike) -> np.ndarray:
        """The output error a cos(n theta) + b sin(n theta) at joint angles theta.

        Args:
            theta_rad: Equation angles, shape (..., 5) [rad].

        Returns:
            Each joint's output error, shape (..., 5) [controller units].
        """
        phase = np.asarray(self.turns, float) * np.asarray(theta_rad, float)
        return np.asarray(self.cos_units) * np.cos(phase) + np.asarray(self.sin_units) * np.sin(phase)

    def amplitude_units(self) -> np.ndarray:
        """Each joint's error amplitude sqrt(a^2 + b^2), (5,) [controller units]."""
        return np.hypot(np.asarray(self.cos_units), np.asarray(self.sin_units))

    def as_dict(self) -> dict:
        """JSON-ready: turns, cosine and sine amplitudes and the amplitude [controller units]."""
        return {"turns": list(self.turns), "cos_units": list(self.cos_units),
                "sin_units": list(self.sin_units),
                "amplitude_units": [float(a) for a in self.amplitude_units()]}

    @classmethod
    def from_dict(cls, stored: dict | None) -> Eccentricity:
        """The eccentricity `as_dict` stored; None (a calibration stored before the eccentricity
        was identified) gives zeros with the NNK arm's turns."""
        if stored is None:
            return cls()
        return cls(turns=tuple(int(n) for n in stored["turns"]),
                   cos_units=tuple(float(a) for a in stored["cos_units"]),
                   sin_units=tuple(float(b) for b in stored["sin_units"]))


@dataclass(frozen=True)
class GearTrains:
    """How encoder counts map to joint output angles: a geometry and its gears' eccentricity.

    Attributes:
        geometry: The (calibrated) geometry: lengths, zero offsets, gear ratios.
        eccentricity: The eccentric stages' errors (zeros: the geometry alone).
    """

    geometry: ArmGeometry
    eccentricity: Eccentricity = Eccentricity()

    @classmethod
    def of(cls, model: ArmGeometry | GearTrains) -> GearTrains:
        """`model` itself, or a bare geometry as gear trains without eccentricity."""
        return model if isinstance(model, GearTrains) else cls(model)

    def output_rad(self, units: ArrayLike) -> np.ndarray:
        """Joint output angles, shape (..., 5) [rad], at encoder counts `units` (..., 5)."""
        theta = self.geometry.from_controller(units)
        return theta + self.eccentricity.error_units(theta) / self._signed_units_per_rad()

    def encoder_units(self, output_rad: ArrayLike, *, rounded: bool = True) -> np.ndarray:
        """The encoder counts (..., 5) that put the joint outputs at `output_rad` (..., 5) [rad]
        (`output_rad` inverted by fixed-point iteration); whole counts unless ``rounded`` is False."""
        target = np.asarray(output_rad, float)
        theta = target
        for _ in range(_INVERSION_ROUNDS):
            theta = target - self.eccentricity.error_units(theta) / self._signed_units_per_rad()
        return self.geometry.to_controller(theta, rounded=rounded)

    def _signed_units_per_rad(self) -> np.ndarray:
        """direction * units_per_rad, (5,) [units/rad] (an error in units as an angle)."""
        g = self.geometry
        return np.asarray(g.direction, float) * np.asarray(g.units_per_rad, float)
