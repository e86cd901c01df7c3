"""`PluginWatch`: runs a plug-in's calls under a time limit and a memory budget, and stops one
that sleeps or loops when the user presses Ctrl-C.

    watch = PluginWatch("examples/x.py:make", PluginLimits(step_timeout_s=5.0))
    force = watch.call("stepper.step", stepper.step, tracer, f)   # plug-in code
    ...inside it, the tracer's moves run as watch.forcetrace(io.move_xy, p)

A call alternates between the plug-in's own code and forcetrace's code it calls back (the
tracer's moves and reads, which take the arm's time). Only the plug-in's own time counts
against ``step_timeout_s``, so a slow serial arm never trips it, and only the plug-in's own code
is interrupted: a move in progress always finishes (and is watched) before the stop.

Mechanisms (chosen for what each can stop):

- Time, in the main thread: ``SIGALRM`` from ``setitimer``, whose handler raises into the
  plug-in's code. A signal interrupts ``time.sleep`` and blocking reads as well as Python loops.
  In another thread (a Dask worker's) a timer thread raises the same exception there with
  ``PyThreadState_SetAsyncExc``: that stops Python loops, but a blocking call (``time.sleep``)
  only when it returns (the call still counts as over its time then).
- Ctrl-C (SIGINT, SIGTERM, SIGHUP), main thread: while a plug-in call runs, the command's own
  handler (`forcetrace.terminal.interrupts`) is called first, then the plug-in's code is interrupted at
  once, so a plug-in that sleeps or loops is stopped within milliseconds.
- Memory: the address-space limit (``RLIMIT_AS``) is set to what the process uses now plus
  ``memory_bytes`` for the length of a plug-in call (its callbacks' small allocations fit in
  it), and restored when it returns. An allocation past it fails at once (numpy's ``MemoryError``) before a page is touched,
  so a plug-in asking for 7.45 GiB never reaches the machine's memory: a ``tracemalloc``
  budget would only see the allocation after it happened, and slows every allocation while it
  traces. Linux only (``/proc/self/statm``); elsewhere memory is not limited (`memory_limited`).

The exception raised into the plug-in (`Interrupted`) derives from BaseException, so an
``except Exception`` in the plug-in does not swallow it; a plug-in that swallows it anyway is
interrupted again every `REPEAT_S` and its call fails when it returns.
"""

from __future__ import annotations

import _signal
import ctypes
import math
import os
import resource
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from forcetrace.contour import TraceStatus
from forcetrace.errors import ForcetraceError, PluginFailed, UsageError
from forcetrace.plugin import DEFAULT_STEP_TIMEOUT_S
from forcetrace.terminal.interrupts import SIGNALS
from forcetrace.tracing.result import TraceStopped

T = TypeVar("T")

DEFAULT_CALL_MEMORY_BYTES = 1 << 30
"""Default address space one call of a plug-in may add, 1 GiB [bytes]."""

REPEAT_S = 0.05
"""Interval at which a plug-in that swallowed the stop is interrupted again [s]."""


@dataclass(frozen=True)
class PluginLimits:
    """What one call of a plug-in may take.

    Attributes:
        step_timeout_s: The plug-in's own wall time per strategy call [s] (the arm's moves and
            reads it asks for are not counted).
        memory_bytes: Address space one call may add [bytes] (Linux).
    """

    step_timeout_s: float = DEFAULT_STEP_TIMEOUT_S
    memory_bytes: int = DEFAULT_CALL_MEMORY_BYTES

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_timeout_s) and 0 < self.step_timeout_s <= 3600):
            raise UsageError(f"--step-timeout {self.step_timeout_s!r}: valid: a number of seconds "
                             "above 0 and at most 3600")
        if not 0 < self.memory_bytes <= 1 << 50:
            raise UsageError(f"plug-in memory budget {self.memory_bytes!r}: valid: 1 byte to 1 PiB")


class Interrupted(BaseException):
    """Raised into a plug-in's own code to stop it (time up, Ctrl-C); never leaves the watch."""


def memory_limited() -> bool:
    """Whether `PluginWatch` can cap a call's memory here (Linux's ``/proc/self/statm``)."""
    return os.path.exists("/proc/self/statm")


class PluginWatch:
    """The limits of one plug-in's calls during one trace (see module doc).

    Args:
        plugin: The plug-in's spec, named in every message.
        limits: Its time and memory per call.

    Attributes:
        fault: Why the plug-in is out (`PluginFailed`, or `TraceStopped` for a Ctrl-C during its
            code), or None. Once set, every further call raises it.
    """

    def __init__(self, plugin: str, limits: PluginLimits) -> None:
        self.plugin, self.limits = plugin, limits
        self.fault: ForcetraceError | None = None
        self._modes: list[bool] = []  # True: the plug-in's code, False: forcetrace's; innermost last
        self._what = ""
        self._own_s = 0.0  # the plug-in's own time in this call so far, up to `_since`
        self._since = 0.0
        self._passing: list[BaseException] = []
        self._signalled = False
        self._clock: _Alarm | None = None
        self._previous: dict[int, Any] = {}
        self._memory = _MemoryCap(limits.memory_bytes)

    # -- the two kinds of code --------------------------------------------------------------

    def call(self, what: str, fn: Callable[..., T], *args: Any,
             passes: tuple[type[BaseException], ...] = ()) -> T:
        """``fn(*args)``: the plug-in's `what` (``"stepper.step"``) under the limits.

        Args:
            what: The strategy call, for messages.
            fn, args: The plug-in's callable and its arguments.
            passes: Exceptions the protocol lets this call raise (``Unreachable`` for
                ``kinematics.command``).

        Raises:
            PluginFailed: it raised (any exception, BaseException included, except the user's
                own interrupt and what forcetrace's code raised through it), took too long or
                too much memory, or failed before.
            TraceStopped: the user stopped the trace while it ran (aborted).
        """
        if self.fault is not None:
            raise self.fault
        try:
            return self._call(what, fn, args, passes)
        except Interrupted:  # raised into the plug-in, or just as its call ended
            raise self._out() from None

    def _call(self, what: str, fn: Callable[..., T], args: tuple[Any, ...],
              passes: tuple[type[BaseException], ...]) -> T:
        outermost = not self._modes
        if outermost:
            self._begin(what)
        self._enter(True)
        try:
            value = fn(*args)
            swallowed = next((e for e in self._passing if isinstance(e, TraceStopped)), None)
        except Interrupted:
            raise
        except BaseException as error:
            if self.fault is not None:
                raise self.fault from None
            if any(error is passing for passing in self._passing) or isinstance(error, passes):
                raise
            if isinstance(error, KeyboardInterrupt) and self._signalled:
                raise  # the user's own interrupt
            raise self.failed(what, _what_it_raised(error, self.limits)) from error
        finally:
            self._leave()
            if outermost:
                self._end()
        if self.fault is not None:
            raise self.fault
        if outermost and swallowed is not None:
            raise self.failed(what, f"caught forcetrace's stop ({swallowed}) and carried on")
        return value

    def forcetrace(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)``: forcetrace's code called back by the plug-in (a move, a read), outside
        the plug-in's time and memory limits; what it raises is let through the plug-in.

        Raises:
            PluginFailed, TraceStopped: the plug-in is out (`fault`): nothing more moves for it.
        """
        if self.fault is not None:
            raise self.fault
        self._enter(False)
        try:
            return fn(*args)
        except BaseException as error:
            self._passing.append(error)
            raise
        finally:
            self._leave()

    def failed(self, what: str, did: str) -> PluginFailed:
        """Mark the plug-in out: `fault` = PluginFailed("plug-in X: its <what> <did>")."""
        if self.fault is None:
            self.fault = PluginFailed(f"plug-in {self.plugin}: its {what} {did}",
                                      plugin=self.plugin, where=what)
        return self.fault if isinstance(self.fault, PluginFailed) else PluginFailed(
            str(self.fault), plugin=self.plugin, where=what)

    def _out(self) -> ForcetraceError:
        return self.fault if self.fault is not None else self.failed(self._what, "was interrupted")

    # -- modes ------------------------------------------------------------------------------

    def _enter(self, plugin: bool) -> None:
        changed = not self._modes or self._modes[-1] != plugin
        self._modes.append(plugin)
        if changed:
            self._switch(plugin)

    def _leave(self) -> None:
        mode = self._modes.pop()
        if not self._modes:
            if mode:
                self._pause()
        elif self._modes[-1] != mode:
            self._switch(self._modes[-1])

    def _switch(self, plugin: bool) -> None:
        if plugin:
            self._resume()
        else:
            self._pause()

    def _resume(self) -> None:
        """Into the plug-in's code: its own time runs."""
        self._since = time.perf_counter()

    def _pause(self) -> None:
        """Out of the plug-in's code: its own time stops."""
        self._own_s += time.perf_counter() - self._since

    # -- a call's start and end -------------------------------------------------------------

    def _begin(self, what: str) -> None:
        self._what, self._own_s, self._passing, self._signalled = what, 0.0, [], False
        main = threading.current_thread() is threading.main_thread()
        self._clock = _SignalAlarm(self._alarm) if main and _SignalAlarm.free() else _ThreadAlarm(self._alarm)
        self._clock.arm(self.limits.step_timeout_s)
        if main:
            self._previous = {n: _signal.signal(n, self._on_signal) for n in SIGNALS}
        self._memory.cap()

    def _end(self) -> None:
        self._memory.release()
        for number, handler in self._previous.items():
            _signal.signal(number, handler)
        self._previous = {}
        if self._clock is not None:
            self._clock.close()
        self._clock = None
        self._passing = []

    def _alarm(self) -> float | None:
        """The alarm went off: None to raise into the plug-in now (its own time is up, or a stop
        is pending, and its code is running), else the seconds until it should go off again."""
        running = bool(self._modes) and self._modes[-1]
        own_s = self._own_s + (time.perf_counter() - self._since if running else 0.0)
        if self.fault is None and own_s >= self.limits.step_timeout_s:
            self.failed(self._what, f"spent more than {self.limits.step_timeout_s:g} s of its own "
                        "time (--step-timeout; the arm's moves not counted)")
        if self.fault is not None:
            return None if running else REPEAT_S
        return max(self.limits.step_timeout_s - own_s, 1e-3)

    def _on_signal(self, number: int, frame: Any) -> None:
        """SIGINT/TERM/HUP during a plug-in call: the command's handler first, then stop the
        plug-in's code (at once if it is running, else when the move it asked for is done)."""
        self._signalled = True
        previous = self._previous.get(number)
        if callable(previous):
            previous(number, frame)  # e.g. `forcetrace.terminal.interrupts`: sets the stop flag
        elif previous == signal.SIG_IGN:
            return
        elif previous == signal.SIG_DFL:
            signal.signal(number, signal.SIG_DFL)
            os.kill(os.getpid(), number)
            return
        if self.fault is None:
            self.fault = TraceStopped(TraceStatus.ABORTED, f"aborted by the user "
                                      f"({signal.Signals(number).name}) while the plug-in "
                                      f"{self.plugin} was in its {self._what}")
        if self._modes and self._modes[-1]:
            raise Interrupted


def _what_it_raised(error: BaseException, limits: PluginLimits) -> str:
    text = " ".join(str(error).split())[:200]
    if isinstance(error, MemoryError):
        return (f"asked for more than its {limits.memory_bytes / 2**30:g} GiB of memory per call "
                f"(MemoryError{': ' + text if text else ''})")
    return f"raised {type(error).__name__}{': ' + text if text else ''}"


class _Alarm:
    """Calls `expired` when due (in the watched thread for the signal, from a timer thread
    otherwise): None raises `Interrupted` in the watched thread (and rings again every
    REPEAT_S), a number is the seconds until it is due again."""

    def __init__(self, expired: Callable[[], float | None]) -> None:
        self.expired = expired

    def arm(self, seconds: float) -> None:
        """Due after `seconds` [s]."""

    def close(self) -> None:
        """Done with (never rings again)."""


class _SignalAlarm(_Alarm):
    """SIGALRM from the real-time interval timer (main thread): interrupts sleeps as well."""

    def __init__(self, expired: Callable[[], float | None]) -> None:
        super().__init__(expired)
        self._previous = _signal.signal(signal.SIGALRM, self._ring)

    @staticmethod
    def free() -> bool:
        """Whether no one else's timer is running (pytest-timeout's, a user's)."""
        return signal.getitimer(signal.ITIMER_REAL)[0] == 0.0

    def _ring(self, number: int, frame: Any) -> None:
        again = self.expired()
        signal.setitimer(signal.ITIMER_REAL, REPEAT_S if again is None else again)
        if again is None:
            raise Interrupted

    def arm(self, seconds: float) -> None:
        signal.setitimer(signal.ITIMER_REAL, seconds)

    def close(self) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        _signal.signal(signal.SIGALRM, self._previous)


class _ThreadAlarm(_Alarm):
    """A timer thread raising `Interrupted` into the watched thread (any thread)."""

    def __init__(self, expired: Callable[[], float | None]) -> None:
        super().__init__(expired)
        self._target = threading.get_ident()
        self._due: float | None = None
        self._closed = False
        self._wake = threading.Condition()
        self._thread = threading.Thread(target=self._watch, name="forcetrace-plugin-watch", daemon=True)
        self._thread.start()

    def arm(self, seconds: float) -> None:
        with self._wake:
            self._due = time.monotonic() + seconds
            self._wake.notify()

    def close(self) -> None:
        with self._wake:
            self._closed, self._due = True, None
            self._wake.notify()
        self._thread.join()
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._target), None)  # none pending

    def _watch(self) -> None:
        with self._wake:
            while not self._closed:
                now = time.monotonic()
                if self._due is None or now < self._due:
                    self._wake.wait(None if self._due is None else self._due - now)
                    continue
                again = self.expired()
                self._due = now + (REPEAT_S if again is None else again)
                if again is None:
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._target),
                                                               ctypes.py_object(Interrupted))


class _MemoryCap:
    """RLIMIT_AS at the address space in use plus a budget, while set (Linux)."""

    def __init__(self, budget_bytes: int) -> None:
        self.budget = budget_bytes
        self._saved: tuple[int, int] | None = None
        self.enabled = memory_limited()

    def cap(self) -> None:
        if not self.enabled or self._saved is not None:
            return
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = _address_space_bytes() + self.budget
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        if soft != resource.RLIM_INFINITY and soft <= limit:
            return  # already tighter than the budget
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        self._saved = (soft, hard)

    def release(self) -> None:
        if self._saved is not None:
            resource.setrlimit(resource.RLIMIT_AS, self._saved)
            self._saved = None


_STATM: list[int] = []  # [pid, fd] of this process's /proc/self/statm, opened once


def _address_space_bytes() -> int:
    """The process's virtual memory size [bytes] (``/proc/self/statm``'s first field), read
    through a descriptor kept open (per process: a fork opens its own)."""
    if not _STATM or _STATM[0] != os.getpid():
        _STATM[:] = [os.getpid(), os.open("/proc/self/statm", os.O_RDONLY | os.O_CLOEXEC)]
    pages = int(os.pread(_STATM[1], 128, 0).split()[0])
    return pages * resource.getpagesize()
