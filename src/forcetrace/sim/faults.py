"""Fault injection for the simulated workstation and the emulator's serial lines.

Wrappers around ``ws.arm`` and ``ws.sensor`` that misbehave at moments drawn from an explicit
random generator, and count what they injected (`FaultLog`):

    * dropout: a read raises SerialTimeout (a frame missing), once or twice running;
    * spike: one reading carries an extra 30 ozf in a random horizontal direction;
    * stuck: from one reading on, the sensor repeats that reading exactly until re-initialised;
    * lockup: the controller stops answering: a move raises ControllerLocked (nothing moves)
      and so does everything but `reset`, until reset;
    * slip: the force table with the object is bumped 1 mm in a random horizontal direction
      (MuJoCo ``model.body_pos`` + ``mj_forward``), between two readings;
    * serial-noise: the force controller's frames on the serial line get garbage bytes in
      front (the driver drops them and resynchronises) or a flipped bit (bad CRC: dropped,
      requested again); see `NoisyForceControllerServer` and `emulated`.

Episodes happen at reading / move counts drawn uniformly from windows that start after the
first contact of a typical trace, so every fault hits a trace in contact.
"""

from __future__ import annotations

import contextlib
import threading
from collections import Counter
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass

import numpy as np

from forcetrace.errors import ControllerLocked, SerialTimeout, UsageError
from forcetrace.hardware.interfaces import Arm, ForceReading, ForceSensor
from forcetrace.hardware.workstation import Scene, Workstation
from forcetrace.units import ozf_to_newtons

FAULT_KINDS = ("dropout", "spike", "stuck", "lockup", "slip", "serial-noise")
"""The faults `--faults` can name."""


def parse_faults(text: str) -> tuple[str, ...]:
    """The fault kinds of a comma-separated list such as "dropout,spike" (order kept, no repeats).

    Raises:
        UsageError: an empty list or an unknown name (the message lists the valid ones).
    """
    names = [name.strip() for name in text.split(",")]
    if not any(names) or not all(names):
        raise UsageError(f"--faults {text!r}: give a comma-separated list of {', '.join(FAULT_KINDS)}")
    unknown = [name for name in names if name not in FAULT_KINDS]
    if unknown:
        raise UsageError(f"--faults: unknown fault {unknown[0]!r}; valid: {', '.join(FAULT_KINDS)}")
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class FaultPlan:
    """How many episodes of each fault, and in which window of readings / moves.

    Attributes:
        dropouts: Dropout episodes (each one or two missing frames; the log counts frames).
        spikes: Single-reading spikes.
        spike_ozf: Size of a spike [ozf].
        stuck: Stuck-sensor episodes.
        lockups: Controller lock-ups.
        slips: Bumps of the object.
        slip_m: Size of a bump [m].
        window: First and last reading (or move) count at which an episode may start.
        garbage_rate: Fraction of frames on the serial line preceded by garbage bytes.
        flip_rate: Fraction of frames on the serial line with one bit flipped.
    """

    dropouts: int = 4
    spikes: int = 4
    spike_ozf: float = 30.0
    stuck: int = 1
    lockups: int = 2
    slips: int = 1
    slip_m: float = 0.001
    window: tuple[int, int] = (120, 420)
    garbage_rate: float = 0.05
    flip_rate: float = 0.01


DEFAULT_PLAN = FaultPlan()


class FaultLog(Counter):
    """Faults injected, by kind (a Counter)."""


def _episodes(rng: np.random.Generator, count: int, window: tuple[int, int]) -> set[int]:
    """`count` distinct start indices in the window (fewer if it is too small)."""
    low, high = window
    count = min(count, high - low)
    return set(int(i) for i in rng.choice(np.arange(low, high), size=count, replace=False))


class FaultySensor(ForceSensor):
    """A ForceSensor that drops, spikes and freezes readings of another one.

    Args:
        sensor: The real sensor.
        kinds: Fault kinds to inject (dropout, spike, stuck, slip).
        rng: Chooses the moments, spike directions and bump directions.
        log: Where injected faults are counted.
        plan: Episode counts and sizes.
        bump: Called with a (2,) [m] displacement to bump the object (for slip).
    """

    def __init__(self, sensor: ForceSensor, kinds, rng: np.random.Generator, log: FaultLog, *,
                 plan: FaultPlan = DEFAULT_PLAN, bump=None) -> None:
        self.inner, self.rng, self.log, self.plan, self.bump = sensor, rng, log, plan, bump
        self.R_base_sensor = sensor.R_base_sensor
        count = {"dropout": plan.dropouts, "spike": plan.spikes, "stuck": plan.stuck, "slip": plan.slips}
        self._at = {kind: _episodes(rng, count[kind], plan.window) if kind in kinds else set()
                    for kind in count}
        self._reads = 0
        self._missing = 0
        self._frozen: ForceReading | None = None

    def initialise(self) -> None:
        """Initialise the real sensor; clears a stuck episode."""
        self._frozen = None
        self.inner.initialise()

    def reinitialise(self) -> None:
        """Initialise the real sensor again, keeping its bias; clears a stuck episode."""
        self._frozen = None
        self.inner.reinitialise()

    def bias(self) -> None:
        """Bias the real sensor (never faulted)."""
        self.inner.bias()

    def clear_bias(self) -> None:
        """Clear the real sensor's bias (never faulted)."""
        self.inner.clear_bias()

    def read(self) -> ForceReading:
        """A reading of the real sensor, or a fault due at this read count."""
        self._reads += 1
        n = self._reads
        if n in self._at["slip"]:
            self._slip()
        if self._missing or n in self._at["dropout"]:
            return self._drop(n)
        if self._frozen is not None:
            return self._frozen
        reading = self.inner.read()
        if n in self._at["stuck"]:
            self.log["stuck"] += 1
            self._frozen = reading
        if n in self._at["spike"]:
            self.log["spike"] += 1
            return self._spiked(reading)
        return reading

    def _drop(self, n: int) -> ForceReading:
        if self._missing:
            self._missing -= 1
        else:
            self._missing = int(self.rng.integers(0, 2))  # one or two frames missing
        self.log["dropout"] += 1
        raise SerialTimeout(f"injected dropout: no frame for read {n}")

    def _spiked(self, reading: ForceReading) -> ForceReading:
        angle = self.rng.uniform(0, 2 * np.pi)
        f = float(ozf_to_newtons(self.plan.spike_ozf)) * np.array([np.cos(angle), np.sin(angle), 0.0])
        wrench = np.asarray(reading.wrench, dtype=float).copy()
        wrench[:3] += f
        lsb = 0.01 * float(ozf_to_newtons(1.0))
        counts = np.asarray(reading.counts).astype(np.int64)
        counts[:3] += np.rint(f / lsb).astype(np.int64)
        counts = np.clip(counts, -32768, 32767).astype(np.int16)
        return ForceReading(wrench=wrench, counts=counts, t_s=reading.t_s)

    def _slip(self) -> None:
        if self.bump is None:
            return
        angle = self.rng.uniform(0, 2 * np.pi)
        self.bump(self.plan.slip_m * np.array([np.cos(angle), np.sin(angle)]))
        self.log["slip"] += 1


class FaultyArm(Arm):
    """An Arm whose controller stops answering (lock-up) at chosen move counts.

    Args:
        arm: The real arm.
        rng: Chooses the moments.
        log: Where injected lock-ups are counted.
        plan: Episode count and window.
    """

    def __init__(self, arm: Arm, rng: np.random.Generator, log: FaultLog, *,
                 plan: FaultPlan = DEFAULT_PLAN) -> None:
        self.inner, self.log = arm, log
        self._at = _episodes(rng, plan.lockups, plan.window)
        self._moves = 0
        self.locked = False

    def move(self, q: np.ndarray) -> None:
        """Forward the move, unless locked or a lock-up is due now (then nothing moves)."""
        self._check()
        self._moves += 1
        if self._moves in self._at:
            self.locked = True
            self.log["lockup"] += 1
            self._check()
        self.inner.move(q)

    def joints(self) -> np.ndarray:
        """The real joint sensors, unless locked."""
        self._check()
        return self.inner.joints()

    def reset(self) -> None:
        """Clear an injected lock-up and reset the real controller."""
        self.locked = False
        self.inner.reset()

    def _check(self) -> None:
        if self.locked:
            raise ControllerLocked("injected lock-up: the controller stopped answering; reset() it")


def table_bumper(scene: Scene) -> Callable[[np.ndarray], None]:
    """A function that moves the simulated force table (and object) by d (2,) [m] at once."""
    import mujoco

    def bump(d_xy_m: np.ndarray) -> None:
        table = scene.model.body("force_table").id
        scene.model.body_pos[table, :2] += np.asarray(d_xy_m, dtype=float)
        mujoco.mj_forward(scene.model, scene.data)
    return bump


class FaultyWorkstation:
    """A workstation seen through FaultyArm / FaultySensor; other attributes are the original's.

    Args:
        ws: An open workstation (the simulator for slip).
        kinds: Fault kinds (FAULT_KINDS; serial-noise is the emulator's, see `emulated`).
        rng: The injection's own random generator.
        plan: Episode counts and sizes.
        log: Counter to add to (a new one by default).
    """

    def __init__(self, ws: Workstation, kinds: Collection[str], rng: np.random.Generator, *,
                 plan: FaultPlan = DEFAULT_PLAN, log: FaultLog | None = None) -> None:
        self.inner = ws
        self.log = log if log is not None else FaultLog()
        if "slip" in kinds and ws.scene is None:
            raise UsageError("the slip fault needs the simulated workstation (--robot sim)")
        bump = table_bumper(ws.scene) if "slip" in kinds and ws.scene is not None else None
        self.sensor: ForceSensor = FaultySensor(ws.sensor, kinds, rng, self.log, plan=plan, bump=bump)
        self.arm: Arm = FaultyArm(ws.arm, rng, self.log, plan=plan) if "lockup" in kinds else ws.arm
        self.clock, self.scene = ws.clock, ws.scene
        self.table_origin_m, self.probe_radius_m = ws.table_origin_m, ws.probe_radius_m
        self.nominal_geometry = ws.nominal_geometry


class NoisyForceControllerServer:
    """Mixin-free wrapper: makes a ForceControllerServer corrupt the frames it sends.

    Args:
        server: The ForceControllerServer (not yet serving).
        rng: Chooses which frames and bytes.
        log: Counts injected corruptions under "serial-noise".
        plan: Garbage and bit-flip rates.
    """

    def __init__(self, server, rng: np.random.Generator, log: FaultLog, *,
                 plan: FaultPlan = DEFAULT_PLAN) -> None:
        from forcetrace.hardware.protocol import FRAME_SIZE, FRAME_SYNC

        self.server, self.rng, self.log, self.plan = server, rng, log, plan
        self._frame = (FRAME_SIZE, FRAME_SYNC)
        handle = server._handle
        server._handle = lambda data: [self.corrupt(reply) for reply in handle(data)]

    def corrupt(self, reply: bytes) -> bytes:
        """A frame with garbage in front or one bit flipped, at the plan's rates; else as is."""
        size, sync = self._frame
        if len(reply) != size or not reply.startswith(sync):
            return reply
        draw = self.rng.random()
        if draw < self.plan.flip_rate:
            self.log["serial-noise"] += 1
            data = bytearray(reply)
            data[int(self.rng.integers(2, size))] ^= 1 << int(self.rng.integers(0, 8))
            return bytes(data)
        if draw < self.plan.flip_rate + self.plan.garbage_rate:
            self.log["serial-noise"] += 1
            garbage = self.rng.integers(0, 256, int(self.rng.integers(1, 9)), dtype=np.uint8)
            return garbage.tobytes().replace(sync[:1], b"\x00") + reply
        return reply


@contextlib.contextmanager
def emulated(ws, rng: np.random.Generator, log: FaultLog, *, plan: FaultPlan = DEFAULT_PLAN,
             noisy: bool = True) -> Iterator:
    """The open simulated workstation `ws` behind the serial protocols, on two ptys, with the
    force controller's line corrupted (serial-noise); yields an open HardwareWorkstation.

    The robot controller reports a lock-up at once (lock_mode "report") instead of falling
    silent, so an injected lock-up costs no reply timeout.
    """
    from forcetrace.hardware.hardware_workstation import HardwareWorkstation
    from forcetrace.sim.emulator import ArmControllerServer, ForceControllerServer, PseudoTerminal

    device_lock = threading.Lock()
    arm = ArmControllerServer(ws.arm, ws.nominal_geometry, clock=ws.clock, lock_mode="report",
                              device_lock=device_lock)
    sensor = ForceControllerServer(ws.sensor, device_lock=device_lock)
    if noisy:
        NoisyForceControllerServer(sensor, rng, log, plan=plan)
    with contextlib.ExitStack() as stack:
        arm_pty, sensor_pty = stack.enter_context(PseudoTerminal()), stack.enter_context(PseudoTerminal())
        stack.enter_context(arm.serving(arm_pty.master_fd))
        stack.enter_context(sensor.serving(sensor_pty.master_fd))
        serial_ws = stack.enter_context(HardwareWorkstation(
            _opened_port(arm_pty.port), f"serial:{_opened_port(sensor_pty.port)}", table_origin_m=ws.table_origin_m,
            probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry))
        yield serial_ws


def _opened_port(port: str | None) -> str:
    """The path of an open pseudo-terminal's slave side."""
    if port is None:
        raise UsageError("the emulator's pseudo-terminal is not open")
    return port


@contextlib.contextmanager
def with_faults(ws, kinds, *, seed: int, plan: FaultPlan = DEFAULT_PLAN) -> Iterator[tuple[object, FaultLog]]:
    """The open simulated workstation `ws` with the fault kinds injected; yields (ws, log).

    serial-noise puts the (faulty) workstation behind the emulator's serial lines (`emulated`);
    the driver's and the servers' warnings about each injected fault are silenced (the log
    counts them, the tracer reports what it detected).

    Args:
        ws: An open simulated workstation.
        kinds: Fault kinds from FAULT_KINDS (none: `ws` itself).
        seed: Seeds the injection's own random generator.
        plan: Episode counts and sizes.

    Raises:
        UsageError: `ws` is not the simulator (faults are injected into it).
    """
    log = FaultLog()
    if not kinds:
        yield ws, log
        return
    if ws.scene is None:
        raise UsageError("--faults needs the simulated workstation (--robot sim)")
    rng = np.random.default_rng([int(seed), 0xFA17])
    device_kinds = [kind for kind in kinds if kind != "serial-noise"]
    faulty = FaultyWorkstation(ws, device_kinds, rng, plan=plan, log=log) if device_kinds else ws
    if "serial-noise" not in kinds:
        yield faulty, log
        return
    import logging

    for name in ("forcetrace.hardware.serial_sensor", "forcetrace.sim.emulator"):
        logging.getLogger(name).setLevel(logging.ERROR)
    with emulated(faulty, rng, log, plan=plan) as serial_ws:
        yield serial_ws, log
