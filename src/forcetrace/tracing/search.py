"""Finding the object: a search of the force table when the operator gives no start.

It sees only the `Arm`, `ForceSensor` and `Clock` interfaces and the table's place (the force
table origin, a fixture of the workstation), never an outline.

The pattern (`SearchPattern`): straight lanes along the base x axis at the tracing height,
spanning the table area |x - x0|, |y - y0| <= half_width_m round the table origin (x0, y0) plus
the probe radius and a clearance on each end. Lanes are lane_spacing_m (10 mm) apart, tried from
the table's centre line outwards (y0, y0 + 10 mm, y0 - 10 mm, y0 + 20 mm, ...), alternately away
from and towards the robot, so that the moves from one lane to the next run beyond the table
area, clear of any object. Along a lane the probe advances by the paper's approach step
(0.6 mm) and reads the force after each step; the first |F_xy| > F_contact_min (5 oz, eq 70)
is the object. Lanes 10 mm apart with a 3 mm ball hit every part at least 5 mm across
(`forcetrace.shapes.MIN_EXTENT_M`): 10 mm <= 5 mm + 2 x 3 mm.

Every set point and reading goes through the motion channel (`forcetrace.channel`). Forces are
read through the fault monitor (`forcetrace.safety.ForceMonitor`: dropouts
retried, spikes re-read, a stuck sensor re-initialised, line noise counted), and a controller
that locks up with the probe in free air or at rest on the part is reset and sent the set
point again; the faults it survived are counted (`SearchResult.faults`). A lock-up with the
force risen (a jam) ends the search, parked.

On contact the probe backs off along -F and lifts to SAFE's height (`forcetrace.arm.parking`); the trace then starts a
whole number of approach steps (about `start_back_m`) back along the lane from the contact,
approaching along the lane, so its steps land where the search's did, and the paper's
algorithm takes over. A touch whose force is more than 60 degrees off the lane grazed the
part's side: the approach then heads for the touched surface point (`_approach_direction`).
With no contact in any lane the arm goes to SAFE and the search says "no object found on the
force table".
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, forward, inverse
from forcetrace.arm.parking import lift_path, park_path, touching
from forcetrace.arm.paths import joint_path, line_path
from forcetrace.channel import MotionChannel
from forcetrace.errors import ControllerLocked, ForcetraceError
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.tracing.approach import Approach
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.units import newtons_to_ozf

NOTHING_FOUND = "no object found on the force table"
"""The search's message when no lane touched anything."""


@dataclass(frozen=True)
class SearchPattern:
    """The lanes of the table search.

    Attributes:
        half_width_m: Half side of the square table area searched round the table origin [m]
            (objects lie within it: `forcetrace.shapes.WORKSPACE_HALF_M`).
        lane_spacing_m: Distance between neighbouring lanes [m].
        clearance_m: Lanes begin and end this far beyond the area plus the probe radius [m].
        start_back_m: The trace's start lies about this far back along the lane from the contact
            [m], rounded to a whole number of approach steps (4.8 mm with the paper's 0.6 mm).
    """

    half_width_m: float = 0.08
    lane_spacing_m: float = 0.010
    clearance_m: float = 0.004
    start_back_m: float = 0.005

    def lane_offsets_m(self) -> np.ndarray:
        """Lane offsets in y from the table origin [m], centre line first, then outwards."""
        k = int(np.floor(self.half_width_m / self.lane_spacing_m + 1e-9))
        order = [0] + [sign * i for i in range(1, k + 1) for sign in (1, -1)]
        return np.array(order, dtype=float) * self.lane_spacing_m


DEFAULT_PATTERN = SearchPattern()


@dataclass
class SearchResult:
    """What the search found.

    Attributes:
        approach: Where the trace should start (base frame), or None if nothing was found.
        contact_xy_m: Probe centre at the first contact, (2,) [m] base frame, or None.
        lanes: Lanes swept (the last one possibly in part).
        moves: Set points sent.
        sim_time_s: Workstation time the search took [s].
        max_force_n: Largest |F_xy| read [N].
        message: One line: where the object was touched, or why nothing was found.
        aborted: The user stopped the search, or a fault ended it (the arm was parked).
        faults: Faults the search detected and survived, by kind (lockup, dropout, spike,
            stuck, serial-noise).
    """

    approach: Approach | None
    contact_xy_m: np.ndarray | None
    lanes: int
    moves: int
    sim_time_s: float
    max_force_n: float
    message: str
    aborted: bool = False
    faults: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (lengths [m], time [s])."""
        return {"found": self.approach is not None, "lanes": self.lanes, "moves": self.moves,
                "sim_time_s": self.sim_time_s, "message": self.message,
                "contact_xy_m": None if self.contact_xy_m is None else [float(v) for v in self.contact_xy_m],
                "start_xy_m": None if self.approach is None else [float(v) for v in self.approach.start_xy_m],
                "toward": None if self.approach is None else [float(v) for v in self.approach.direction_xy],
                "faults_detected": dict(self.faults)}


class _Stopped(Exception):
    """The user asked to stop the search."""


class _Search:
    """One search: holds the arm, sensor, the count of moves and the last force."""

    def __init__(self, arm: Arm, sensor: ForceSensor, config: TraceConfig, geometry: ArmGeometry,
                 should_abort: Callable[[], bool]) -> None:
        self.arm, self.sensor, self.config, self.geometry = arm, sensor, config, geometry
        self.channel = MotionChannel(arm, sensor, geometry=geometry)
        self.should_abort = should_abort
        self.moves = 0
        self.max_force_n = 0.0
        self.f_last = np.zeros(3)
        self.p_xy: np.ndarray | None = None
        self.faults: Counter[str] = Counter()
        self.monitor = ForceMonitor.for_config(config, on_fault=lambda kind, detail: self.faults.update([kind]))

    def move_to(self, p_base_m: np.ndarray) -> None:
        """Send the set point for the probe centre p (3,) [m] (`send`)."""
        self.send(inverse(p_base_m, self.geometry))
        self.p_xy = np.asarray(p_base_m, dtype=float)[:2]

    def send(self, q_rad: np.ndarray) -> None:
        """Send joint set points q (5,) [rad], unless the user asked to stop (raises _Stopped);
        after a plain lock-up, reset and send them once more (`_unlock`)."""
        if self.should_abort():
            raise _Stopped
        locked = self.channel.send_retrying(q_rad, retries=1, on_lockup=lambda error: self._unlock())
        if locked is not None:
            raise locked  # locked again: the search ends (parked)
        self.moves += 1

    def _unlock(self) -> None:
        """Reset a locked controller; a jam (`MotionChannel.unlock`, as the tracer judges it)
        is raised again, anything else counted as a lock-up fault."""
        jam, f = self.channel.unlock(self.f_last, config=self.config, monitor=self.monitor)
        f_now = 0.0 if f is None else float(np.linalg.norm(f))
        if f is not None:
            self.f_last = f
            self.max_force_n = max(self.max_force_n, f_now)
        if jam:
            raise ControllerLocked(f"the controller locked up with the probe pressed at "
                                   f"{float(newtons_to_ozf(f_now)):.1f} oz (a jam)")
        self.faults["lockup"] += 1

    def force_xy(self) -> np.ndarray:
        """|F_xy| check: the reading's force in the base frame, (3,) [N], through the fault
        monitor (taken where the last set point put the probe)."""
        f = self.channel.to_base(self.channel.read_monitored(self.monitor, position_m=self.p_xy))
        self.f_last = f
        self.max_force_n = max(self.max_force_n, float(np.linalg.norm(f)))
        return f

    def to_safe(self) -> None:
        """From where the arm is: up to SAFE's height, then joint steps to SAFE."""
        safe = np.asarray(self.config.safe_p_base_m, dtype=float)
        for p in lift_path(forward(self.channel.joints(), self.geometry), lift_z_m=float(safe[2])):
            self.move_to(p)
        for q in joint_path(self.channel.joints(), inverse(safe, self.geometry)):
            self.send(q)

    def descend(self, xy: np.ndarray) -> None:
        """From SAFE: over to above xy, straight down to the tracing height."""
        safe = np.asarray(self.config.safe_p_base_m, dtype=float)
        above = np.array([xy[0], xy[1], safe[2]])
        down = np.array([xy[0], xy[1], self.config.z_m])
        for p in np.vstack([line_path(safe, above), line_path(above, down)]):
            self.move_to(p)

    def sweep(self, lane_from: np.ndarray, lane_to: np.ndarray) -> np.ndarray | None:
        """Step from lane_from to lane_to (2,) [m] at the tracing height; the contact point or None."""
        z = self.config.z_m
        length = float(np.linalg.norm(lane_to - lane_from))
        unit = (lane_to - lane_from) / length
        for s in np.arange(self.config.approach_step_m, length + 1e-12, self.config.approach_step_m):
            p = lane_from + s * unit
            self.move_to(np.array([p[0], p[1], z]))
            if np.hypot(*self.force_xy()[:2]) > self.config.f_contact_min_n:  # eq 70
                return p
        return None

    def traverse(self, xy_from: np.ndarray, xy_to: np.ndarray) -> None:
        """Straight move at tracing height beyond the table area (between lanes)."""
        z = self.config.z_m
        for p in line_path(np.array([*xy_from, z]), np.array([*xy_to, z])):
            self.move_to(p)

    def back_off_and_lift(self) -> None:
        """Back off the object along the last force (if it says the probe touches) by
        `forcetrace.arm.parking.BACK_OFF_M` and lift to SAFE's height (`forcetrace.arm.parking.park_path`)."""
        here = forward(self.channel.joints(), self.geometry)
        f_base = self.f_last if touching(self.f_last, self.config.f_contact_min_n) else None
        for point in park_path(here, f_base, lift_z_m=float(self.config.safe_p_base_m[2])):
            self.move_to(point)


def lanes(table_origin_m: Any, probe_radius_m: float,
          pattern: SearchPattern = DEFAULT_PATTERN) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The lanes in order: (start, end) points (2,) [m] in the base frame, at tracing height.

    Lane i runs along +x for even i and along -x for odd i, so each lane starts where the
    previous one ended, in x, beyond the table area.
    """
    x0, y0 = (float(v) for v in np.asarray(table_origin_m, dtype=float).reshape(-1)[:2])
    reach = pattern.half_width_m + probe_radius_m + pattern.clearance_m
    near, far = x0 - reach, x0 + reach
    for i, dy in enumerate(pattern.lane_offsets_m()):
        a, b = (near, far) if i % 2 == 0 else (far, near)
        yield np.array([a, y0 + dy]), np.array([b, y0 + dy])


def search_table(arm: Arm, sensor: ForceSensor, clock: Clock, *, table_origin_m: Any,
                 probe_radius_m: float, config: TraceConfig = PAPER_CONFIG,
                 geometry: ArmGeometry, pattern: SearchPattern = DEFAULT_PATTERN,
                 should_abort: Callable[[], bool] | None = None) -> SearchResult:
    """Sweep the force table for the object (see the module doc); the arm ends off the object.

    Args:
        arm: The arm (behind the safety envelope: `forcetrace.tracing.runner.search_start`).
        sensor: The force table's sensor (initialised and biased here, at SAFE).
        clock: Workstation time.
        table_origin_m: Force-table origin, (2,) or (3,), [m] in the base frame.
        probe_radius_m: Probe ball radius [m].
        config: Tracing height, approach step, contact threshold, SAFE (the paper's).
        geometry: Nominal geometry.
        pattern: The lanes.
        should_abort: Polled before each set point; True ends the search at SAFE, aborted.

    Returns:
        The approach (found: lifted to SAFE's height beside the object) or None (at SAFE).
    """
    search = _Search(arm, sensor, config, geometry, should_abort or (lambda: False))
    t0 = clock.now()
    count = 0
    try:
        search.to_safe()
        sensor.initialise()
        sensor.bias()
        previous_end: np.ndarray | None = None
        for count, (start, end) in enumerate(lanes(table_origin_m, probe_radius_m, pattern), 1):
            if previous_end is None:
                search.descend(start)
            else:
                search.traverse(previous_end, start)
            contact = search.sweep(start, end)
            if contact is not None:
                f_touch = search.f_last
                search.back_off_and_lift()
                unit = (end - start) / np.linalg.norm(end - start)
                start_xy = contact - _back_m(pattern, config) * unit
                approach = Approach(start_xy_m=start_xy, known_clear=True,
                                    direction_xy=_approach_direction(start_xy, contact, unit, f_touch,
                                                                     probe_radius_m))
                return SearchResult(approach, contact, count, search.moves, clock.now() - t0,
                                    search.max_force_n, f"object touched at ({1e3 * contact[0]:.1f}, "
                                    f"{1e3 * contact[1]:.1f}) mm in lane {count}", faults=dict(search.faults))
            previous_end = end
        search.to_safe()
        return SearchResult(None, None, count, search.moves, clock.now() - t0, search.max_force_n,
                            NOTHING_FOUND, faults=dict(search.faults))
    except BaseException as error:  # SystemExit, KeyboardInterrupt, a defect: parked, then raised
        if not isinstance(error, (_Stopped, ForcetraceError)):
            _park(search)
            raise
        reason = "search aborted by the user" if isinstance(error, _Stopped) else f"search stopped: {error}"
        where = "the arm is at SAFE" if _park(search) else "the arm was reset where it stopped"
        return SearchResult(None, None, count, search.moves, clock.now() - t0, search.max_force_n,
                            f"{reason}; {where}", aborted=True, faults=dict(search.faults))


GRAZING_COS = float(np.cos(np.radians(60.0)))
"""A touch whose force is more than 60 degrees off the lane grazed the part's side: a ball
whose centre passes within r - 0.4 mm of a corner meets it at arcsin((r - 0.4 mm) / r) = 60
degrees or more (r = 3 mm), a smooth side's extreme at nearly 90; a face that crosses the lane is
met at its own angle (55.8 degrees on the sweep's reference star)."""


def _approach_direction(start_xy_m: np.ndarray, contact_xy_m: np.ndarray, lane_unit: np.ndarray,
                        f_touch_n: np.ndarray | None, probe_radius_m: float) -> np.ndarray:
    """The trace's approach direction (2,) from its start on the lane.

    Along the lane when the search met the part head-on (the trace's steps then land where the
    search's did). A touch whose force (of the probe on the part, base frame, (3,) [N]) is more
    than 60 degrees off the lane grazed the part's side, a fraction of a millimetre deep on the
    paper profile (the ball 3 mm from the lane's line met a part whose edge was 2.9 mm from it):
    a second pass along the same line can miss it by the arm's play. The approach then heads
    for the touched surface point, the ball's centre plus its radius along the force.
    """
    if f_touch_n is None:
        return lane_unit
    f_xy = np.asarray(f_touch_n, dtype=float)[:2]
    magnitude = float(np.hypot(*f_xy))
    if magnitude == 0.0 or float(f_xy @ lane_unit) >= GRAZING_COS * magnitude:
        return lane_unit
    toward = contact_xy_m + probe_radius_m * f_xy / magnitude - start_xy_m
    return toward / float(np.hypot(*toward))


def _back_m(pattern: SearchPattern, config: TraceConfig) -> float:
    """How far back along the lane the trace starts [m]: start_back_m rounded to a whole number
    of approach steps, so the trace's approach steps land where the search's did and its first
    touch repeats the search's (a start between them can meet the part mid-step and overshoot
    the force watchdog)."""
    steps = max(1, round(pattern.start_back_m / config.approach_step_m))
    return steps * config.approach_step_m


def _park(search: _Search) -> bool:
    """Reset, read the force, back off along it, lift and go to SAFE (True); if a move fails,
    reset where it is (False).

    These set points are the stop itself: the abort poll is no longer asked."""
    search.should_abort = lambda: False
    try:
        search.channel.reset()
        search.force_xy()  # the force now (after a jam: the wall the probe is pressed against)
        search.back_off_and_lift()
        search.to_safe()
        return True
    except ForcetraceError:
        try:
            search.channel.reset()
        except ForcetraceError:
            pass
        return False
