"""The strategies a tracing algorithm is made of, and what they may do to the workstation.

The tracing loop (`forcetrace.tracing.loop`) is written once: initialise, approach, then per
point hold the force, record, check the stopping circle (Figure 9), step. An `Algorithm` fills
it with five strategies:

    Kinematics    command (probe centre -> joint set point) and measure (joints -> point).
                  EVERY motion of a trace goes through it: approach, steps, band moves,
                  recoveries, the park after a stop. A calibration therefore cannot be bypassed.
    ForceHold     what happens to the contact force after first contact and before each record
                  (the paper: move along F until inside the band, eq 71).
    Stepper       the move to the next contact point (the paper: dr at a right angle to F,
                  eqs 72-75); returns the new force, or a `Loss` when contact is gone.
    LossRecovery  regains contact after a `Loss` (the paper: bisection, Figure 10).
    Finisher      per-point extras after first contact and after each record, and the finished
                  contour at the end (the improved algorithm: stiffness probes, compensation).

and two with defaults: SetupMoves (the set points to SAFE and over to above the start; the
descent beside the part is the loop's short line steps) and JointSensing (how a record reads
the joints; the improved algorithm echoes the completed set point, `improved.echo`).

Strategies act only through a `Tracer`: moves and reads that pass the force monitor, the force
watchdog, the safety envelope and the recording, which no strategy can switch off. Forces are
those of the probe on the object, (3,) [N] in the base frame; positions are probe-centre set
points, (2,) [m] in the base frame at the tracing height.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NoReturn, Protocol, runtime_checkable

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.arm.paths import joint_path, line_path
from forcetrace.contour import ContourPoint
from forcetrace.hardware.interfaces import Arm
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.result import TraceResult


@dataclass(frozen=True)
class Loss:
    """Contact was lost on a step.

    Attributes:
        origin_xy_m: Where the step started, (2,) [m] in the base frame (the last contact).
        direction_xy: Direction of the step that lost contact, (2,), in the base frame.
        toward_xy: Unit direction of the last contact force, (2,): where the object is.
        step_m: Length of the step that lost contact [m].
    """

    origin_xy_m: np.ndarray
    direction_xy: np.ndarray
    toward_xy: np.ndarray
    step_m: float


class Tracer(Protocol):
    """What a strategy may do: guarded moves, monitored reads, events, the shared recoveries.

    Attributes:
        config: The algorithm's parameters (read only).
        result: The result being built (a strategy may read counts and add its ``extras``).
        p_xy: Current set point of the probe centre, (2,) [m] in the base frame.
        xy_moves: Number of `move_xy` calls so far (recoveries included), so a strategy can
            tell whether anything moved since it last did.
    """

    config: TraceConfig
    result: TraceResult
    p_xy: np.ndarray
    xy_moves: int

    def move_xy(self, p_xy: np.ndarray) -> None:
        """Move the probe centre to p_xy (2,) [m] at the tracing height (through Kinematics)."""

    def read(self) -> np.ndarray:
        """One force reading through the monitor and watchdog, (3,) [N] in the base frame."""

    def event(self, kind: str, detail: str = "") -> None:
        """Count an event and record it."""

    def not_regained(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """Contact not regained by the loss recovery: re-approach from origin_xy (2,) [m] along
        toward_xy (2,), or stop safely; returns the force after re-approach, (3,) [N]."""

    def vanished(self, origin_xy: np.ndarray) -> np.ndarray:
        """No force at all where there was contact: re-approach along the last contact force
        from origin_xy (2,) [m], or stop safely; returns the force, (3,) [N]."""

    def stop_safely(self, reason: str) -> NoReturn:
        """Park the arm and end the trace as aborted (always raises)."""


@runtime_checkable
class Kinematics(Protocol):
    """How the algorithm turns probe-centre points into joint set points and back."""

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """Joint set points (5,) [rad] that put the probe centre at p (3,) [m], base frame.

        Raises:
            Unreachable: p is outside the arm's workspace.
        """

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """The probe centre (3,) [m] in the base frame for joint sensor angles q (5,) [rad]."""


@runtime_checkable
class ForceHold(Protocol):
    """Regulates the contact force between steps."""

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """After first contact (and the finisher's start); returns the force (3,) [N]."""

    def hold(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Before each point is recorded; returns the force to record (3,) [N]."""


@runtime_checkable
class Stepper(Protocol):
    """Moves to the next contact point."""

    def step(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray | Loss:
        """From the recorded point with force f (3,) [N]: the force after the step, or a Loss."""


@runtime_checkable
class LossRecovery(Protocol):
    """Regains contact lost on a step."""

    def regain(self, tracer: Tracer, loss: Loss) -> np.ndarray:
        """Moves until contact returns; the force then (3,) [N] (or `Tracer.not_regained`)."""


@runtime_checkable
class Finisher(Protocol):
    """Per-point extras and the finished contour."""

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Right after first contact; returns the force (3,) [N]."""

    def after_record(self, tracer: Tracer, point: ContourPoint, f_base_n: np.ndarray) -> np.ndarray:
        """After each recorded point (that did not close the contour); returns the force."""

    def finish(self, result: TraceResult) -> None:
        """At the end, whatever the status: may set ``result.contour`` to the finished points
        (keeping the recorded one as ``result.recorded``) and add ``result.extras``."""


@runtime_checkable
class StoppingTest(Protocol):
    """When the contour is closed (the paper: Figure 9's circle, `tracing.stopping`)."""

    def closes(self, p_xy: np.ndarray) -> bool:
        """Fed each recorded point (2,) [m] in the base frame; True ends the trace complete."""


@runtime_checkable
class ApproachRule(Protocol):
    """How the probe first finds the object from the start (the paper: 0.6 mm steps until
    |F_xy| > F_contact_min, eq 70)."""

    def approach(self, tracer: Tracer, direction_xy: np.ndarray) -> np.ndarray | None:
        """From `tracer.p_xy`, move towards the object along the unit direction (2,); the force
        at first contact (3,) [N], or None if there was none (the trace fails)."""


@runtime_checkable
class SetupMoves(Protocol):
    """The long moves before the approach, high above the table."""

    def to_safe(self, q_from_rad: np.ndarray, q_safe_rad: np.ndarray) -> np.ndarray:
        """Joint set points (k, 5) [rad] from where the arm is to SAFE, ending at q_safe."""

    def over(self, p_from_m: np.ndarray, p_to_m: np.ndarray) -> np.ndarray:
        """Probe-centre set points (k, 3) [m] from SAFE to above the start, ending at p_to."""


@runtime_checkable
class JointSensing(Protocol):
    """How the trace reads the joints for a record."""

    def attach(self, arm: Arm) -> Arm:
        """The arm the trace drives: `arm` (guarded) itself, or a wrapper passing every move,
        reset and read on to it."""

    def joints(self, tracer: Tracer, arm: Arm) -> np.ndarray:
        """The joint reading (5,) [rad] of a point being recorded, from the attached arm."""

    def noticed(self, kind: str) -> None:
        """Told of every event (e.g. to read the joints for real at the next record)."""


class ShortSetupMoves:
    """The paper's setup: joint steps of at most 5 deg to SAFE, 5 mm line steps over
    (`forcetrace.arm.paths`)."""

    def to_safe(self, q_from_rad: np.ndarray, q_safe_rad: np.ndarray) -> np.ndarray:
        """`motion.joint_path`."""
        return joint_path(q_from_rad, q_safe_rad)

    def over(self, p_from_m: np.ndarray, p_to_m: np.ndarray) -> np.ndarray:
        """`motion.line_path`."""
        return line_path(p_from_m, p_to_m)


class ReadJoints:
    """Every record reads the joint sensors."""

    def attach(self, arm: Arm) -> Arm:
        """The arm itself."""
        return arm

    def joints(self, tracer: Tracer, arm: Arm) -> np.ndarray:
        """arm.joints()."""
        return arm.joints()

    def noticed(self, kind: str) -> None:
        """Nothing."""


class NoFinisher:
    """A Finisher that adds nothing: the contour is the recorded points."""

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Nothing after first contact."""
        return f_base_n

    def after_record(self, tracer: Tracer, point: ContourPoint, f_base_n: np.ndarray) -> np.ndarray:
        """Nothing per point."""
        return f_base_n

    def finish(self, result: TraceResult) -> None:
        """Nothing at the end."""


@dataclass(frozen=True)
class AlgorithmSetup:
    """What an algorithm factory is given to build an algorithm for one trace.

    Attributes:
        geometry: The nominal geometry (the controller's angle units).
        config: The loop's parameters (the paper's by default).
        calibration: The newest stored calibration of this arm (its JSON parameters, see
            `forcetrace.improved.calibration`), or None if the arm has none.
        params: The plug-in's own parameters from the command line (KEY=VALUE, as strings).
    """

    geometry: ArmGeometry
    config: TraceConfig = PAPER_CONFIG
    calibration: Mapping[str, Any] | None = None
    params: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Algorithm:
    """A tracing algorithm: a name, the loop's parameters and its five strategies.

    Strategies may keep state for one trace, so build a fresh Algorithm per trace (a factory,
    see `forcetrace.tracing.pipeline.ALGORITHMS`). ``uses_calibration`` says whether the algorithm used
    the setup's calibration (reported as ``calibration_id``). ``stopping`` and ``approach``
    replace the loop's stopping circle (Figure 9) and approach (eq 70) when given (None: the
    paper's, with the config's radius, step and threshold).
    """

    name: str
    config: TraceConfig
    kinematics: Kinematics
    hold: ForceHold
    stepper: Stepper
    loss: LossRecovery
    finisher: Finisher = NoFinisher()
    setup: SetupMoves = ShortSetupMoves()
    sensing: JointSensing = ReadJoints()
    uses_calibration: bool = False
    stopping: StoppingTest | None = None
    approach: ApproachRule | None = None
