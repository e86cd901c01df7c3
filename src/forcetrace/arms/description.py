"""An arm as data: the TOML description of one 5-joint arm, checked, and the geometry built from it.

An arm file has exactly these keys (docs/arms.md)::

    name = "nnk"
    l1_m = 0.23                         # link lengths, Table 3 [m]
    l2_m = 0.22
    l3_m = 0.22
    l4_m = 0.0
    l5_m = 0.12
    lower_deg = [-150, -30, -160, -135, -180]   # joint limits theta1..theta5 [deg]
    upper_deg = [150, 120, 0, 135, 180]
    zero_units = [0, 9000, -9000, 0, 0]         # controller reading at the software zero
    units_per_deg = [100, 100, 100, 100, 100]   # gear ratio x encoder [units/deg]
    direction = [1, -1, 1, -1, 1]               # controller's sense against the paper's

The simulated arm, the safety envelope and the fixed-point kinematics are all built from the one
`ArmGeometry` of a description (`ArmDescription.geometry`); calibrations and traces in the part
library name the arm by `ArmDescription.key`: its name and a digest of its numbers.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, checked_arm
from forcetrace.errors import ArmError

if TYPE_CHECKING:
    from forcetrace.fixedpoint import FixedGeometry

_DEG = np.pi / 180.0
"""Radians per degree, exactly as the geometry has always been written (-150 * _DEG, 100 / _DEG)."""

_NAME = re.compile(r"[a-z0-9][a-z0-9_-]{0,39}")
"""A valid arm name: lower-case letters, digits, - and _, at most 40 characters."""

LINKS = ("l1_m", "l2_m", "l3_m", "l4_m", "l5_m")
"""The link keys (checked as `forcetrace.arm.kinematics.ArmGeometry` checks l1..l5)."""


@dataclass(frozen=True)
class ArmDescription:
    """One arm, in the units of its file (metres, degrees, controller units).

    Attributes:
        name: What the arm is called (lower case, digits, - and _).
        l1_m .. l5_m: Link lengths of Table 3 [m].
        lower_deg, upper_deg: Joint limits theta1..theta5 [deg], five each, lower < upper.
        zero_units: Controller reading at the software zero, per joint [controller units].
        units_per_deg: Gear ratio times encoder resolution, per joint [units/deg], nonzero.
        direction: +1 or -1 per joint: the controller's sense of rotation against the paper's.
    """

    name: str
    l1_m: float
    l2_m: float
    l3_m: float
    l4_m: float
    l5_m: float
    lower_deg: tuple[float, ...]
    upper_deg: tuple[float, ...]
    zero_units: tuple[float, ...]
    units_per_deg: tuple[float, ...]
    direction: tuple[int, ...]

    def __post_init__(self) -> None:
        """Check every key as its file names it.

        Raises:
            ArmError: naming the key and what is valid.
        """
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ArmError(f"name = {self.name!r}: valid: 1 to 40 lower-case letters, digits, - or _, "
                           "starting with a letter or digit")
        checked = checked_arm([(key, getattr(self, key)) for key in KEYS[1:]], angle_unit="deg",
                              gear_unit="units/deg")
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any]) -> ArmDescription:
        """The description of a parsed arm file (its top-level table).

        Raises:
            ArmError: a key missing or unknown (naming them and the valid keys), or a bad value.
        """
        missing = [key for key in KEYS if key not in table]
        unknown = sorted(set(table) - set(KEYS))
        if missing or unknown:
            said = "; ".join(part for part in (f"missing {', '.join(missing)}" if missing else "",
                                               f"unknown {', '.join(unknown)}" if unknown else "") if part)
            raise ArmError(f"{said}: valid keys: {', '.join(KEYS)}")
        return cls(**{key: table[key] for key in KEYS})

    @classmethod
    def from_toml(cls, text: str) -> ArmDescription:
        """The description in TOML `text`.

        Raises:
            ArmError: not TOML (with the parser's line and column), or a bad description.
        """
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ArmError(f"not valid TOML: {error}") from None
        return cls.from_mapping(table)

    def to_toml(self) -> str:
        """The description as an arm file (`from_toml` gives it back equal)."""
        lines = [f"name = {json.dumps(self.name)}"]
        lines += [f"{key} = {_toml_number(getattr(self, key))}" for key in LINKS]
        lines += [f"{key} = [{', '.join(_toml_number(v) for v in getattr(self, key))}]" for key in KEYS[6:]]
        return "\n".join(lines) + "\n"

    def as_dict(self) -> dict[str, Any]:
        """The keys and values of the file, as JSON-serialisable lists and numbers."""
        return {key: list(value) if isinstance(value, tuple) else value for key, value in
                ((key, getattr(self, key)) for key in KEYS)}

    def record(self) -> dict[str, Any]:
        """What a trace stores of its arm (`as_dict` and ``key``): enough to rebuild it."""
        return {**self.as_dict(), "key": self.key}

    @functools.cached_property
    def digest(self) -> str:
        """A digest of the numbers (not the name): 12 hex digits of SHA-256 over their canonical
        JSON (every number as a float, so 9000 and 9000.0 are one arm, and -0.0 is 0.0)."""
        numbers = {key: [float(v) + 0.0 for v in value] if isinstance(value, list) else float(value) + 0.0
                   for key, value in self.as_dict().items() if key != "name"}
        return hashlib.sha256(json.dumps(numbers, sort_keys=True).encode()).hexdigest()[:12]

    @property
    def key(self) -> str:
        """How the part library names this arm: ``NAME@DIGEST`` (another arm under the same name,
        e.g. an edited copy, has another key)."""
        return f"{self.name}@{self.digest}"

    @functools.cached_property
    def fixed_geometry(self) -> FixedGeometry:
        """The fixed-point program's constants of this arm (`forcetrace.fixedpoint`), from `geometry`.

        Raises:
            FixedPointOverflow: a link longer than a single-width number of 0.1 mm holds.
        """
        from forcetrace.fixedpoint import FixedGeometry

        return FixedGeometry.from_geometry(self.geometry)

    @functools.cached_property
    def geometry(self) -> ArmGeometry:
        """The geometry the kinematics, the envelope, the controller and the simulator use."""
        return ArmGeometry(
            l1=self.l1_m, l2=self.l2_m, l3=self.l3_m, l4=self.l4_m, l5=self.l5_m,
            lower_rad=tuple(v * _DEG for v in self.lower_deg),
            upper_rad=tuple(v * _DEG for v in self.upper_deg),
            zero_units=self.zero_units, units_per_rad=tuple(v / _DEG for v in self.units_per_deg),
            direction=self.direction)


KEYS = tuple(field.name for field in fields(ArmDescription))
"""The keys of an arm file, in their order."""


def _toml_number(value: float) -> str:
    """A TOML number that reads back as the same value: whole numbers without a point (9000),
    others as Python's shortest round-tripping form (0.22, 1e-05)."""
    if isinstance(value, int) or (float(value).is_integer() and abs(value) < 2**53):
        return str(int(value))
    return repr(float(value))
