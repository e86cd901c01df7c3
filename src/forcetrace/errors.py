"""The package's error classes: one base class, every error says what was valid."""

from __future__ import annotations


class ForcetraceError(Exception):
    """Base class of every error forcetrace raises on purpose."""


class Unreachable(ForcetraceError, ValueError):
    """A Cartesian point the arm cannot reach (|C3| > 1, eq 29) or a joint limit."""


class FixedPointOverflow(ForcetraceError, OverflowError):
    """A scaled-integer result does not fit the 16-bit single or 32-bit double width."""


class ControllerLocked(ForcetraceError):
    """The robot controller has locked up (jammed) and answers nothing until reset."""


class SensorNotInitialised(ForcetraceError):
    """The force controller was read before it was initialised (OP, FT)."""


class ShapeError(ForcetraceError, ValueError):
    """An object outline that cannot be used: unknown name, malformed, self-intersecting."""


class StoreError(ForcetraceError):
    """The part library (SQLite) cannot be opened, read or written."""


class TraceFailed(ForcetraceError):
    """A trace that had begun (the arm moved) ended on an error of the workstation or the part
    library: it ran but did not finish (exit 1). It ended backed off and lifted if the arm still
    answered (not over a dead serial line).

    Attributes:
        trace_id: The trace in the library (``aborted``, or left ``running`` when the library
            could not close it: listed as incomplete).
        points: Points committed before the error.
    """

    def __init__(self, message: str, *, trace_id: int, points: int) -> None:
        super().__init__(message)
        self.trace_id, self.points = trace_id, points


class RecordingFailed(TraceFailed, StoreError):
    """The part library failed while a trace was being recorded."""


class ArmError(ForcetraceError, ValueError):
    """An arm description that cannot be used (`forcetrace.arm.kinematics.ArmGeometry`, an arm file of
    `forcetrace.arms`): the message names the field or key and what is valid."""


class UsageError(ForcetraceError, ValueError):
    """A command-line argument or typed input that is not valid."""


class ProtocolError(ForcetraceError):
    """A serial device sent something the protocol does not allow (docs/protocol.md), or the
    host asked for something it cannot encode (an overlong line, a set point out of range)."""


class SerialTimeout(ForcetraceError, TimeoutError):
    """A serial device did not answer within the timeout (and a lock-up is not the explanation)."""


class ArrayError(ForcetraceError, ValueError):
    """An array argument with the wrong shape or dtype (says which shape and dtype are valid)."""


class RenderError(ForcetraceError):
    """A picture, video or viewer could not be made (no OpenGL backend, no display, a file type
    that cannot be written); the message names the missing system package or the valid choice."""


class SimulationError(ForcetraceError):
    """The physics simulation became numerically unstable (MuJoCo reported a bad acceleration)."""


class SafetyViolation(ForcetraceError):
    """A set point outside the safety envelope (`forcetrace.safety`), refused before it was sent.

    Attributes:
        check: Which check refused it ("table clearance", "workspace radius", "joint limit", ...).
        limit: The limit it broke, as text with units.
    """

    def __init__(self, check: str, message: str, *, limit: str = ""):
        super().__init__(f"safety envelope, {check}: {message}" + (f" (limit {limit})" if limit else ""))
        self.check, self.limit = check, limit


class SensorFault(ForcetraceError):
    """The force sensor keeps failing (frames missing, readings implausible or frozen) after the
    retries and re-initialisation `forcetrace.safety.ForceMonitor` tries."""


class ForceLimit(SafetyViolation):
    """A motion stopped because the probe met more force than the watch allows (it pressed on
    something: the object, its top, the table).

    Attributes:
        f_base_n: The force of the probe on the object that stopped it, (3,) [N], base frame.
    """

    def __init__(self, message: str, *, f_base_n: object, limit: str = ""):
        super().__init__("force watch", message, limit=limit)
        self.f_base_n = f_base_n
        self.limit = limit


class SerialLinkLost(ForcetraceError):
    """A serial port failed under a driver (device unplugged, emulator gone): the message names
    the port and the device, and what to check."""


class PluginFailed(ForcetraceError):
    """A plug-in algorithm (``--algorithm PATH.py:FACTORY``, an installed one, a student's code)
    misbehaved during a trace: it raised, returned something that is not what its strategy must
    return (None, a string, a non-finite number), spent more than its time per call, or asked for
    more memory than one call may have (`forcetrace.plugin`). The trace stops parked (exit 1).

    Attributes:
        plugin: The plug-in's spec as given (``examples/custom_step.py:make_algorithm``).
        where: The strategy call it failed in (``stepper.step``).
    """

    def __init__(self, message: str, *, plugin: str, where: str) -> None:
        super().__init__(message)
        self.plugin, self.where = plugin, where
