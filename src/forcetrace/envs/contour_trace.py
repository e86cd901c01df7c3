"""`ContourTraceEnv`: force-controlled contour tracing as a Gymnasium environment.

One episode is one trace on the simulated workstation (MuJoCo): ``reset`` puts a part on the
force table, finds it (the table search, or the operator's start), goes to SAFE, initialises and
biases the sensor, approaches until first contact (eq 70) and records that point. Each
``step`` is then ONE watched move of the probe in the table plane followed by one force reading,
through the same moves and reads a trace uses (`forcetrace.tracing.io.TraceIO`): the safety
envelope, the force monitor, the watchdog (back off and re-approach, or stop), lock-up and jam
handling. A reading in contact (|F_xy| > F_contact_min) records a point.

Observation: a `Box` of shape (16,), float32, every quantity in the base frame (x in front of
the robot, y to its left, z up from the table; paper, Table 3):

    [0:3]    F       force of the probe on the part [N] (the table sensor's, bias removed)
    [3:6]    T       torque about the sensor's reference point [N m]
    [6:11]   q       joint sensor angles theta1..theta5 [rad] (the paper's equation angles)
    [11:14]  p_cmd   commanded probe-centre position [m]
    [14:16]  dp      the last step actually commanded, (dx, dy) [m]

Action: a `Box` (-1, 1) of shape (2,): the step of the set point in the table plane as a
fraction of ``max_step_m`` (1 mm by default; a longer vector is scaled back to length 1).
With ``discrete=True`` the action is one of the paper's four moves (`PAPER_MOVES`): 0 the
right-angle step dr (eqs 72-73), 1 press along F by one band step (eq 71, below the band),
2 ease back along -F by one band step (above the band), 3 turn towards the last contact force
by bisection and step dr (Figure 10).

Reward: `forcetrace.envs.rewards` (coverage of the true outline, band keeping, force above the
band, lost contact, closing bonus, stop penalty); each term in ``info["reward_terms"]``. The
part's truth feeds only the reward and the ``info`` figures, never the observation.

A reading above the watchdog's limit that the watchdog let pass (a move into the part may reach
its hard limit) is eased at once: the probe backs off along -F and the force is read again, so
no observation shows a force above the limit; the step's reward counts the force it reached.

Episode end: ``terminated`` when the stopping circle closes the contour (Figure 9) or the
watchdog, a jam, the envelope or the workspace stops it; ``truncated`` after ``max_steps``
steps. Either way the arm is backed off along -F and lifted (`Recovery.park`) before the step
returns, so an episode never ends with the probe pressed on the part.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from forcetrace.envs.rewards import TERMS, CoverageReward, StepOutcome
from forcetrace.errors import ForcetraceError, SafetyViolation, SensorFault, Unreachable, UsageError
from forcetrace.evaluation.metrics import Truth
from forcetrace.hardware.interfaces import ForceReading, ForceSensor
from forcetrace.shapes import Shape
from forcetrace.shapes.families import FAMILIES, family_part, random_placement
from forcetrace.shapes.named import load_shape
from forcetrace.shapes.placement import Placement, parse_placement, place
from forcetrace.sim.mujoco_workstation import Workstation
from forcetrace.tracing.approach import Approach, approach_from
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import TraceIO
from forcetrace.tracing.loop import approach, initialise
from forcetrace.tracing.paper import paper_algorithm
from forcetrace.tracing.pipeline import guard_arm
from forcetrace.tracing.recovery import Recovery
from forcetrace.tracing.result import TraceStopped
from forcetrace.tracing.runner import search_start
from forcetrace.tracing.stopping import StoppingCircle
from forcetrace.units import newtons_to_ozf

MAX_STEP_M = 0.001
"""Longest step of the set point an action may ask for [m] (1 mm)."""

DEFAULT_MAX_STEPS = 3000
"""Steps before an episode is truncated."""

PAPER_MOVES = ("step", "press", "ease", "regain")
"""The discrete actions, in index order (see the module doc)."""

FORCE_BOUND_N = 200.0
TORQUE_BOUND_NM = 20.0
POSITION_BOUND_M = 0.6


class _LastWrench(ForceSensor):
    """A sensor seen through a window: every reading passes unchanged and the last one is kept
    (the observation shows the whole wrench; the trace's reads keep only the force)."""

    def __init__(self, inner: ForceSensor) -> None:
        self.inner = inner
        self.R_base_sensor = inner.R_base_sensor
        self.last: ForceReading | None = None

    def initialise(self) -> None:
        self.inner.initialise()

    def reinitialise(self) -> None:
        self.inner.reinitialise()

    def bias(self) -> None:
        self.inner.bias()

    def clear_bias(self) -> None:
        self.inner.clear_bias()

    def read(self) -> ForceReading:
        self.last = self.inner.read()
        return self.last


class ContourTraceEnv(gym.Env):
    """Trace the outline of a part on the force table by touch (see the module doc).

    Args:
        shape: A shape name (`forcetrace.shapes.named_shapes`), a shape file, a `Shape`, or None
            for a random part of a random family (`forcetrace.shapes.families`) on each reset.
        place: Placement of the shape on the table: "DX,DY,DEG" ([m], [m], [deg]) or a
            `Placement`; None leaves a given shape where it is and places random parts at random.
        profile: The simulated workstation's profile ("paper" or "ideal").
        probe: "compliant" or "stiff"; None keeps the profile's.
        algorithm_start: "search" (the table search finds the part, as `forcetrace trace`
            without --start) or an operator start (x, y) [m] in the base frame, approached
            towards the table origin.
        max_steps: Steps before the episode is truncated.
        max_step_m: The step an action of length 1 asks for [m]; at most 1 mm.
        discrete: The paper's four moves as a `Discrete(4)` action instead of a step vector.
        config: The tracing parameters (thresholds, band step, dr): the paper's by default.
        render_mode: None or "rgb_array".
        camera, render_size: Camera name and (width, height) [pixels] for "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, *, shape: str | Shape | None = None, place: str | Placement | None = None,
                 profile: str = "paper", probe: str | None = None,
                 algorithm_start: str | tuple[float, float] = "search",
                 max_steps: int = DEFAULT_MAX_STEPS, max_step_m: float = MAX_STEP_M,
                 discrete: bool = False, config: TraceConfig = PAPER_CONFIG,
                 render_mode: str | None = None, camera: str = "closeup",
                 render_size: tuple[int, int] = (320, 240)) -> None:
        if not (0.0 < max_step_m <= MAX_STEP_M):
            raise UsageError(f"max_step_m must be in (0, {MAX_STEP_M}] m, got {max_step_m!r}")
        if int(max_steps) < 1:
            raise UsageError(f"max_steps must be at least 1, got {max_steps!r}")
        if render_mode not in (None, "rgb_array"):
            raise UsageError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not (algorithm_start == "search" or _is_point(algorithm_start)):
            raise UsageError("algorithm_start must be 'search' or a start point (x, y) in [m], "
                             f"got {algorithm_start!r}")
        self.shape, self.place = shape, place
        self.profile, self.probe = profile, probe
        self.algorithm_start = algorithm_start
        self.max_steps, self.max_step_m = int(max_steps), float(max_step_m)
        self.discrete, self.config = bool(discrete), config
        self.render_mode, self.camera, self.render_size = render_mode, camera, render_size
        self.action_space = spaces.Discrete(len(PAPER_MOVES)) if self.discrete else \
            spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = _observation_space()
        self._ws: Workstation | None = None
        self._part_used: Shape | None = None
        self._episode: _Episode | None = None

    # -- gymnasium API ----------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: a part on the table, found and touched (first point recorded).

        Args:
            seed: Seeds the part (when random), its placement, the arm's parametric errors and
                the sensor noise: the same seed and actions give the same observations.
            options: ``{"shape": ..., "place": ...}`` override the constructor's for this
                episode.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"shape", "place"}
        if unknown:
            raise UsageError(f"unknown reset option(s) {sorted(unknown)}; valid: 'shape', 'place'")
        self._close_workstation()
        part = self._part(options.get("shape", self.shape), options.get("place", self.place))
        sim_seed = int(self.np_random.integers(0, 2 ** 31 - 1))
        self._ws = Workstation.from_profile(self.profile, shape=part, seed=sim_seed, probe=self.probe)
        self._part_used = part
        self._ws.__enter__()
        self._episode = _Episode.begin(self._ws, part, config=self.config,
                                       start=self._approach(self._ws))
        return self._episode.observation(), self.info()

    @property
    def part(self) -> Shape | None:
        """The (placed) part on the table this episode, table frame; None before reset. For
        measuring and saving (e.g. to trace the same part with `forcetrace trace`), never for
        steering."""
        return self._part_used

    def info(self) -> dict[str, Any]:
        """The episode's figures (see `_Episode.info`) and the workstation's seed."""
        if self._episode is None or self._ws is None:
            raise UsageError("no episode: call reset()")
        return {**self._episode.info(), "workstation_seed": self._ws.seed}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One watched move of the set point, one reading; see the module doc."""
        episode = self._episode
        if episode is None or episode.over:
            raise UsageError("step() before reset() or after the episode ended: call reset()")
        d_xy = episode.move_for(action, discrete=self.discrete, max_step_m=self.max_step_m)
        terms = episode.step(d_xy)
        truncated = not episode.over and episode.steps >= self.max_steps
        if truncated:
            episode.end("truncated: step limit reached")
        info = self.info()
        info["reward_terms"] = terms
        return episode.observation(), float(sum(terms.values())), episode.terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The workstation as it is now, from ``camera``: (height, width, 3) uint8."""
        if self.render_mode != "rgb_array" or self._ws is None:
            return None
        from forcetrace.render.picture import contour_overlay, render_workstation

        episode = self._episode
        overlay = None
        if episode is not None and episode.points_xy:
            contour = episode.io.result.contour
            overlay = contour_overlay(np.array([p.p_base_m for p in contour.points]),
                                      np.array([p.f_base_n for p in contour.points]))
        return render_workstation(self._ws, camera=self.camera, size=self.render_size, overlay=overlay)

    def close(self) -> None:
        """Park the arm if an episode is still running, and let the simulator go."""
        if self._episode is not None and not self._episode.over:
            self._episode.end("closed")
        self._close_workstation()
        super().close()

    # -- episode set-up ---------------------------------------------------------------------

    def _part(self, shape: str | Shape | None, placement: str | Placement | None) -> Shape:
        rng = self.np_random
        if shape is None:  # a part a user might bring: a random family, at a reachable placement
            family = str(rng.choice(FAMILIES))
            part = family_part(family, rng, name=f"random-{family}")
            if placement is None:
                placement = random_placement(part, rng)
        else:
            part = shape if isinstance(shape, Shape) else load_shape(str(shape))
        if isinstance(placement, str):
            placement = parse_placement(placement)
        return part if placement is None else place(part, placement)

    def _approach(self, ws: Workstation) -> Approach:
        if self.algorithm_start != "search":
            return approach_from(self.algorithm_start, table_origin_m=ws.table_origin_m)
        found = search_start(ws.arm, ws.sensor, ws.clock, table_origin_m=ws.table_origin_m,
                             probe_radius_m=ws.probe_radius_m, config=self.config,
                             geometry=ws.nominal_geometry)
        if found.approach is None:
            raise UsageError(f"the table search found no part: {found.message}")
        return found.approach

    def _close_workstation(self) -> None:
        if self._ws is not None:
            self._ws.__exit__(None, None, None)
        self._ws, self._episode = None, None


class _Episode:
    """One episode's trace: its moves and reads (`TraceIO`), recovery, stopping circle and
    reward."""

    def __init__(self, ws: Workstation, io: TraceIO, recovery: Recovery, sensor: _LastWrench,
                 reward: CoverageReward) -> None:
        self.ws, self.io, self.recovery, self.sensor, self.reward = ws, io, recovery, sensor, reward
        self.stop = StoppingCircle(io.config.stop_radius_m)
        self.steps = 0
        self.points_xy: list[np.ndarray] = []
        self.last_step = np.zeros(2)
        self.dir_xy = np.zeros(2)
        self.halvings = 0
        self.over = self.terminated = self.closed = False
        self.message = ""

    @classmethod
    def begin(cls, ws: Workstation, part: Shape, *, config: TraceConfig, start: Approach) -> _Episode:
        """Initialise (SAFE, sensor), descend to the start, approach to first contact, record."""
        algorithm = paper_algorithm(geometry=ws.nominal_geometry, config=config)
        arm = guard_arm(ws.arm, probe_radius_m=ws.probe_radius_m, geometry=ws.nominal_geometry)
        sensor = _LastWrench(ws.sensor)
        io = TraceIO(arm, sensor, ws.clock, config=config, kinematics=algorithm.kinematics,
                     sensing=algorithm.sensing)
        recovery = Recovery.attach(io)
        reward = CoverageReward(Truth.of_shape(part, ws.table_origin_m), probe_radius_m=ws.probe_radius_m,
                                f_contact_min_n=config.f_contact_min_n, f_band_low_n=config.f_band_low_n,
                                f_jam_n=config.f_jam_n)
        episode = cls(ws, io, recovery, sensor, reward)
        episode.dir_xy = start.direction_xy.copy()
        try:
            initialise(io, algorithm, start.start_xy_m)
            f_base = approach(io, start.direction_xy)
        except (TraceStopped, SafetyViolation, SensorFault, Unreachable) as error:
            recovery.park()
            raise UsageError(f"the episode could not start: {error}") from error
        episode.reward.cover(episode._record(f_base))  # the first touch is where the reward starts
        return episode

    # -- actions ----------------------------------------------------------------------------

    def move_for(self, action: Any, *, discrete: bool, max_step_m: float) -> np.ndarray:
        """The set-point step (2,) [m] an action asks for."""
        if not discrete:
            a = np.asarray(action, dtype=float).reshape(2)
            if not np.all(np.isfinite(a)):
                raise UsageError(f"the action must be finite, got {action!r}")
            length = float(np.hypot(*a))
            return max_step_m * (a / length if length > 1.0 else a)
        return self._paper_move(int(action), max_step_m)

    def _paper_move(self, index: int, max_step_m: float) -> np.ndarray:
        if not 0 <= index < len(PAPER_MOVES):
            raise UsageError(f"discrete action must be 0..{len(PAPER_MOVES) - 1} "
                             f"({', '.join(PAPER_MOVES)}), got {index}")
        c = self.io.config
        f = self.io.f_contact if self.io.f_contact is not None else np.zeros(3)
        f_xy = np.asarray(f[:2], dtype=float)
        norm = float(np.hypot(*f_xy))
        toward = f_xy / norm if norm > 0 else self.dir_xy
        dr = min(c.step_m, max_step_m)
        move = PAPER_MOVES[index]
        if move == "step":
            self.halvings = 0
            return dr * right_angle(toward)
        if move == "press":
            return min(c.band_step_m, max_step_m) * toward
        if move == "ease":
            return -min(c.band_step_m, max_step_m) * toward
        self.halvings += 1  # regain: bisect between the last step and the force (Figure 10)
        last = self.last_step / max(float(np.hypot(*self.last_step)), 1e-12)
        bisected = bisect(last, toward, self.halvings)
        return dr * bisected

    # -- one step ---------------------------------------------------------------------------

    def step(self, d_xy: np.ndarray) -> dict[str, float]:
        """Move the set point by d_xy (2,) [m], read, record in contact; the reward terms."""
        self.steps += 1
        f_xy, recorded = 0.0, None
        try:
            self.io.move_xy(self.io.p_xy + d_xy)
            self.last_step = np.asarray(d_xy, dtype=float)
            if float(np.hypot(*d_xy)) > 0:
                self.dir_xy = d_xy / float(np.hypot(*d_xy))
            f_base = self.io.read()
            f_xy = float(np.hypot(f_base[0], f_base[1]))
            if f_xy > self.io.monitor.f_watchdog_n:  # a move into the part the watchdog let pass
                f_base = self._eased(f_base, f_xy)
            if float(np.hypot(f_base[0], f_base[1])) > self.io.config.f_contact_min_n:
                recorded = self._record(f_base)
        except (TraceStopped, SafetyViolation, SensorFault, Unreachable) as error:
            self.end(f"stopped: {error}", stopped=True)
            return self.reward.terms(StepOutcome(f_xy, recorded, stopped=True))
        if self.closed:
            self.end("closed: back in the stopping circle")
        elif len(self.points_xy) >= self.io.config.max_points:
            self.end(f"stopped: {self.io.config.max_points} points recorded", stopped=True)
        return self.reward.terms(StepOutcome(f_xy, recorded, closed=self.closed,
                                             stopped=self.over and not self.closed))

    def _eased(self, f_base: np.ndarray, f_xy: float) -> np.ndarray:
        """Back off along -F (`Recovery.back_off`) and read again, so that no observation is
        above the watchdog's limit: the step's reward still counts the force it reached."""
        self.io.event("eased", f"|F| = {newtons_to_ozf(f_xy):.1f} oz after the step; backed off")
        self.recovery.back_off(f_base[:2] / f_xy)
        return self.io.read()

    def _record(self, f_base: np.ndarray) -> np.ndarray:
        point = self.io.record(f_base)
        xy = np.asarray(point.p_base_m[:2], dtype=float)
        self.points_xy.append(xy)
        self.closed = self.stop.closes(xy)
        return xy

    def end(self, message: str, *, stopped: bool = False) -> None:
        """End the episode: back off along -F and lift (`Recovery.park`), once."""
        if self.over:
            return
        self.recovery.park()
        self.over = True
        self.terminated = self.closed or stopped
        self.message = message

    # -- what the agent and the user see ----------------------------------------------------

    def observation(self) -> np.ndarray:
        """The observation vector (see the module doc), float32, clipped into its bounds."""
        reading = self.sensor.last
        R = self.sensor.R_base_sensor
        force = R @ reading.wrench[:3] if reading is not None else np.zeros(3)
        torque = R @ reading.wrench[3:] if reading is not None else np.zeros(3)
        q = self.io.arm.joints()
        p_cmd = self.io.p_last_good if self.io.p_last_good is not None else np.zeros(3)
        obs = np.concatenate([force, torque, q, p_cmd, self.last_step]).astype(np.float32)
        space = _observation_space()
        return np.clip(obs, space.low, space.high)

    def info(self) -> dict[str, Any]:
        """The episode's figures: closed, points, max_force_oz, rms_error_mm, coverage, ..."""
        points = np.array(self.points_xy).reshape(-1, 2)
        return {"closed": self.closed, "points": len(points),
                "max_force_oz": round(float(newtons_to_ozf(self.io.result.max_force_n)), 2),
                "rms_error_mm": self.reward.rms_error_mm(points), "coverage": self.reward.coverage,
                "steps": self.steps, "parked": self.over, "message": self.message,
                "events": dict(self.io.result.events)}


def right_angle(toward_xy: np.ndarray) -> np.ndarray:
    """The paper's right-angle direction (eqs 72-73 in the base frame): the unit force (2,)
    turned clockwise by 90°, so the part stays on the probe's left."""
    return np.array([toward_xy[1], -toward_xy[0]])


def bisect(last_xy: np.ndarray, toward_xy: np.ndarray, halvings: int) -> np.ndarray:
    """Figure 10: the direction between the last step (unit, (2,)) and the contact force's
    direction (unit, (2,)), halved `halvings` times towards the force; unit (2,)."""
    a_last = math.atan2(last_xy[1], last_xy[0])
    a_force = math.atan2(toward_xy[1], toward_xy[0])
    gap = (a_force - a_last + math.pi) % (2 * math.pi) - math.pi
    a = a_force - gap / 2 ** halvings
    return np.array([math.cos(a), math.sin(a)])


def _observation_space() -> spaces.Box:
    high = np.concatenate([np.full(3, FORCE_BOUND_N), np.full(3, TORQUE_BOUND_NM), np.full(5, np.pi),
                           np.full(3, POSITION_BOUND_M), np.full(2, MAX_STEP_M)])
    low = -high
    low[13] = 0.0  # z: the probe centre is never below the table top
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def _is_point(value: Any) -> bool:
    try:
        xy = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return False
    return xy.shape == (2,) and bool(np.all(np.isfinite(xy)))


__all__ = ["ContourTraceEnv", "PAPER_MOVES", "MAX_STEP_M", "TERMS", "ForcetraceError"]
