"""The paper's algorithm (section 3, Figures 7-10) as strategies: the `paper` baseline.

Nominal kinematics, the force band held by small moves along F (eq 71), the right-angle step
(eqs 72-75) and the bisection towards the force after a contact loss (Figure 10).

Frame convention of the right-angle move (eqs 72-75). The sensor reports the probe's force on
the object, F (pointing into the object), in the sensor frame; ``R_base_sensor`` turns it into
the base frame. The move is F_xy turned clockwise by 90 degrees (seen from above):

    dP = dr * (F_y, -F_x) / |F_xy|          (F in the base frame)

which keeps the object on the probe's left, so the probe always goes "to the right" (paper).
The paper's eqs 72-73, dP = dr * (F_x, -F_y) / |F|, are this move read with the sensor's own
components when the sensor's x and y are swapped against the base frame, which is exactly the
default mounting (sensor x along base y, sensor y along base x, z down): F_x(sensor) = F_y(base),
F_y(sensor) = F_x(base). `paper_step_sensor_frame` is the printed formula; tests check the two agree.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.arm.kinematics import ArmGeometry, NominalKinematics
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.safety.monitor import ForceMonitor
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.result import TraceResult, TraceStopped
from forcetrace.tracing.strategies import Algorithm, Loss, Tracer


def right_angle_step(f_base_n: np.ndarray, step_m: float) -> np.ndarray:
    """The right-angle move (eqs 72-75 in the base frame, see module doc).

    Args:
        f_base_n: Force of the probe on the object, shape (2,) or (3,), in [N] in the base frame.
        step_m: Step length dr [m].

    Returns:
        dP, shape (2,), in [m] in the base frame: F_xy turned clockwise by 90 degrees.
    """
    fx, fy = float(f_base_n[0]), float(f_base_n[1])
    return step_m * np.array([fy, -fx]) / np.hypot(fx, fy)


def paper_step_sensor_frame(f_sensor_n: np.ndarray, step_m: float) -> np.ndarray:
    """Eqs 72-73 exactly as printed, on the sensor's own components: dr * (F_x, -F_y) / |F|."""
    fx, fy = float(f_sensor_n[0]), float(f_sensor_n[1])
    return step_m * np.array([fx, -fy]) / np.hypot(fx, fy)


def bisect_towards(direction: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """Unit vector halving the angle between two xy directions (Figure 10)."""
    mid = direction / np.linalg.norm(direction) + toward / np.linalg.norm(toward)
    return mid / np.linalg.norm(mid)


def magnitude_xy(f_base_n: np.ndarray) -> float:
    """|F_xy| of a force (2,) or (3,) [N]."""
    return float(np.hypot(f_base_n[0], f_base_n[1]))


class BandHold:
    """Move along the force until F_low < |F_xy| < F_jam (eq 71) before each record."""

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Nothing extra after first contact (the first record holds the band)."""
        return f_base_n

    def hold(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Up to max_band_corrections moves of band_step_m along (or against) F."""
        c = tracer.config
        for _ in range(c.max_band_corrections):
            magnitude = magnitude_xy(f_base_n)
            if c.f_band_low_n < magnitude < c.f_jam_n or magnitude <= 1e-9:
                break
            sign = 1.0 if magnitude <= c.f_band_low_n else -1.0  # press in / back off
            tracer.event("band_correction")
            tracer.move_xy(tracer.p_xy + sign * c.band_step_m * f_base_n[:2] / magnitude)
            f_base_n = tracer.read()
        return f_base_n


class RightAngleStep:
    """A step of dr = config.step_m at a right angle to the force (eqs 72-75)."""

    def step_length_m(self, tracer: Tracer, f_base_n: np.ndarray) -> float:
        """dr for this step [m]: the config's (a subclass may change the rule)."""
        return tracer.config.step_m

    def step(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray | Loss:
        """Move dr to the right of F; the new force, or a Loss if contact is gone."""
        c = tracer.config
        origin = tracer.p_xy.copy()
        if magnitude_xy(f_base_n) <= 1e-9:  # the contact vanished during the band hold
            return tracer.vanished(origin)
        step_m = self.step_length_m(tracer, f_base_n)
        direction = right_angle_step(f_base_n, step_m) / step_m
        tracer.move_xy(origin + step_m * direction)
        f_new = tracer.read()
        if magnitude_xy(f_new) > c.f_contact_min_n:
            return f_new
        toward = f_base_n[:2] / magnitude_xy(f_base_n)
        return Loss(origin, direction, toward, step_m)


class Bisection:
    """Halve the angle between the lost step and the force until contact returns (Figure 10)."""

    def regain(self, tracer: Tracer, loss: Loss) -> np.ndarray:
        """Up to max_halvings bisected steps of dr (config.step_m, or the lost step's length if
        that was shorter: a longer step must not be bisected into the object), then re-approach."""
        c = tracer.config
        direction, step_m = loss.direction_xy, min(loss.step_m, c.step_m)
        for attempt in range(1, c.max_halvings + 1):
            direction = bisect_towards(direction, loss.toward_xy)
            tracer.move_xy(loss.origin_xy_m + step_m * direction)
            f_new = tracer.read()
            if magnitude_xy(f_new) > c.f_contact_min_n:
                tracer.event("recovery", f"after {attempt} bisection(s)")
                return f_new
        return tracer.not_regained(loss.origin_xy_m, loss.toward_xy)


def paper_algorithm(*, geometry: ArmGeometry,
                    config: TraceConfig = PAPER_CONFIG) -> Algorithm:
    """The paper's algorithm on the nominal `geometry` with `config` (the paper's values)."""
    return Algorithm(name="paper", config=config, kinematics=NominalKinematics(geometry),
                     hold=BandHold(), stepper=RightAngleStep(), loss=Bisection())


def trace(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m: ArrayLike,
          approach_dir_xy: ArrayLike, config: TraceConfig = PAPER_CONFIG,
          geometry: ArmGeometry, on_point: PointSink | None = None,
          on_event: EventSink | None = None, should_abort: Callable[[], bool] | None = None,
          monitor: ForceMonitor | None = None) -> TraceResult:
    """Run TRACE with the paper's algorithm: learn the outline of the object on the table by touch.

    `forcetrace.tracing.loop.run_algorithm` with `paper_algorithm(geometry=, config=)`; the
    other arguments are run_algorithm's (devices, start and direction of the approach in the
    base frame [m], sinks, abort poll, force monitor), and so is the result.
    """
    return run_algorithm(paper_algorithm(geometry=geometry, config=config), arm, sensor, clock,
                         start_xy_m=np.asarray(start_xy_m, dtype=float),
                         approach_dir_xy=np.asarray(approach_dir_xy, dtype=float),
                         on_point=on_point, on_event=on_event, should_abort=should_abort,
                         monitor=monitor)
