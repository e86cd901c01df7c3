"""The `improved` tracer: the paper's loop (approach, right-angle moves, bisection on a loss, the
Figure 9 stopping rule) with compensation, calibration, blended force regulation and an adaptive
step. It reuses the baseline's `_Tracer` primitives and, like it, sees only the Arm, ForceSensor
and Clock interfaces.

Per recorded point: one move (tangential step + normal correction) and one force read; the joint
reading is the completed set point's echo, really read at contact events and every
verify_joints_every points (`echo`). From time to time (first contact, a new normal direction, every probe_every_m of travel)
four short probe moves along the force measure the tip stiffness (`compensation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forcetrace.contour import Contour, ContourPoint, TraceStatus
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.improved.adaptive import AdaptiveStep, concave_bound_m, turn_rad
from forcetrace.improved.calibration import command_q, measured_xy
from forcetrace.improved.compensation import Compliance, ProbeSample, compensate, fit_compliance
from forcetrace.improved.echo import EchoArm
from forcetrace.improved.regulation import NormalRegulator
from forcetrace.improved.setup import long_joint_path, long_line_path
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry, forward
from forcetrace.motion import line_path
from forcetrace.trace import (PAPER_CONFIG, EventSink, PointSink, TraceConfig, TraceResult,
                              TraceStopped, _Tracer, bisect_towards, right_angle_step)
from forcetrace.units import ozf_to_newtons


@dataclass(frozen=True)
class ImprovedConfig:
    """Parameters of the improved algorithm (the paper's TraceConfig supplies the rest).

    Attributes:
        f_desired_n: Desired contact force [N]: the paper's desired 10 oz ("experimentally found
            to be 10 ounces"); compensation removes its shrink, and a lower force lets the concave
            bound allow longer steps.
        f_guard_n: Above this after a step the set point backs off at once [N].
        f_bound_n: Bound on the force after a concave corner [N] (20 oz less 0.5 oz for noise
            and the friction tilt), where one is likely (`adaptive.CornerWatch`).
        f_bound_relaxed_n: The bound where no corner is likely [N] (25 oz, under the 27 oz
            watchdog); None plans every step for f_bound_n.
        step_min_m, step_max_m: Step length limits [m].
        turn_per_step_deg: Largest turn of the force direction per step [deg].
        turn_noise_deg: Turn per step explained by sensor noise (about 3 sigma of the direction
            noise at the desired force), not counted as curvature [deg].
        step_growth: Largest ratio of consecutive steps.
        turn_decay: Per-step decay of the remembered turn rate.
        gain: Proportional gain of the normal regulation.
        probe_m: Length of one stiffness-probe move [m].
        probe_directions_trusted: Probed normal directions after which the compliance estimate
            is trusted for the step bounds.
        early_stiffness_factor: Safety factor on the stiffness before that.
        probe_new_direction_deg: Probe again when the normal differs this much from every
            earlier probe's (in the radial frame, modulo 180 deg) [deg].
        probe_every_m: Probe again after this much travel [m].
        settle_tolerance_n: |F - F_desired| accepted after first contact [N].
        settle_moves: Most pure normal moves per settle.
        settle_gain: Fraction of the force error one settle move corrects.
        verify_joints_every: A recorded point's joint reading is the echo of its completed set
            point (`echo.EchoArm`); every this many points, and at contact events, the joints
            are really read to verify it (0: read every point, as the baseline does).
    """

    f_desired_n: float = float(ozf_to_newtons(10.0))
    f_guard_n: float = float(ozf_to_newtons(17.0))
    f_bound_n: float = float(ozf_to_newtons(19.5))
    f_bound_relaxed_n: float | None = float(ozf_to_newtons(25.0))
    step_min_m: float = 0.0002
    step_max_m: float = 0.0012
    turn_per_step_deg: float = 8.0
    turn_noise_deg: float = 3.0
    step_growth: float = 1.3
    turn_decay: float = 0.7
    gain: float = 0.8
    probe_m: float = 0.00015
    probe_directions_trusted: int = 3
    early_stiffness_factor: float = 1.4
    probe_new_direction_deg: float = 30.0
    probe_every_m: float = 0.04
    settle_tolerance_n: float = float(ozf_to_newtons(1.5))
    settle_moves: int = 6
    settle_gain: float = 0.7
    verify_joints_every: int = 25


IMPROVED_CONFIG = ImprovedConfig()


@dataclass
class ImprovedResult(TraceResult):
    """A TraceResult plus what compensation adds.

    Attributes:
        compensated: The contour with each point's p_base_m the compensated probe centre.
        compliance: The tip compliance estimated from this run's probe moves.
        probe_samples: The probe moves.
    """

    compensated: Contour | None = None
    compliance: Compliance | None = None
    probe_samples: list = field(default_factory=list)


class StoppingCircle:
    """The paper's stopping rule (Figure 9): closed when a recorded point re-enters the circle
    of radius_m [m] round the first one after some point has left it."""

    def __init__(self, radius_m: float):
        self.radius_m, self.first_xy, self.has_left = radius_m, None, False

    def closes(self, p_xy: np.ndarray) -> bool:
        """Feed the next recorded point (2,) [m]; True when the contour is closed."""
        if self.first_xy is None:
            self.first_xy = np.asarray(p_xy, float)
            return False
        inside = float(np.linalg.norm(p_xy - self.first_xy)) <= self.radius_m
        self.has_left = self.has_left or not inside
        return self.has_left and inside


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v[:2], float) / float(np.hypot(v[0], v[1]))


class ImprovedTracer(_Tracer):
    """One run of the improved algorithm (see module doc)."""

    def __init__(self, arm: Arm, sensor: ForceSensor, clock: Clock, config: TraceConfig,
                 geometry: ArmGeometry, on_point: PointSink | None, on_event: EventSink | None,
                 should_abort, *, improved: ImprovedConfig, calibration: ArmGeometry | None,
                 compliance: Compliance | None = None):
        super().__init__(arm, sensor, clock, config, geometry, on_point, on_event, should_abort)
        ic = self.improved = improved
        self.echo = EchoArm(arm, geometry, verify_every=max(ic.verify_joints_every, 1))
        self.arm = self.echo
        self.verify_next = ic.verify_joints_every <= 0
        self.result = ImprovedResult(Contour(), compliance=compliance)
        self.calibrated_compliance = compliance
        self.cal = calibration if calibration is not None else geometry
        self.regulator = NormalRegulator(ic.f_desired_n, gain=ic.gain)
        self.stepper = AdaptiveStep(ic.step_min_m, ic.step_max_m, math.radians(ic.turn_per_step_deg),
                                    math.radians(ic.turn_noise_deg), ic.step_growth, ic.turn_decay,
                                    ic.f_bound_n, f_bound_relaxed_n=ic.f_bound_relaxed_n)
        self.probe_angles: list[float] = []
        self.last_normal_dn: float | None = None
        self.n_good = np.array([1.0, 0.0])
        self.travel_since_probe = 0.0

    # -- kinematics through the calibration -------------------------------------------------

    def move_to(self, p_base_m: np.ndarray) -> None:
        """Send the calibrated set point p (3,) [m] (calibrated inverse, nominal units)."""
        self.move_joints(command_q(np.asarray(p_base_m, float), self.geometry, self.cal))
        self.p_last_good = np.asarray(p_base_m, dtype=float)

    def event(self, kind: str, detail: str = "") -> None:
        """As the baseline's; a contact event or fault also has the next point verify its joints."""
        if kind not in ("probe", "band_correction"):
            self.verify_next = True
        super().event(kind, detail)

    def record(self, f_base: np.ndarray) -> ContourPoint:
        """Record the joint reading (the set point's echo, verified from time to time) and the
        calibrated rigid-arm point (compensated at the end)."""
        mismatches = self.echo.mismatches
        q = self.echo.reading(verify=self.verify_next)
        self.verify_next = self.improved.verify_joints_every <= 0
        if self.echo.mismatches > mismatches:
            self.event("fault:joint_echo", "the joints were not at the set point the move reply "
                       "confirmed; reading them at every point from now on")
        z = forward(self.cal.from_controller(self.geometry.to_controller(q)), self.cal)[2]
        p = np.array([*measured_xy(q, self.geometry, self.cal), z])
        point = ContourPoint(q_rad=q, p_base_m=p, f_base_n=f_base, t_s=self.clock.now())
        self.result.contour.append(point)
        if self.on_point is not None:
            self.on_point(point)
        return point

    def waist_angle(self) -> float:
        """Waist angle of the current set point [rad] (orients the radial frame)."""
        return math.atan2(self.p_xy[1], self.p_xy[0])

    def initialise(self, start_xy: np.ndarray) -> None:
        """SAFE, sensor initialise and bias, then down to the start (Figure 7), with the setup
        moves as long as the envelope allows where the ball is high (`setup`); the descent
        beside the part keeps the baseline's short line steps."""
        safe = np.asarray(self.config.safe_p_base_m, dtype=float)
        for q in long_joint_path(self.arm.joints(), command_q(safe, self.geometry, self.cal), self.geometry):
            self.move_joints(q)
        self.p_last_good = safe
        self.sensor.initialise()
        self.sensor.bias()
        start = np.array([start_xy[0], start_xy[1], self.config.z_m])
        above = np.array([start_xy[0], start_xy[1], safe[2]])
        for p in np.vstack([long_line_path(safe, above), line_path(above, start)]):
            self.move_to(p)
        self.p_xy = np.asarray(start_xy, dtype=float)

    # -- stiffness probes -------------------------------------------------------------------

    def probe_stiffness(self, f_base: np.ndarray) -> np.ndarray:
        """Four moves along the force measure the stiffness; returns the last F.

        Offsets +d_in, 0, -d_out, 0 along the normal round the current set point (or the other
        way round, the larger first), each at most probe_m and small enough that the force stays
        below f_guard and above 1.5 F_contact_min, so the fit straddles the working force.
        """
        n, origin, d = _unit(f_base), self.p_xy.copy(), self.improved.probe_m
        f_mag, k = float(np.hypot(*f_base[:2])), self._k_guess()
        d_in = min(d, max(self.improved.f_guard_n - f_mag, 0.0) / k)
        d_out = min(d, max(f_mag - 1.5 * self.config.f_contact_min_n, 0.0) / k)
        offsets = (d_in, 0.0, -d_out, 0.0) if d_in >= d_out else (-d_out, 0.0, d_in, 0.0)
        for offset in offsets:
            f_base = self.normal_move(origin + offset * n, f_base, n)
        if self.result.compliance is None:
            self.stop_safely("the stiffness probe lost contact; no stiffness to compensate with")
        self.probe_angles.append(self._normal_angle(n))
        self.travel_since_probe = 0.0
        self.event("probe", f"k along n {1e-3 / self.result.compliance.along(n, self.waist_angle()):.2f} N/mm")
        return f_base

    def normal_move(self, target_xy: np.ndarray, f_base: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Move the set point to target_xy along the normal n; returns the new F.

        The move is kept as a stiffness sample (and the compliance refitted) if the probe was
        in contact before and after; it counts as a reversal (see ProbeSample) only if the
        previous move was a normal move the other way.
        """
        dp = target_xy - self.p_xy
        previous, self.last_normal_dn = self.last_normal_dn, float(n @ dp)
        self.move_xy(target_xy)
        _, f_new = self.read()
        self.last_normal_dn = float(n @ dp)
        in_contact = min(np.hypot(*f_new[:2]), np.hypot(*f_base[:2])) > self.config.f_contact_min_n
        if in_contact and abs(self.last_normal_dn) > 1e-7:
            reversal = previous is not None and previous * self.last_normal_dn < 0.0
            self.result.probe_samples.append(ProbeSample(n, dp, f_new[:2] - f_base[:2],
                                                         self.waist_angle(), reversal))
            if self.calibrated_compliance is None:
                self.result.compliance = fit_compliance(self.result.probe_samples)
        return f_new

    def move_xy(self, p_xy: np.ndarray) -> None:
        """As the baseline's; any move not made by `normal_move` forgets the normal history."""
        self.last_normal_dn = None
        super().move_xy(p_xy)

    def _k_guess(self) -> float:
        """Stiffness for planning the first probe [N/m]: the estimate, else one the approach bounds.

        Before any probe the last approach step (approach_step_m) raised the force from below
        F_contact_min to |F|, so k >= (|F| - F_contact_min) / approach_step_m; twice that is used.
        """
        if self.result.compliance is not None:
            return self.result.compliance.stiffness_max_n_per_m()
        return 2.0 * self.improved.f_desired_n / self.config.approach_step_m

    def _normal_angle(self, n: np.ndarray) -> float:
        """Normal direction in the radial frame, modulo pi [rad]."""
        return (math.atan2(n[1], n[0]) - self.waist_angle()) % math.pi

    def needs_probe(self, f_base: np.ndarray) -> bool:
        """A normal unlike every probed one, or enough travel since the last probe; never with a
        calibrated compliance."""
        if self.calibrated_compliance is not None:
            return False
        a = self._normal_angle(_unit(f_base))
        gaps = [min(abs(a - b), math.pi - abs(a - b)) for b in self.probe_angles]
        return (min(gaps) > math.radians(self.improved.probe_new_direction_deg)
                or self.travel_since_probe > self.improved.probe_every_m)

    # -- regulation and the step ------------------------------------------------------------

    def c_normal(self, f_base: np.ndarray) -> float:
        """Estimated compliance along the force [m/N]."""
        return self.result.compliance.along(_unit(f_base), self.waist_angle())

    def settle_force(self, f_base: np.ndarray) -> np.ndarray:
        """Pure normal moves until |F| is within the tolerance of the desired force.

        Each move corrects settle_gain of the force error through the estimated compliance, at
        most probe_m, so an early, poor stiffness estimate cannot make it oscillate; it stops if
        the contact is lost (the next step regains it).
        """
        ic = self.improved
        for _ in range(ic.settle_moves):
            f_mag = float(np.hypot(*f_base[:2]))
            error = ic.f_desired_n - f_mag
            if abs(error) < ic.settle_tolerance_n or f_mag <= self.config.f_contact_min_n:
                break
            self.event("band_correction")
            n = _unit(f_base)
            d = float(np.clip(ic.settle_gain * error * self.c_normal(f_base), -ic.probe_m, ic.probe_m))
            f_base = self.normal_move(self.p_xy + d * n, f_base, n)
        return f_base

    def step(self, f_base: np.ndarray) -> np.ndarray:
        """Adaptive right-angle step with the normal correction blended in; bisect on a loss.

        Out of contact already (a settle move lost it), the step starts as a loss along the last
        in-contact normal.
        """
        if np.hypot(*f_base[:2]) <= self.config.f_contact_min_n:
            n = self.n_good
            return self.regain_contact(self.p_xy.copy(), right_angle_step(n, 1.0), n,
                                       self.improved.step_min_m)
        n, f_mag = _unit(f_base), float(np.hypot(*f_base[:2]))
        self.n_good = n
        tangent = right_angle_step(f_base, 1.0)
        f_plan = n * max(f_mag, self.improved.f_desired_n)
        s = self.stepper.next_m(f_plan, tangent, self.planning_stiffness())
        c_n = self.c_normal(f_base)
        d_in = self.regulator.correction_m(f_mag, c_n, s)
        origin = self.p_xy.copy()
        self.move_xy(origin + s * tangent + d_in * n)
        _, f_new = self.read()
        if np.hypot(*f_new[:2]) <= self.config.f_contact_min_n:
            return self.regain_contact(origin, tangent, n, s)
        f_new_mag = float(np.hypot(*f_new[:2]))
        self.regulator.observe(f_before_n=f_mag, f_after_n=f_new_mag, c_normal_m_per_n=c_n,
                               commanded_in_m=d_in, step_m=s)
        self.stepper.observe(turn_rad(n, _unit(f_new)), s)
        self.travel_since_probe += s
        if f_new_mag > self.improved.f_guard_n:
            f_new = self.relieve_spike(f_new)
        return f_new

    def planning_stiffness(self) -> np.ndarray:
        """Tip stiffness K = C^-1 (2, 2) [N/m] for the step bounds, with a safety factor while few
        normal directions have been probed (the estimate is then partly the isotropic prior)."""
        k = np.linalg.inv(self.result.compliance.matrix_base(self.waist_angle()))
        few = (self.calibrated_compliance is None
               and len(self.probe_angles) < self.improved.probe_directions_trusted)
        return k * (self.improved.early_stiffness_factor if few else 1.0)

    def relieve_spike(self, f_base: np.ndarray) -> np.ndarray:
        """The force spiked (a concave corner): back off to the desired force, shorten the steps."""
        self.event("band_correction", "force spike")
        self.stepper.shrink()
        return self.settle_force(f_base)

    def regain_contact(self, origin: np.ndarray, tangent: np.ndarray, n: np.ndarray, s: float) -> np.ndarray:
        """Contact lost: bisect between the move and the force direction (Figure 10)."""
        self.event("loss")
        self.regulator.reset()
        self.stepper.shrink()
        direction, f_origin = tangent, n * self.improved.f_desired_n
        for attempt in range(1, self.config.max_halvings + 1):
            direction = bisect_towards(direction, n)
            bound = concave_bound_m(f_origin, direction, self.planning_stiffness(), self.improved.f_bound_n)
            self.move_xy(origin + max(min(s, bound), self.improved.step_min_m) * direction)
            _, f_new = self.read()
            if np.hypot(*f_new[:2]) > self.config.f_contact_min_n:
                self.event("recovery", f"after {attempt} bisection(s)")
                self.stepper.observe(turn_rad(n, _unit(f_new)), s)
                return self.settle_force(f_new)
        if self.reapproaches < self.config.max_reapproaches:
            self.event("fault:slip", f"contact not regained by {self.config.max_halvings} bisections; "
                       "re-approaching from the last good point")
            return self.settle_force(self.reapproach(origin, n)[1])
        self.event("unrecovered_loss")
        self.stop_safely(f"contact lost and not regained after {self.config.max_halvings} bisections")

    def trace_loop(self, f_base: np.ndarray) -> None:
        """Probe, settle, then record/step until back in the stopping circle (Figure 9)."""
        if self.calibrated_compliance is None:
            f_base = self.probe_stiffness(f_base)
        f_base = self.settle_force(f_base)
        self.stepper.shrink()
        stop = StoppingCircle(self.config.stop_radius_m)
        try:
            while len(self.result.contour) < self.config.max_points:
                self.check_abort()
                if stop.closes(self.record(f_base).p_base_m[:2]):
                    self.result.contour.status = TraceStatus.COMPLETE
                    self.result.message = "closed: back in the stopping circle"
                    return
                if self.needs_probe(f_base):
                    f_base = self.settle_force(self.probe_stiffness(f_base))
                f_base = self.step(f_base)
            raise TraceStopped(TraceStatus.FAILED, f"not closed after {self.config.max_points} points")
        finally:
            self.finish_compensation()

    def finish_compensation(self) -> None:
        """Compensate every recorded point with the final compliance estimate."""
        contour, compliance = self.result.contour, self.result.compliance
        if compliance is None or not len(contour):
            return
        theta1 = np.arctan2(contour.p_base_m[:, 1], contour.p_base_m[:, 0])
        xy = compensate(contour.p_base_m[:, :2], contour.f_base_n[:, :2], theta1, compliance)
        points = [ContourPoint(q_rad=p.q_rad, p_base_m=np.array([*xy[i], p.p_base_m[2]]),
                               f_base_n=p.f_base_n, t_s=p.t_s) for i, p in enumerate(contour.points)]
        self.result.compensated = Contour(points)

    def run(self, start_xy: np.ndarray, direction_xy: np.ndarray) -> ImprovedResult:
        """As the baseline's run; the compensated contour takes the final status too."""
        result = super().run(start_xy, direction_xy)
        if result.compensated is not None:
            result.compensated.status = result.contour.status
        return result


def trace_improved(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m, approach_dir_xy,
                   config: TraceConfig = PAPER_CONFIG, geometry: ArmGeometry = DEFAULT_GEOMETRY,
                   improved: ImprovedConfig = IMPROVED_CONFIG, calibration: ArmGeometry | None = None,
                   compliance: Compliance | None = None, on_point: PointSink | None = None, on_event: EventSink | None = None,
                   should_abort=None) -> ImprovedResult:
    """Run the improved TRACE (arguments as `forcetrace.trace.trace`, plus these).

    Args:
        improved: The improved algorithm's parameters.
        calibration: A calibrated geometry (`forcetrace.improved.calibration`), or None for nominal.
        compliance: The tip compliance a calibration identified: used for the compensation and
            the step bounds, and no stiffness probes are made; None probes as usual.

    Returns:
        The result; ``contour`` holds the calibrated rigid-arm points as recorded,
        ``compensated`` the compensated probe-centre points, ``compliance`` the estimate.
    """
    tracer = ImprovedTracer(arm, sensor, clock, config, geometry, on_point, on_event, should_abort,
                            improved=improved, calibration=calibration, compliance=compliance)
    return tracer.run(np.asarray(start_xy_m, float)[:2], np.asarray(approach_dir_xy, float)[:2])
