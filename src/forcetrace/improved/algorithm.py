"""The `improved` algorithm as strategies of the one tracing loop: calibrated kinematics, force
settling, the adaptive step with the normal correction blended in, a bisection bounded by the
concave-corner force limit, and the stiffness probes plus compliance compensation (finisher).

Per recorded point: one move (tangential step + normal correction) and one force read; the joint
reading is the completed set point's echo, really read at contact events and every
verify_joints_every points (`echo`). From time to time (first contact, a new normal direction,
every probe_every_m of travel) four short probe moves along the force measure the tip stiffness
(`compensation`). The setup moves high above the table are as long as the envelope allows
(`setup`). The strategies of one trace share an `ImprovedState`; build a fresh algorithm per
trace.
"""

from __future__ import annotations

import math
from dataclasses import replace, dataclass, field, fields
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.arm.kinematics import ArmGeometry, forward
from forcetrace.contour import Contour, ContourPoint
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor
from forcetrace.improved.adaptive import AdaptiveStep, concave_bound_m, convex_step_m, turn_rad
from forcetrace.improved.calibration import command_q, measured_xy
from forcetrace.improved.compensation import (Compliance, CompensationError, ProbeSample, compensate,
                                              fit_compliance)
from forcetrace.improved.echo import EchoArm
from forcetrace.improved.gear_trains import GearTrains
from forcetrace.improved.parameters import IMPROVED_CONFIG, ImprovedConfig
from forcetrace.improved.regulation import NormalRegulator, Press
from forcetrace.improved.setup import long_joint_path, long_line_path
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.io import EventSink, PointSink
from forcetrace.tracing.loop import run_algorithm
from forcetrace.tracing.paper import bisect_towards, magnitude_xy, right_angle_step
from forcetrace.tracing.result import TraceResult
from forcetrace.tracing.strategies import Algorithm, Loss, Tracer


PROBE_MOVES = 4
"""Moves of one stiffness probe: +d_in, 0, -d_out, 0 about the set point (`CompensationFinisher.probe`)."""


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v[:2], float) / float(np.hypot(v[0], v[1]))


def waist_angle(p_xy: np.ndarray) -> float:
    """Waist angle of a set point (2,) [m] [rad] (orients the radial frame)."""
    return math.atan2(p_xy[1], p_xy[0])


class CalibratedKinematics:
    """Command and measure through calibrated gear trains, in the nominal geometry's units.

    Args:
        nominal: The geometry the controller maps angles with.
        calibrated: The fitted gear trains (geometry and gear eccentricity,
            `forcetrace.improved.calibration`), a fitted geometry alone, or None: nominal.
    """

    def __init__(self, nominal: ArmGeometry, calibrated: ArmGeometry | GearTrains | None) -> None:
        self.nominal = nominal
        self.calibrated = GearTrains.of(calibrated if calibrated is not None else nominal)

    def command(self, p_base_m: np.ndarray) -> np.ndarray:
        """Joint set points (5,) [rad] for p (3,) [m] by the calibrated inverse."""
        return command_q(np.asarray(p_base_m, float), self.nominal, self.calibrated)

    def measure(self, q_rad: np.ndarray) -> np.ndarray:
        """The calibrated rigid-arm probe centre (3,) [m] for joint sensors q (5,) [rad]."""
        cal = self.calibrated
        z = forward(cal.output_rad(self.nominal.to_controller(q_rad)), cal.geometry)[2]
        return np.array([*measured_xy(q_rad, self.nominal, cal), z])


class LongSetupMoves:
    """To SAFE and over to above the start in set points as far apart as the envelope allows
    (`forcetrace.improved.setup`); the loop's descent keeps the short line steps."""

    def __init__(self, geometry: ArmGeometry) -> None:
        self.geometry = geometry

    def to_safe(self, q_from_rad: np.ndarray, q_safe_rad: np.ndarray) -> np.ndarray:
        """`setup.long_joint_path`."""
        return long_joint_path(q_from_rad, q_safe_rad, self.geometry)

    def over(self, p_from_m: np.ndarray, p_to_m: np.ndarray) -> np.ndarray:
        """`setup.long_line_path`."""
        return long_line_path(p_from_m, p_to_m)


class EchoSensing:
    """A record's joint reading is the completed set point's echo (`echo.EchoArm`), really read
    at the next record after any event but a probe or band correction, and every
    verify_joints_every points (0: every point, as the baseline)."""

    def __init__(self, geometry: ArmGeometry, verify_every: int) -> None:
        self.geometry, self.verify_every = geometry, verify_every
        self.verify_next = verify_every <= 0
        self.echo: EchoArm | None = None

    def attach(self, arm: Arm) -> Arm:
        """The echoing arm around the (guarded) arm."""
        self.echo = EchoArm(arm, self.geometry, verify_every=max(self.verify_every, 1))
        return self.echo

    def joints(self, tracer: Tracer, arm: Arm) -> np.ndarray:
        """The echo (or a real read to verify it); a mismatch is a fault:joint_echo event."""
        echo = self.echo if self.echo is not None else EchoArm(arm, self.geometry)
        mismatches = echo.mismatches
        q = echo.reading(verify=self.verify_next)
        self.verify_next = self.verify_every <= 0
        if echo.mismatches > mismatches:
            tracer.event("fault:joint_echo", "the joints were not at the set point the move reply "
                         "confirmed; reading them at every point from now on")
        return q

    def noticed(self, kind: str) -> None:
        """A contact event or fault has the next record verify its joints."""
        if kind not in ("probe", "band_correction"):
            self.verify_next = True


class ImprovedState:
    """What the improved strategies of one trace share: the compliance (a calibrated one, or
    the estimate from the probe moves), the regulator, the step planner, and the normal-move
    history.

    Args:
        improved: The improved algorithm's parameters.
        compliance: The tip compliance a calibration identified (no stiffness probes are then
            made), or None to probe.
        kinematics: How set points are commanded and readings measured (the probe moves'
            displacements are measured with it from the sent set points).
        sensing: The echoing joint sensing, whose completed set points give those displacements
            in whole counts; None uses the commanded Cartesian moves.
    """

    def __init__(self, improved: ImprovedConfig, compliance: Compliance | None = None, *,
                 kinematics: CalibratedKinematics | None = None,
                 sensing: EchoSensing | None = None, probed_compliance: Compliance | None = None) -> None:
        ic = self.improved = improved
        self.kinematics, self.sensing = kinematics, sensing
        self.calibrated_compliance = compliance
        self.probed_compliance = probed_compliance
        self.compliance: Compliance | None = compliance
        self.probe_samples: list[ProbeSample] = []
        self.probe_angles: list[float] = []
        self.regulator = NormalRegulator(ic.f_desired_n, gain=ic.gain)
        self.stepper = AdaptiveStep(ic.step_min_m, ic.step_max_m, math.radians(ic.turn_per_step_deg),
                                    math.radians(ic.turn_noise_deg), ic.step_growth, ic.turn_decay,
                                    ic.f_bound_n, f_bound_relaxed_n=ic.f_bound_relaxed_n,
                                    vertical_ratio=ic.vertical_ratio, loaded_n=ic.f_guard_n,
                                    stiffness_factor=ic.stiffness_factor)
        self.n_good = np.array([1.0, 0.0])
        self.f_origin_n = improved.f_desired_n  # |F_xy| where the last step started [N]
        self.travel_since_probe = 0.0
        self._last_normal: tuple[float, int] | None = None  # (n . dp [m], tracer.xy_moves after it)

    def estimate(self, tracer: Tracer) -> Compliance:
        """The compliance estimate (the first probe made one, or the trace stopped safely)."""
        if self.compliance is None:
            tracer.stop_safely("no stiffness estimate to regulate with")
        return self.compliance

    def c_normal(self, tracer: Tracer, f_base: np.ndarray) -> float:
        """Estimated compliance along the force [m/N]."""
        return self.estimate(tracer).along(_unit(f_base), waist_angle(tracer.p_xy))

    def planning_stiffness(self, tracer: Tracer) -> np.ndarray:
        """Tip stiffness K = C^-1 (2, 2) [N/m] for the step bounds, with a safety factor while few
        normal directions have been probed (the estimate is then partly the isotropic prior)."""
        few = (self.calibrated_compliance is None
               and len(self.probe_angles) < self.improved.probe_directions_trusted)
        return self.identified_stiffness(tracer) * self.stepper.stiffness_factor * (
            self.improved.early_stiffness_factor if few else 1.0)

    def identified_stiffness(self, tracer: Tracer) -> np.ndarray:
        """K = C^-1 (2, 2) [N/m] at the set point of the calibrated (or this run's probed)
        compliance, or of the calibration's own probe moves where those found it stiffer."""
        compliance = self.estimate(tracer)
        if self.calibrated_compliance is not None:
            compliance = compliance.stiffer(self.probed_compliance)
        return np.linalg.inv(compliance.matrix_base(waist_angle(tracer.p_xy)))

    def normal_move(self, tracer: Tracer, target_xy: np.ndarray, f_base: np.ndarray,
                    n: np.ndarray) -> np.ndarray:
        """Move the set point to target_xy along the normal n; returns the new F.

        The move is kept as a stiffness sample (and the compliance refitted) if the probe was
        in contact before and after. Its displacement is the one sent: the set points rounded
        to controller counts as the controller does (a 0.15 mm probe is 3-4 counts, so rounding
        each end changes it by up to 20 %; on seed 4 the fit's force residual fell from 0.15 to
        0.10 N). The stiffness still comes out about 10 % softer than the secant compliance the
        compensation needs (0.157 against 0.146 mm/N along the normal), which only a
        calibration on a known artefact removes. It counts as a reversal (see ProbeSample) only if the
        previous move was a normal move the other way, with no other move in between.
        """
        dp = target_xy - tracer.p_xy
        last = self._last_normal
        previous = last[0] if last is not None and last[1] == tracer.xy_moves else None
        q_before = self._sent_set_point()
        tracer.move_xy(target_xy)
        q_after = self._sent_set_point()
        if q_before is not None and q_after is not None and self.kinematics is not None:
            dp = self.kinematics.measure(q_after)[:2] - self.kinematics.measure(q_before)[:2]
        f_new = tracer.read()
        dn = float(n @ dp)
        self._last_normal = (dn, tracer.xy_moves)
        in_contact = min(magnitude_xy(f_new), magnitude_xy(f_base)) > tracer.config.f_contact_min_n
        if in_contact and abs(dn) > 1e-7:
            reversal = previous is not None and previous * dn < 0.0
            self.probe_samples.append(ProbeSample(n, dp, f_new[:2] - f_base[:2],
                                                  waist_angle(tracer.p_xy), reversal))
            if self.calibrated_compliance is None:
                self._refit()
        return f_new

    def _refit(self) -> None:
        """Refit the compliance from the probe samples; a fit that is not yet a stiffness (the
        first move of a probe can read a force that has not changed, while the gear play is
        still being taken up) keeps the previous estimate until the probe's other moves come in."""
        try:
            self.compliance = fit_compliance(self.probe_samples)
        except CompensationError:
            if len(self.probe_samples) >= PROBE_MOVES:
                raise

    def _sent_set_point(self) -> np.ndarray | None:
        """The last completed set point in whole counts (5,) [rad], or None (not echoing)."""
        echo = self.sensing.echo if self.sensing is not None else None
        return echo.set_point() if echo is not None else None


class SettleHold:
    """Pure normal moves until |F| is near the desired force (after contact and spikes)."""

    def __init__(self, state: ImprovedState) -> None:
        self.state = state

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Settle after the first probe (the concave bound sizes the first step as any other)."""
        return self.settle(tracer, f_base_n)

    def hold(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """Nothing before a record: the step's normal correction holds the force."""
        return f_base_n

    def settle(self, tracer: Tracer, f_base: np.ndarray) -> np.ndarray:
        """Pure normal moves until |F| is within the tolerance of the desired force.

        Each move corrects settle_gain of the force error through the estimated compliance, at
        most probe_m, so an early, poor stiffness estimate cannot make it oscillate; it stops if
        the contact is lost (the next step regains it).
        """
        state, ic = self.state, self.state.improved
        for _ in range(ic.settle_moves):
            f_mag = magnitude_xy(f_base)
            error = ic.f_desired_n - f_mag
            if abs(error) < ic.settle_tolerance_n or f_mag <= tracer.config.f_contact_min_n:
                break
            tracer.event("band_correction")
            n = _unit(f_base)
            d = float(np.clip(ic.settle_gain * error * state.c_normal(tracer, f_base), -ic.probe_m, ic.probe_m))
            f_base = state.normal_move(tracer, tracer.p_xy + d * n, f_base, n)
        return f_base


class AdaptiveBlendedStep:
    """Adaptive right-angle step with the normal correction blended in (one move per point)."""

    def __init__(self, state: ImprovedState, hold: SettleHold) -> None:
        self.state, self.settle = state, hold

    def step(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray | Loss:
        """The step; out of contact already (a settle move lost it), a Loss along the last
        in-contact normal.

        The step and its normal correction are planned together (`adaptive.concave_step_m`):
        after a corner's force spike the correction backs off while the step goes on, so no
        settle moves are needed unless no step at all would keep a corner under the bound.
        """
        state, ic = self.state, self.state.improved
        if magnitude_xy(f_base_n) <= tracer.config.f_contact_min_n:
            n = state.n_good
            return Loss(tracer.p_xy.copy(), right_angle_step(n, 1.0), n, ic.step_min_m)
        s, tangent, press = self._plan(tracer, f_base_n)
        if state.stepper.concave_m < ic.step_min_m:
            f_base_n = self.settle.settle(tracer, f_base_n)
            if magnitude_xy(f_base_n) <= tracer.config.f_contact_min_n:
                return Loss(tracer.p_xy.copy(), right_angle_step(state.n_good, 1.0), state.n_good, ic.step_min_m)
            s, tangent, press = self._plan(tracer, f_base_n)
        n, f_mag, c_n = state.n_good, magnitude_xy(f_base_n), state.c_normal(tracer, f_base_n)
        state.f_origin_n = f_mag
        d_in = press.at(s)
        origin = tracer.p_xy.copy()
        k_identified = state.identified_stiffness(tracer)
        tracer.move_xy(origin + s * tangent + d_in * n)
        f_new = tracer.read()
        state.stepper.observe_stiffness(f_new[:2] - f_base_n[:2],
                                        k_identified @ (tracer.p_xy - origin))
        if magnitude_xy(f_new) <= tracer.config.f_contact_min_n:
            return Loss(origin, tangent, n, s)
        f_new_mag = magnitude_xy(f_new)
        turn = turn_rad(n, _unit(f_new))
        near = abs(f_mag - ic.f_desired_n) < 2.0 * ic.settle_tolerance_n
        if near and abs(turn) < state.stepper.corners.jump_rad:  # no corner, no back-off: a recession
            state.regulator.observe(f_before_n=f_mag, f_after_n=f_new_mag, c_normal_m_per_n=c_n,
                                    commanded_in_m=d_in, step_m=s)
        state.stepper.observe(turn, s)
        state.stepper.observe_force(f_new)
        state.travel_since_probe += s
        if f_new_mag > ic.f_guard_n:  # a concave corner: the next step backs off (planned)
            state.stepper.corners.alert()
        return f_new

    def _plan(self, tracer: Tracer, f_base_n: np.ndarray) -> tuple[float, np.ndarray, Press]:
        """(step [m], unit tangent (2,), the step's normal correction) from force F (3,) [N]."""
        state = self.state
        n, f_mag = _unit(f_base_n), magnitude_xy(f_base_n)
        state.n_good = n
        tangent = right_angle_step(f_base_n, 1.0)
        c_n = state.c_normal(tracer, f_base_n)
        press = replace(state.regulator.press(f_mag, c_n), curvature_per_m=state.stepper.kappa_per_m)
        k = state.planning_stiffness(tracer)
        convex = math.inf
        ic = state.improved
        if ic.convex_always or state.stepper.kappa_per_m > 0.25 / ic.probe_radius_m:  # a vertex
            convex = convex_step_m(f_mag, ic.f_desired_n - ic.convex_drop_n, float(n @ k @ n), ic.probe_radius_m - f_mag * c_n, press)
        s = state.stepper.next_m(n * f_mag, tangent, k, press=press, normal_xy=n, convex_m=convex)
        return s, tangent, press


class BoundedBisection:
    """Figure 10's bisection, each step bounded so a concave corner cannot overload the probe."""

    def __init__(self, state: ImprovedState, hold: SettleHold) -> None:
        self.state, self.settle = state, hold

    def regain(self, tracer: Tracer, loss: Loss) -> np.ndarray:
        """Bisect between the lost step and the normal; settle once contact returns if the
        force came back above f_guard (else the next step's correction regulates it).

        Each bisected step is bounded twice: from the origin (a corner there, the force of the
        last good reading, at least F_desired) and from where the lost step ended (a wall met there, no force
        yet): |K (target - here)| <= the bound, less the force the gears' play can add
        (`play_force_n`).
        """
        state, ic = self.state, self.state.improved
        state.regulator.reset()
        state.stepper.shrink()
        n, s = loss.toward_xy, loss.step_m
        # bisect from where the origin's force would have been F_desired (a loaded origin, a
        # wedge, leaves no room for even the shortest step into it)
        excess_n = max(state.f_origin_n - ic.f_desired_n, 0.0)
        origin = loss.origin_xy_m - excess_n * state.c_normal(tracer, n) * n
        direction, f_origin = loss.direction_xy, n * ic.f_desired_n
        for attempt in range(1, tracer.config.max_halvings + 1):
            direction = bisect_towards(direction, n)
            k = state.planning_stiffness(tracer)
            bound_n = max(state.stepper.bound_xy_n() - self.play_force_n(tracer, k), ic.f_desired_n)
            bound = min(concave_bound_m(f_origin, direction, k, bound_n),
                        concave_bound_m(k @ (origin - tracer.p_xy), direction, k, bound_n))
            tracer.move_xy(origin + max(min(s, bound), ic.step_min_m) * direction)
            f_new = tracer.read()
            if magnitude_xy(f_new) > tracer.config.f_contact_min_n:
                tracer.event("recovery", f"after {attempt} bisection(s)")
                state.stepper.observe(turn_rad(n, _unit(f_new)), s)
                return self.settle.settle(tracer, f_new) if magnitude_xy(f_new) > ic.f_guard_n else f_new
        return self.settle.settle(tracer, tracer.not_regained(origin, n))


    def play_force_n(self, tracer: Tracer, stiffness_xy: np.ndarray) -> float:
        """The force [N] the shoulder's and elbow's play can add when contact is regained: out
        of contact the play is free, so the ball may meet the wall up to the whole play 2b
        (b the calibrated backlash, `compensation.Compliance.backlash_m`) nearer than the loaded
        compliance says, along the radial direction: |K 2b e_r|, K (2, 2) [N/m]. 0 without a
        calibrated backlash. Two of 176 traces peaked on a regain (20.0 and 19.4 oz, the bound
        19 oz) before this allowance (part_families seeds 4242 and 31337, paper profile)."""
        compliance = self.state.calibrated_compliance
        if compliance is None or compliance.backlash_m <= 0.0:
            return 0.0
        theta1 = waist_angle(tracer.p_xy)
        radial = np.array([math.cos(theta1), math.sin(theta1)])
        return float(np.linalg.norm(stiffness_xy @ (2.0 * compliance.backlash_m * radial)))


class CompensationFinisher:
    """Stiffness probes (first contact, new normals, every probe_every_m) and, at the end, every
    point compensated for the tip compliance and put in ``result.contour`` (the recorded points
    stay in ``result.recorded``)."""

    def __init__(self, state: ImprovedState, hold: SettleHold) -> None:
        self.state, self.settle = state, hold

    def start(self, tracer: Tracer, f_base_n: np.ndarray) -> np.ndarray:
        """The first stiffness probe (none with a calibrated compliance)."""
        if self.state.calibrated_compliance is not None:
            return f_base_n
        return self.probe(tracer, f_base_n)

    def after_record(self, tracer: Tracer, point: ContourPoint, f_base_n: np.ndarray) -> np.ndarray:
        """Probe (and settle) again on a new normal direction or after enough travel."""
        if self.needs_probe(tracer, f_base_n):
            return self.settle.settle(tracer, self.probe(tracer, f_base_n))
        return f_base_n

    def probe(self, tracer: Tracer, f_base: np.ndarray) -> np.ndarray:
        """Four moves along the force measure the stiffness; returns the last F.

        Offsets +d_in, 0, -d_out, 0 along the normal round the current set point (or the other
        way round, the larger first), each at most probe_m and small enough that the force stays
        below f_guard and above 1.5 F_contact_min, so the fit straddles the working force.
        """
        state, ic = self.state, self.state.improved
        n, origin, d = _unit(f_base), tracer.p_xy.copy(), ic.probe_m
        f_mag, k = magnitude_xy(f_base), self._k_guess(tracer)
        d_in = min(d, max(ic.f_guard_n - f_mag, 0.0) / k)
        d_out = min(d, max(f_mag - 1.5 * tracer.config.f_contact_min_n, 0.0) / k)
        offsets = (d_in, 0.0, -d_out, 0.0) if d_in >= d_out else (-d_out, 0.0, d_in, 0.0)
        for offset in offsets:
            f_base = state.normal_move(tracer, origin + offset * n, f_base, n)
        if state.compliance is None:
            tracer.stop_safely("the stiffness probe lost contact; no stiffness to compensate with")
        state.probe_angles.append(self._normal_angle(tracer, n))
        state.travel_since_probe = 0.0
        k_n = 1e-3 / state.compliance.along(n, waist_angle(tracer.p_xy))
        tracer.event("probe", f"k along n {k_n:.2f} N/mm")
        return f_base

    def _k_guess(self, tracer: Tracer) -> float:
        """Stiffness for planning the first probe [N/m]: the estimate, else one the approach bounds.

        Before any probe the last approach step (approach_step_m) raised the force from below
        F_contact_min to |F|, so k >= (|F| - F_contact_min) / approach_step_m; twice that is used.
        """
        if self.state.compliance is not None:
            return self.state.compliance.stiffness_max_n_per_m()
        return 2.0 * self.state.improved.f_desired_n / tracer.config.approach_step_m

    def _normal_angle(self, tracer: Tracer, n: np.ndarray) -> float:
        """Normal direction in the radial frame, modulo pi [rad]."""
        return (math.atan2(n[1], n[0]) - waist_angle(tracer.p_xy)) % math.pi

    def needs_probe(self, tracer: Tracer, f_base: np.ndarray) -> bool:
        """A normal unlike every probed one, or enough travel since the last probe; never with a
        calibrated compliance."""
        state = self.state
        if state.calibrated_compliance is not None:
            return False
        a = self._normal_angle(tracer, _unit(f_base))
        gaps = [min(abs(a - b), math.pi - abs(a - b)) for b in state.probe_angles]
        return (min(gaps) > math.radians(state.improved.probe_new_direction_deg)
                or state.travel_since_probe > state.improved.probe_every_m)

    def finish(self, result: TraceResult) -> None:
        """Compensate every recorded point with the final compliance estimate (the contour's
        status kept); the estimate goes into ``result.extras["compliance"]``."""
        recorded, compliance = result.contour, self.state.compliance
        result.extras.update(compliance=compliance.as_dict() if compliance is not None else None,
                             probes=result.events["probe"], compensated=False)
        if compliance is None or not len(recorded):
            return
        result.extras["compensated"] = True
        xy = compensate(recorded.p_base_m[:, :2], recorded.f_base_n[:, :2], compliance)
        points = [ContourPoint(q_rad=p.q_rad, p_base_m=np.array([*xy[i], p.p_base_m[2]]),
                               f_base_n=p.f_base_n, t_s=p.t_s) for i, p in enumerate(recorded.points)]
        result.recorded, result.contour = recorded, Contour(points, status=recorded.status)


def improved_algorithm(*, geometry: ArmGeometry,
                       calibration: ArmGeometry | GearTrains | None = None,
                       compliance: Compliance | None = None, config: TraceConfig = PAPER_CONFIG,
                       improved: ImprovedConfig = IMPROVED_CONFIG,
                       probed_compliance: Compliance | None = None) -> Algorithm:
    """The improved algorithm for one trace.

    Args:
        geometry: The nominal geometry (the controller's angle units).
        calibration: The calibrated gear trains (or a calibrated geometry alone), or None for
            nominal.
        compliance: The tip compliance a calibration identified: used for the compensation and
            the step bounds, and no stiffness probes are made; None probes as usual.
        config: The loop's parameters (the paper's, with the approach step of ``improved``).
        improved: The improved algorithm's own parameters.
        probed_compliance: What the calibration's probe moves measured (incremental, at rest);
            where it is stiffer than the calibrated compliance, the step bounds use it.
    """
    config = replace(config, approach_step_m=improved.approach_step_m)
    kinematics = CalibratedKinematics(geometry, calibration)
    sensing = EchoSensing(geometry, improved.verify_joints_every)
    state = ImprovedState(improved, compliance, kinematics=kinematics, sensing=sensing,
                          probed_compliance=probed_compliance)
    hold = SettleHold(state)
    return Algorithm(name="improved", config=config, kinematics=kinematics, hold=hold,
                     stepper=AdaptiveBlendedStep(state, hold), loss=BoundedBisection(state, hold),
                     finisher=CompensationFinisher(state, hold), setup=LongSetupMoves(geometry),
                     sensing=sensing)


@dataclass
class ImprovedResult(TraceResult):
    """A TraceResult with ``contour`` the points as recorded, plus what compensation adds.

    Attributes:
        compensated: The contour with each point's p_base_m the compensated probe centre.
        compliance: The tip compliance estimated from this run's probe moves.
        probe_samples: The probe moves.
    """

    compensated: Contour | None = None
    compliance: Compliance | None = None
    probe_samples: list[ProbeSample] = field(default_factory=list)


def trace_improved(arm: Arm, sensor: ForceSensor, clock: Clock, *, start_xy_m: ArrayLike,
                   approach_dir_xy: ArrayLike, config: TraceConfig = PAPER_CONFIG,
                   geometry: ArmGeometry,
                   improved: ImprovedConfig = IMPROVED_CONFIG,
                   calibration: ArmGeometry | GearTrains | None = None,
                   compliance: Compliance | None = None, on_point: PointSink | None = None, on_event: EventSink | None = None,
                   should_abort: Callable[[], bool] | None = None) -> ImprovedResult:
    """Run the improved TRACE (arguments as `forcetrace.tracing.paper.trace`, plus these).

    Args:
        improved: The improved algorithm's parameters.
        calibration: The calibrated gear trains (`forcetrace.improved.calibration`), a calibrated
            geometry alone, or None for nominal.
        compliance: The tip compliance a calibration identified: used for the compensation and
            the step bounds, and no stiffness probes are made; None probes as usual.

    Returns:
        The result; ``contour`` holds the calibrated rigid-arm points as recorded,
        ``compensated`` the compensated probe-centre points, ``compliance`` the estimate.
    """
    algorithm = improved_algorithm(geometry=geometry, calibration=calibration, compliance=compliance,
                                   config=config, improved=improved)
    result = run_algorithm(algorithm, arm, sensor, clock,
                           start_xy_m=np.asarray(start_xy_m, dtype=float),
                           approach_dir_xy=np.asarray(approach_dir_xy, dtype=float),
                           on_point=on_point, on_event=on_event, should_abort=should_abort)
    finisher = algorithm.finisher
    state = finisher.state if isinstance(finisher, CompensationFinisher) else None
    values = {f.name: getattr(result, f.name) for f in fields(TraceResult)}
    values.update(contour=result.as_recorded, recorded=None)
    return ImprovedResult(**values, compensated=result.contour if result.recorded is not None else None,
                          compliance=state.compliance if state else None,
                          probe_samples=state.probe_samples if state else [])
