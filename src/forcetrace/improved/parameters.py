"""`ImprovedConfig`: the improved algorithm's own parameters (the loop's are `TraceConfig`)."""

from __future__ import annotations

from dataclasses import dataclass

from forcetrace.units import ozf_to_newtons


@dataclass(frozen=True)
class ImprovedConfig:
    """Parameters of the improved algorithm (the paper's TraceConfig supplies the rest).

    Attributes:
        f_desired_n: Desired contact force [N]: 9 oz, under the paper's desired 10 oz
            ("experimentally found to be 10 ounces"); compensation removes its shrink, and the
            lower force leaves a step into a concave corner more of the way to f_bound (its
            force can grow by sqrt(f_bound^2 - F^2), F the force it starts from), with the
            force still 4 oz above F_contact_min (a convex drop of convex_drop_n leaves 1 oz).
            9.5 oz left one gear of 44 random parts at 20.2 oz and another at 0.504 of the
            paper's time (part_families seeds 2026 and 9001, arm seeds 4 and 11, after the
            three-place calibration); 9 oz: at most 19.0 oz and 0.49, rms at most 0.028 mm
            (seed 100: 20.3 -> 18.5 oz, 0.49 -> 0.47).
        f_guard_n: A regained contact above this is settled by pure normal moves before the
            next step, and the probe moves stay under it [N] (18.5 oz); after a step, a corner's
            spike is backed off by the next step's planned normal correction instead.
        f_bound_n: Bound on |F| (3-D) after a concave corner [N]: 19 oz, so that the improved
            algorithm's peaks on concave parts stay under 20 oz with the sensor's noise. Every
            step is planned for it (`adaptive.concave_step_m`): on parts nobody tuned for
            (gears, crosses, slots, stars) a concave corner can come at any step, and the corner
            watch's relaxed 25 oz let the ones it did not foresee reach 21.5-23.6 oz.
        f_bound_relaxed_n: The bound where `adaptive.CornerWatch` sees no corner coming [N];
            None (the default) plans every step for f_bound_n.
        vertical_ratio: Prior of |F_z| / |F_xy| at a corner (friction of a wedged ball; measured
            up to 0.26 on gears): the horizontal bound is f_bound / sqrt(1 + r^2).
        stiffness_factor: Prior factor on the identified stiffness for the concave bound (a
            wedged ball meets up to 1.22 times the calibrated stiffness on the paper profile);
            raised by what the steps show (`adaptive.AdaptiveStep.observe_stiffness`).
        convex_drop_n: Largest force drop below f_desired a convex corner met at a step's start
            may cause (`adaptive.convex_step_m`) [N]: 3 oz, above F_contact_min.
        probe_radius_m: The probe ball's radius [m]: its centre rounds a convex vertex on an arc
            this tight (less its compression).
        convex_always: Bound every step for a convex corner at its start; False (default) only
            while the force direction turns faster than a quarter of the tightest arc's rate, 1/4
            of 1/probe_radius (a vertex being rounded; gentle curves are followed by the press's
            curvature term, and a first vertex met unforeseen may lose contact, which the
            bisection regains).
        step_min_m, step_max_m: Step length limits [m].
        turn_per_step_deg: Largest convex turn of the force direction per step [deg]: 20 deg,
            about 0.9 mm round a sharp convex corner (a 3 mm ball's path); the convex bound is
            usually shorter.
        turn_noise_deg: Turn per step explained by sensor noise (about 3 sigma of the direction
            noise at the desired force), not counted as curvature [deg].
        step_growth: Ratio by which the step limit grows each step after a contact loss.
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
        approach_step_m: Approach increment [m] (the paper's 0.6 mm): the force before the
            contact step can be just under F_contact_min (5 oz), so one step adds up to
            k x step: 0.6 mm x 6.5-7.6 N/mm took the first contact to 19-20 oz; 0.45 mm keeps
            it under 17 oz for about 1 s more per trace.
    """

    f_desired_n: float = float(ozf_to_newtons(9.0))
    f_guard_n: float = float(ozf_to_newtons(18.5))
    f_bound_n: float = float(ozf_to_newtons(19.0))
    f_bound_relaxed_n: float | None = None
    vertical_ratio: float = 0.3
    stiffness_factor: float = 1.15
    convex_drop_n: float = float(ozf_to_newtons(3.0))
    probe_radius_m: float = 0.003
    convex_always: bool = False
    step_min_m: float = 0.0002
    step_max_m: float = 0.0012
    turn_per_step_deg: float = 20.0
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
    approach_step_m: float = 0.00045


IMPROVED_CONFIG = ImprovedConfig()

NNK_ECCENTRIC_STAGE_TURNS = (24, 18, 18, 12, 12)
"""Turns of each joint's intermediate gear stage per turn of the joint, waist to wrist roll: the
NNK manual's gear train (the ratio of each joint's output gear to the intermediate stage's, from
the tooth counts). Design data, not a measurement: the calibration takes it as given and fits
only each stage's eccentricity (amplitude and phase, `forcetrace.improved.gear_trains`)."""
