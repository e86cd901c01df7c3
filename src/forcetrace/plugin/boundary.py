"""The boundary a plug-in algorithm runs behind: `behind_boundary(algorithm, ...)` wraps each of
its strategies (as `forcetrace.safety.GuardedArm` wraps an Arm), so whatever the plug-in does
ends the trace parked, exit 1, with its JSON line and one sentence naming it.

Every call of the plug-in's strategies goes through one `PluginWatch` (time per call, memory,
Ctrl-C) and its return value is checked against what the strategy must return:

    kinematics.command    joint set points, (5,) finite [rad] (Unreachable may be raised)
    kinematics.measure    a probe centre, (3,) finite [m]
    hold.*, loss.regain, finisher.start/after_record    a force, (3,) finite [N]
    stepper.step          a force, (3,) finite [N], or a `Loss` with finite fields
    setup.to_safe/over    set points, (k, 5) / (k, 3) finite, 1 <= k <= MAX_SETUP_POINTS
    sensing.joints        joint angles, (5,) finite [rad]; sensing.attach an `Arm`

Anything else (an exception of any kind, None, a string, NaN, a call over its time or memory)
makes the plug-in fail (`PluginFailed`): the watch remembers it, the loop's safe stop parks the
arm, and from then on the plug-in is out: its kinematics are replaced by the nominal ones
(`NominalKinematics` of the setup's geometry) so the park does not go through the code that
failed, its arm wrapper is bypassed, and its finisher is not called. The strategies see the
trace through a `Tracer` that only forwards the protocol's moves, reads and events (checked as
well: a NaN set point is the plug-in's fault, not the arm's), and whose calls are forcetrace's
time, not the plug-in's.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, NoReturn

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.contour import ContourPoint, TraceStatus
from forcetrace.errors import PluginFailed, Unreachable
from forcetrace.hardware.interfaces import Arm
from forcetrace.plugin.watch import PluginLimits, PluginWatch
from forcetrace.tracing.config import TraceConfig
from forcetrace.tracing.paper import NominalKinematics
from forcetrace.tracing.result import TraceResult
from forcetrace.tracing.strategies import Algorithm, Loss, Tracer

MAX_SETUP_POINTS = 100_000
"""Most set points a setup move may return (a path of 5 mm steps: 500 m)."""


def behind_boundary(algorithm: Algorithm, *, plugin: str, limits: PluginLimits,
                    geometry: ArmGeometry) -> Algorithm:
    """`algorithm` (a plug-in's) with every strategy behind one `PluginWatch` (see module doc).

    Args:
        algorithm: The algorithm the plug-in's factory returned.
        plugin: Its spec as given, named in every message.
        limits: Time and memory per call.
        geometry: The nominal geometry: the kinematics the park uses once the plug-in failed.
    """
    watch = PluginWatch(plugin, limits)
    checked = _Checks(watch)
    return replace(
        algorithm,
        kinematics=_Kinematics(algorithm.kinematics, checked, NominalKinematics(geometry)),
        hold=_Hold(algorithm.hold, checked), stepper=_Stepper(algorithm.stepper, checked),
        loss=_LossRecovery(algorithm.loss, checked), finisher=_Finisher(algorithm.finisher, checked),
        setup=_SetupMoves(algorithm.setup, checked), sensing=_Sensing(algorithm.sensing, checked))


class _Checks:
    """The watch, the plug-in's view of the trace, and the return-value checks."""

    def __init__(self, watch: PluginWatch) -> None:
        self.watch = watch
        self._tracers: dict[int, _Tracer] = {}

    def tracer(self, io: Tracer) -> _Tracer:
        """The plug-in's view of `io` (one per trace)."""
        view = self._tracers.get(id(io))
        if view is None or view.io is not io:
            view = self._tracers[id(io)] = _Tracer(io, self)
        return view

    def array(self, what: str, value: Any, shape: tuple[int, ...], meaning: str) -> np.ndarray:
        """`value` as a float array of `shape` (-1: any length), all finite; else the plug-in
        fails, naming what `what` must return."""
        if value is None or isinstance(value, (str, bytes)):
            raise self._wrong(what, f"returned {_kind(value)} where it must return {meaning}")
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise self._wrong(what, f"returned {_kind(value)} where it must return {meaning}") from None
        if array.ndim != len(shape) or any(n not in (-1, m) for n, m in zip(shape, array.shape)):
            raise self._wrong(what, f"returned {_kind(value)} of shape {array.shape} where it must "
                              f"return {meaning}")
        if not np.all(np.isfinite(array)):
            raise self._wrong(what, f"returned a non-finite number ({_first_bad(array)}) where it "
                              f"must return {meaning}")
        return array

    def force(self, what: str, value: Any) -> np.ndarray:
        """A force (3,) [N] the strategy returned."""
        return self.array(what, value, (3,), "a force, shape (3,), finite [N]")

    def _wrong(self, what: str, did: str) -> PluginFailed:
        return self.watch.failed(what, did)


def _kind(value: Any) -> str:
    if value is None:
        return "None"
    if isinstance(value, np.ndarray):
        return f"an array of {value.dtype}"
    return f"a {type(value).__name__}" if not isinstance(value, str) else f"a string {value[:40]!r}"


def _first_bad(array: np.ndarray) -> str:
    return str(array.flat[int(np.argmax(~np.isfinite(array.ravel())))])


class _Tracer:
    """What the plug-in's strategies see of the trace (the `Tracer` protocol, nothing more):
    every call is forcetrace's code, outside the plug-in's limits."""

    def __init__(self, io: Tracer, checks: _Checks) -> None:
        self.io, self._checks, self._watch = io, checks, checks.watch

    @property
    def config(self) -> TraceConfig:
        """The algorithm's parameters."""
        return self.io.config

    @property
    def result(self) -> TraceResult:
        """The result being built."""
        return self.io.result

    @property
    def p_xy(self) -> np.ndarray:
        """Current set point of the probe centre, (2,) [m] (a copy)."""
        return np.array(self.io.p_xy, dtype=float)

    @property
    def xy_moves(self) -> int:
        """`move_xy` calls so far."""
        return self.io.xy_moves

    def move_xy(self, p_xy: np.ndarray) -> None:
        """`Tracer.move_xy`, for a finite point (2,) [m] only."""
        point = self._checks.array("tracer.move_xy call", p_xy, (2,), "a point, shape (2,), finite [m]")
        self._watch.forcetrace(self.io.move_xy, point)

    def read(self) -> np.ndarray:
        """`Tracer.read`."""
        return self._watch.forcetrace(self.io.read)

    def event(self, kind: str, detail: str = "") -> None:
        """`Tracer.event` (kind and detail as text)."""
        self._watch.forcetrace(self.io.event, str(kind), str(detail))

    def not_regained(self, origin_xy: np.ndarray, toward_xy: np.ndarray) -> np.ndarray:
        """`Tracer.not_regained`."""
        origin = self._checks.array("tracer.not_regained call", origin_xy, (2,), "a point (2,) [m]")
        toward = self._checks.array("tracer.not_regained call", toward_xy, (2,), "a direction (2,)")
        return self._watch.forcetrace(self.io.not_regained, origin, toward)

    def vanished(self, origin_xy: np.ndarray) -> np.ndarray:
        """`Tracer.vanished`."""
        origin = self._checks.array("tracer.vanished call", origin_xy, (2,), "a point (2,) [m]")
        return self._watch.forcetrace(self.io.vanished, origin)

    def stop_safely(self, reason: str) -> NoReturn:
        """`Tracer.stop_safely`."""
        self._watch.forcetrace(self.io.stop_safely, str(reason))
        raise AssertionError("unreachable: stop_safely raises")  # pragma: no cover


class _Strategy:
    """One of the plug-in's strategies behind the watch."""

    def __init__(self, inner: Any, checks: _Checks) -> None:
        self.inner, self.checks, self.watch = inner, checks, checks.watch

    def _call(self, what: str, method: str, *args: Any, **kw: Any) -> Any:
        return self.watch.call(what, getattr(self.inner, method), *args, **kw)


class _Kinematics(_Strategy):
    """The plug-in's kinematics, or the nominal ones once it failed (so the park never goes
    through the code that failed)."""

    def __init__(self, inner: Any, checks: _Checks, fallback: NominalKinematics) -> None:
        super().__init__(inner, checks)
        self.fallback = fallback

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """Joint set points (5,) [rad] for p (3,) [m]."""
        if self.watch.fault is not None:
            return self.fallback.command(p_base_m)
        q = self._call("kinematics.command", "command", p_base_m, passes=(Unreachable,))
        return self.checks.array("kinematics.command", q, (5,), "joint set points, shape (5,), finite [rad]")

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """The probe centre (3,) [m] for joint angles q (5,) [rad]."""
        if self.watch.fault is not None:
            return self.fallback.measure(q_rad)
        p = self._call("kinematics.measure", "measure", q_rad)
        return self.checks.array("kinematics.measure", p, (3,), "a probe centre, shape (3,), finite [m]")


class _Hold(_Strategy):
    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """`ForceHold.start`."""
        return self.checks.force("hold.start", self._call("hold.start", "start",
                                                           self.checks.tracer(tracer), f_base_n))

    def hold(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """`ForceHold.hold`."""
        return self.checks.force("hold.hold", self._call("hold.hold", "hold",
                                                          self.checks.tracer(tracer), f_base_n))


class _Stepper(_Strategy):
    def step(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray | Loss:
        """`Stepper.step`: a force or a Loss, checked."""
        value = self._call("stepper.step", "step", self.checks.tracer(tracer), f_base_n)
        if not isinstance(value, Loss):
            return self.checks.array("stepper.step", value, (3,), "a force, shape (3,), finite "
                                     "[N], or a Loss")
        checked = {f.name: self.checks.array("stepper.step", getattr(value, f.name),
                                             () if f.name == "step_m" else (2,),
                                             f"a Loss whose {f.name} is finite")
                   for f in fields(Loss)}
        return Loss(origin_xy_m=checked["origin_xy_m"], direction_xy=checked["direction_xy"],
                    toward_xy=checked["toward_xy"], step_m=float(checked["step_m"]))


class _LossRecovery(_Strategy):
    def regain(self, tracer: Tracer, loss: Loss) -> np.ndarray:
        """`LossRecovery.regain`."""
        return self.checks.force("loss.regain", self._call("loss.regain", "regain",
                                                            self.checks.tracer(tracer), loss))


class _Finisher(_Strategy):
    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """`Finisher.start`."""
        return self.checks.force("finisher.start", self._call("finisher.start", "start",
                                                               self.checks.tracer(tracer), f_base_n))

    def after_record(self, tracer: Tracer, point: ContourPoint, f_base_n: np.ndarray) -> np.ndarray:
        """`Finisher.after_record`."""
        return self.checks.force("finisher.after_record", self._call(
            "finisher.after_record", "after_record", self.checks.tracer(tracer), point, f_base_n))

    def finish(self, result: TraceResult) -> None:
        """`Finisher.finish`, unless the plug-in failed before. If it fails here (the arm is
        already parked), the points stay as recorded and the trace ends aborted, saying why."""
        if self.watch.fault is not None:
            return
        kept = result.contour, result.recorded, dict(result.extras)
        try:
            self._call("finisher.finish", "finish", result)
        except PluginFailed as error:
            result.contour, result.recorded, result.extras = kept
            result.contour.status = TraceStatus.ABORTED
            result.message = f"stopped: {error}"


class _SetupMoves(_Strategy):
    def to_safe(self, q_from_rad: np.ndarray, q_safe_rad: np.ndarray) -> np.ndarray:
        """`SetupMoves.to_safe`: (k, 5) finite set points [rad]."""
        path = self._call("setup.to_safe", "to_safe", q_from_rad, q_safe_rad)
        return self._bounded("setup.to_safe", path, 5)

    def over(self, p_from_m: np.ndarray, p_to_m: np.ndarray) -> np.ndarray:
        """`SetupMoves.over`: (k, 3) finite probe-centre set points [m]."""
        return self._bounded("setup.over", self._call("setup.over", "over", p_from_m, p_to_m), 3)

    def _bounded(self, what: str, path: Any, width: int) -> np.ndarray:
        array = self.checks.array(what, path, (-1, width), f"set points, shape (k, {width}), finite")
        if not 1 <= len(array) <= MAX_SETUP_POINTS:
            raise self.watch.failed(what, f"returned {len(array)} set points (valid: 1 to "
                                    f"{MAX_SETUP_POINTS})")
        return array


class _Sensing(_Strategy):
    """The plug-in's joint sensing; its arm wrapper behind the watch too."""

    def __init__(self, inner: Any, checks: _Checks) -> None:
        super().__init__(inner, checks)
        self.attached: Arm | None = None

    def attach(self, arm: Arm) -> Arm:
        """`JointSensing.attach`: the plug-in's arm (behind the watch), or the arm itself once
        the plug-in failed. A failure here is remembered and stops the trace at its first
        strategy call (the loop has not started yet)."""
        try:
            attached = self._call("sensing.attach", "attach", _ForcetraceArm(arm, self.watch))
            if not isinstance(attached, Arm):
                raise self.watch.failed("sensing.attach", f"returned {_kind(attached)}, not an Arm")
        except PluginFailed:
            return arm
        self.attached = attached
        return _PluginArm(attached, arm, self.watch)

    def joints(self, tracer: Tracer, arm: Arm) -> np.ndarray:
        """`JointSensing.joints` (given the plug-in's own arm), checked (5,) finite [rad]."""
        if self.watch.fault is not None:
            return arm.joints()
        q = self._call("sensing.joints", "joints", self.checks.tracer(tracer), self.attached or arm)
        return self.checks.array("sensing.joints", q, (5,), "joint angles, shape (5,), finite [rad]")

    def noticed(self, kind: str) -> None:
        """`JointSensing.noticed` (not once the plug-in failed)."""
        if self.watch.fault is None:
            self._call("sensing.noticed", "noticed", kind)


class _ForcetraceArm(Arm):
    """The arm as the plug-in's arm wrapper sees it: forcetrace's time, not the plug-in's."""

    def __init__(self, arm: Arm, watch: PluginWatch) -> None:
        self.arm, self.watch = arm, watch

    def move(self, q: np.ndarray) -> None:
        """`Arm.move`."""
        self.watch.forcetrace(self.arm.move, q)

    def joints(self) -> np.ndarray:
        """`Arm.joints`."""
        return self.watch.forcetrace(self.arm.joints)

    def reset(self) -> None:
        """`Arm.reset`."""
        self.watch.forcetrace(self.arm.reset)


class _PluginArm(Arm):
    """The plug-in's arm wrapper behind the watch; the arm itself once the plug-in failed."""

    def __init__(self, plugin_arm: Arm, arm: Arm, watch: PluginWatch) -> None:
        self.plugin_arm, self.arm, self.watch = plugin_arm, arm, watch

    def move(self, q: np.ndarray) -> None:
        """`Arm.move` through the plug-in's wrapper (the arm's lock-ups pass through)."""
        if self.watch.fault is not None:
            return self.arm.move(q)
        self.watch.call("sensing's arm.move", self.plugin_arm.move, q)

    def joints(self) -> np.ndarray:
        """`Arm.joints` through the plug-in's wrapper, checked (5,) finite [rad]."""
        if self.watch.fault is not None:
            return self.arm.joints()
        q = self.watch.call("sensing's arm.joints", self.plugin_arm.joints)
        return _Checks(self.watch).array("sensing's arm.joints", q, (5,), "joint angles (5,) [rad]")

    def reset(self) -> None:
        """`Arm.reset` through the plug-in's wrapper."""
        if self.watch.fault is not None:
            return self.arm.reset()
        self.watch.call("sensing's arm.reset", self.plugin_arm.reset)
