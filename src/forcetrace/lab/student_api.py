"""The student API: a student's tracer.py (and kinematics.py) as an `Algorithm` of the one loop.

The student writes decisions in the paper's units (forces [oz], distances [m], base frame) on a
`Probe`; the adapters here turn them into the loop's strategies (`forcetrace.tracing.strategies`),
so every move of a student's tracer goes through the loop's `Tracer`: the algorithm's kinematics,
the safety envelope, the force monitor and watchdog, the recording and the parking. The student
has hooks the plug-in API gives every algorithm: its own approach rule (`ApproachRule`), its own
stopping test (`StoppingTest`), a step budget (`TraceConfig.max_moves`), separate thresholds
(contact, band low, re-approach) and parameters from the command line (`parse_params`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from types import ModuleType
from typing import Any

import numpy as np

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.contour import TraceStatus
from forcetrace.errors import Unreachable, UsageError
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.paper import NominalKinematics
from forcetrace.tracing.result import TraceStopped
from forcetrace.tracing.strategies import Algorithm, Kinematics, Loss, Tracer
from forcetrace.units import ozf_to_newtons

N_PER_OZ = float(ozf_to_newtons(1.0))
"""Newtons per ounce of force."""

TENTHS_PER_M = 10000
"""The fixed-point kinematics' length unit: tenths of a millimetre per metre."""


class Force(tuple):
    """A reading as the student sees it: (fx, fy) [oz] in the base frame; ``raw_n`` keeps the
    loop's full reading (3,) [N] so a force handed back is recorded as it was read."""

    raw_n: np.ndarray

    def __new__(cls, raw_n: np.ndarray) -> Force:
        raw = np.asarray(raw_n, dtype=float)
        self = super().__new__(cls, (float(raw[0]) / N_PER_OZ, float(raw[1]) / N_PER_OZ))
        self.raw_n = raw
        return self


def to_newtons(f: Any) -> np.ndarray:
    """A force a student's function returned, as the loop's (3,) [N]."""
    if isinstance(f, Force):
        return f.raw_n
    fx, fy = (float(v) for v in f)
    return np.array([fx * N_PER_OZ, fy * N_PER_OZ, 0.0])


class Probe:
    """What a student's tracer may do (see templates/tracer.py.tmpl): guarded moves, monitored
    readings, events. Enforces the step budget on every move.

    Args:
        tracer: The loop's `Tracer` of this trace.
    """

    def __init__(self, tracer: Tracer) -> None:
        self._tracer = tracer

    def position(self) -> tuple[float, float]:
        """The probe centre's set point (x, y) [m] in the base frame."""
        return (float(self._tracer.p_xy[0]), float(self._tracer.p_xy[1]))

    def move_to(self, x: float, y: float) -> None:
        """Move the probe centre to (x, y) [m] at the tracing height (guarded)."""
        budget = self._tracer.config.max_moves
        if budget is not None and self._tracer.result.moves >= budget:
            raise TraceStopped(TraceStatus.FAILED, f"step budget used up: {budget} moves")
        target = np.array([float(x), float(y)])
        if not np.all(np.isfinite(target)):
            raise TraceStopped(TraceStatus.FAILED, f"the tracer asked for a move to ({x}, {y})")
        self._tracer.move_xy(target)

    def move_by(self, dx: float, dy: float) -> None:
        """Move by (dx, dy) [m] from the current set point."""
        x, y = self.position()
        self.move_to(x + float(dx), y + float(dy))

    def force(self) -> Force:
        """One reading (fault monitor, watchdog): (fx, fy) [oz], base frame."""
        return Force(self._tracer.read())

    def note(self, kind: str, detail: str = "") -> None:
        """Count an event."""
        self._tracer.event(str(kind), str(detail))


class StudentHold:
    """ForceHold: the student's hold_band(probe, f, params)."""

    def __init__(self, module: ModuleType, params: dict[str, Any]) -> None:
        self.module, self.params = module, params

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Nothing after first contact."""
        return f_base_n

    def hold(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """hold_band."""
        return to_newtons(self.module.hold_band(Probe(tracer), Force(f_base_n), self.params))


class StudentStep:
    """Stepper: the student's step(probe, f, params); None is a `Loss`."""

    def __init__(self, module: ModuleType, params: dict[str, Any]) -> None:
        self.module, self.params = module, params

    def step(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray | Loss:
        """step; a lost contact becomes a Loss along the move the student made."""
        origin = tracer.p_xy.copy()
        size = float(np.hypot(f_base_n[0], f_base_n[1]))
        if size <= 1e-9:
            return tracer.vanished(origin)
        f_new = self.module.step(Probe(tracer), Force(f_base_n), self.params)
        if f_new is not None:
            return to_newtons(f_new)
        moved = tracer.p_xy - origin
        length = float(np.hypot(moved[0], moved[1]))
        toward = f_base_n[:2] / size
        direction = moved / length if length > 1e-12 else np.array([toward[1], -toward[0]])
        return Loss(origin, direction, toward, max(length, 1e-6))


class StudentRegain:
    """LossRecovery: the student's regain(probe, origin, direction, toward, params); None hands
    over to the loop's re-approach (`Tracer.not_regained`)."""

    def __init__(self, module: ModuleType, params: dict[str, Any]) -> None:
        self.module, self.params = module, params

    def regain(self, tracer: Tracer, loss: Loss) -> np.ndarray:
        """regain, else the loop's re-approach."""
        f = self.module.regain(Probe(tracer), _pair(loss.origin_xy_m), _pair(loss.direction_xy),
                               _pair(loss.toward_xy), self.params)
        if f is None:
            return tracer.not_regained(loss.origin_xy_m, loss.toward_xy)
        return to_newtons(f)


class StudentStop:
    """StoppingTest: the student's StopCircle(radius).closes(p)."""

    def __init__(self, module: ModuleType, params: dict[str, Any]) -> None:
        self.circle = module.StopCircle(params["stop_radius_m"])

    def closes(self, p_xy: np.ndarray) -> bool:
        """StopCircle.closes."""
        return bool(self.circle.closes(_pair(p_xy)))


class StudentApproach:
    """ApproachRule: the student's approach(probe, direction, params)."""

    def __init__(self, module: ModuleType, params: dict[str, Any]) -> None:
        self.module, self.params = module, params

    def approach(self, tracer: Tracer, direction_xy: np.ndarray) -> np.ndarray | None:
        """approach; None when nothing was hit."""
        f = self.module.approach(Probe(tracer), _pair(direction_xy), self.params)
        return None if f is None else to_newtons(f)


class StudentKinematics:
    """Kinematics: the student's fixed-point inverse and forward (kinematics.py), in tenths of a
    millimetre and 1e-4 rad, at the loop's metres and radians."""

    def __init__(self, module: ModuleType) -> None:
        self.module = module

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """inverse(round(p * 1e4)) / 1e4 [rad]; the student's Unreachable becomes forcetrace's."""
        p = tuple(int(round(float(v) * TENTHS_PER_M)) for v in np.asarray(p_base_m)[:3])
        try:
            q = self.module.inverse(p)
        except self.module.Unreachable as error:
            raise Unreachable(f"the student's inverse refused {p} [0.1 mm]: {error}") from None
        return np.array([float(v) for v in q]) / TENTHS_PER_M

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """forward(round(q * 1e4)) / 1e4 [m]."""
        q = tuple(int(round(float(v) * TENTHS_PER_M)) for v in np.asarray(q_rad)[:5])
        return np.array([float(v) for v in self.module.forward(q)]) / TENTHS_PER_M


def _pair(v: Any) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


def config_from_params(params: Mapping[str, Any], base: TraceConfig = PAPER_CONFIG) -> TraceConfig:
    """The loop's parameters from a student's PARAMS (forces [oz], lengths [m])."""
    def newtons(key: str) -> float | None:
        value = params.get(key)
        return None if value is None else float(value) * N_PER_OZ
    return replace(base, f_contact_min_n=float(params["f_contact_min_oz"]) * N_PER_OZ,
                   f_jam_n=float(params["f_jam_oz"]) * N_PER_OZ,
                   f_band_low_set_n=newtons("f_band_low_oz"), f_reapproach_n=newtons("f_reapproach_oz"),
                   approach_step_m=float(params["approach_step_m"]), max_approach_m=float(params["max_approach_m"]),
                   step_m=float(params["step_m"]), band_step_m=float(params["band_step_m"]),
                   max_band_corrections=int(params["max_band_corrections"]),
                   stop_radius_m=float(params["stop_radius_m"]), max_halvings=int(params["max_halvings"]),
                   max_moves=int(params["max_moves"]))


def parse_params(pairs: list[str], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """`defaults` (the student's PARAMS) with ``KEY=VALUE`` overrides from the command line.

    Raises:
        UsageError: not KEY=VALUE, an unknown key, or a value that is not a number (or "none").
    """
    params = dict(defaults)
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or key not in defaults:
            raise UsageError(f"--param {pair!r}: give KEY=VALUE with KEY one of {', '.join(sorted(defaults))}")
        params[key] = _number(key, text)
    return params


def _number(key: str, text: str) -> float | int | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--param {key}={text!r}: not a number") from None
    if not np.isfinite(value) or value < 0:
        raise UsageError(f"--param {key}={text!r}: give a finite number >= 0")
    return int(value) if value.is_integer() and key.startswith("max_") else value


def student_algorithm(tracer_module: ModuleType, params: Mapping[str, Any], *,
                      kinematics_module: ModuleType | None = None) -> Algorithm:
    """The student's tracer as a fresh Algorithm of the one loop (kinematics: the student's if
    given, else the nominal float kinematics)."""
    chosen = dict(params)
    kinematics: Kinematics = (NominalKinematics(DEFAULT_GEOMETRY) if kinematics_module is None
                              else StudentKinematics(kinematics_module))
    return Algorithm(name="student", config=config_from_params(chosen), kinematics=kinematics,
                     hold=StudentHold(tracer_module, chosen), stepper=StudentStep(tracer_module, chosen),
                     loss=StudentRegain(tracer_module, chosen), stopping=StudentStop(tracer_module, chosen),
                     approach=StudentApproach(tracer_module, chosen))
