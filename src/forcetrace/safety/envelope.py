"""The safety envelope: every joint set point is checked against it before it is sent.

Checks (each names itself and its limit when it refuses a set point):
    * joint limits: ArmGeometry.lower_rad <= q <= upper_rad;
    * table clearance: the probe ball's lowest point (nominal forward kinematics, eqs 11-14, of
      the ball centre minus its radius) at least `table_margin_m` above the table top z = 0, at
      the set point and along the joint-space segment from the previous one (the controller
      drives each joint as a step, so the tip does not go straight); the elbow too;
    * workspace: horizontal distance of the ball centre from the waist axis and its height;
    * step length: nominal tip displacement from the previous set point. Long moves must be
      broken up by the caller (`forcetrace.motion`, `forcetrace.shell.stepped`).

A segment that starts outside the clearance (after a power-up, say) may still rise out of it:
only going lower than both the clearance and the segment's start is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrace.errors import SafetyViolation
from forcetrace.kinematics import DEFAULT_GEOMETRY, ArmGeometry, forward
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N

SWEEP_SAMPLE_RAD = float(np.radians(0.5))
"""Joint-space spacing of the samples checked along a segment [rad]."""


@dataclass(frozen=True)
class Envelope:
    """The limits every set point must respect.

    Attributes:
        probe_radius_m: Radius of the probe ball [m] (its centre is what kinematics gives).
        table_margin_m: Least gap between the ball's lowest point and the table top z = 0 [m]
            (the tracing height 20 mm of the centre leaves 17 mm with a 3 mm ball).
        r_min_m, r_max_m: Horizontal distance of the ball centre from the waist axis [m]
            (r_max admits the stretched-out software zero, 0.44 m with the default geometry).
        z_max_m: Highest ball centre [m].
        max_step_m: Longest nominal tip displacement between consecutive set points [m]; a 5 deg
            joint step (`forcetrace.motion.MAX_JOINT_STEP_RAD`) moves the tip at most 0.44 m x
            5 deg = 38 mm, tracing steps are below 1 mm.
        joint_tolerance_rad: Slack on the joint limits for rounding [rad] (one controller unit).
        f_watchdog_n: The force watchdog's limit on |F_xy| [N]: F_jam (15 oz) + 12 oz = 27 oz,
            above the 22 oz a clean trace reaches on a corner and below the 40 oz at which the
            simulated drives saturate (jam).
    """

    probe_radius_m: float = 0.003
    table_margin_m: float = 0.005
    r_min_m: float = 0.10
    r_max_m: float = 0.445
    z_max_m: float = 0.30
    max_step_m: float = 0.040
    joint_tolerance_rad: float = float(np.radians(0.01))
    f_watchdog_n: float = DEFAULT_WATCHDOG_N

    @classmethod
    def for_probe(cls, probe_radius_m: float, **overrides) -> Envelope:
        """The default envelope for a probe ball of the given radius [m]."""
        return cls(probe_radius_m=float(probe_radius_m), **overrides)

    @property
    def z_min_m(self) -> float:
        """Lowest allowed ball-centre height [m]: radius plus margin above the table top."""
        return self.probe_radius_m + self.table_margin_m


DEFAULT_ENVELOPE = Envelope()


def check_set_point(envelope: Envelope, q_rad: np.ndarray, q_prev_rad: np.ndarray | None, *,
                    geometry: ArmGeometry = DEFAULT_GEOMETRY) -> None:
    """Raise SafetyViolation if the set point q, reached from q_prev, leaves the envelope.

    Args:
        envelope: The limits.
        q_rad: The set point to send, shape (5,), in [rad] (equation angles).
        q_prev_rad: The previous set point (or the joint reading), shape (5,), in [rad]; None
            skips the segment and step checks.
        geometry: Nominal geometry (forward kinematics, joint limits).
    """
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        raise SafetyViolation("set point", f"need five finite joint angles, got {q!r}")
    _check_joints(envelope, q, geometry)
    p = forward(q, geometry)
    _check_point(envelope, p)
    _check_elbow(envelope, q, geometry)
    if q_prev_rad is not None:
        q_prev = np.asarray(q_prev_rad, dtype=float)
        _check_step(envelope, p, forward(q_prev, geometry))
        _check_sweep(envelope, q_prev, q, geometry)


def _check_joints(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    tol = envelope.joint_tolerance_rad
    low, high = np.asarray(g.lower_rad) - tol, np.asarray(g.upper_rad) + tol
    bad = np.flatnonzero((q < low) | (q > high))
    if bad.size:
        i = int(bad[0])
        raise SafetyViolation("joint limit", f"theta{i + 1} = {np.degrees(q[i]):.2f} deg",
                              limit=f"{np.degrees(g.lower_rad[i]):.1f}..{np.degrees(g.upper_rad[i]):.1f} deg")


def _check_point(envelope: Envelope, p: np.ndarray) -> None:
    """Table clearance, workspace radius and height of the ball centre p (3,) [m]."""
    if p[2] < envelope.z_min_m - 1e-9:
        raise SafetyViolation("table clearance", f"ball bottom {1e3 * (p[2] - envelope.probe_radius_m):.1f} mm "
                              f"above the table at {_mm(p)}", limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")
    radius = float(np.hypot(p[0], p[1]))
    if not envelope.r_min_m <= radius <= envelope.r_max_m:
        raise SafetyViolation("workspace radius", f"{1e3 * radius:.1f} mm from the waist axis at {_mm(p)}",
                              limit=f"{1e3 * envelope.r_min_m:.0f}..{1e3 * envelope.r_max_m:.0f} mm")
    if p[2] > envelope.z_max_m:
        raise SafetyViolation("workspace height", f"ball centre at z = {1e3 * p[2]:.1f} mm",
                              limit=f"<= {1e3 * envelope.z_max_m:.0f} mm")


def _check_elbow(envelope: Envelope, q: np.ndarray, g: ArmGeometry) -> None:
    z_elbow = g.l1 + g.l2 * np.sin(q[1])
    if z_elbow < envelope.table_margin_m:
        raise SafetyViolation("table clearance", f"elbow at z = {1e3 * z_elbow:.1f} mm",
                              limit=f">= {1e3 * envelope.table_margin_m:.1f} mm")


def _check_step(envelope: Envelope, p: np.ndarray, p_prev: np.ndarray) -> None:
    step = float(np.linalg.norm(p - p_prev))
    if step > envelope.max_step_m:
        raise SafetyViolation("step length", f"{1e3 * step:.1f} mm from {_mm(p_prev)} to {_mm(p)}; "
                              "break long moves into short set points",
                              limit=f"<= {1e3 * envelope.max_step_m:.1f} mm")


def _check_sweep(envelope: Envelope, q_prev: np.ndarray, q: np.ndarray, g: ArmGeometry) -> None:
    """Samples of the joint-space segment must not dip below the clearance (or below its start)."""
    n = int(np.ceil(np.max(np.abs(q - q_prev)) / SWEEP_SAMPLE_RAD))
    if n < 2:
        return
    z = forward(q_prev + np.outer(np.arange(1, n) / n, q - q_prev), g)[:, 2]
    floor = min(envelope.z_min_m, float(forward(q_prev, g)[2]))
    if z.min() < floor - 1e-9:
        raise SafetyViolation("table clearance", f"the move from {_mm(forward(q_prev, g))} sweeps the ball "
                              f"down to z = {1e3 * z.min():.1f} mm", limit=f">= {1e3 * envelope.z_min_m:.1f} mm centre")


def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{1e3 * v:.1f}" for v in p) + ") mm"
