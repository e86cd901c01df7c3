"""Pushing the probe into a wall by set-point steps: how a user measures the tip's stiffness.

Used by the tests and `benchmarks/sim.py`: step the set point along a direction, read the force
along it; the slope of force over commanded distance is the effective stiffness K of eq 77, and
the commanded minus the true ball position is the hidden (drive and probe) deflection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcetrace.arm.kinematics import inverse


@dataclass(frozen=True)
class Push:
    """Samples of a push, one per set point.

    Attributes:
        commanded_m: Commanded ball position along the push direction, (n,) [m] (the quantised
            controller set point through the nominal kinematics, tool tilt included).
        force_n: Force on the object along the direction, (n,) [N].
        deflection_m: Commanded minus true ball position along the direction, (n,) [m].
    """

    commanded_m: np.ndarray
    force_n: np.ndarray
    deflection_m: np.ndarray

    def stiffness_n_per_m(self, *, min_force_n: float = 0.5) -> float:
        """Slope of force over commanded position [N/m], over the samples in contact."""
        inside = self.force_n > min_force_n
        return float(np.polyfit(self.commanded_m[inside], self.force_n[inside], 1)[0])


def tool_tip_m(q: ArrayLike, geometry) -> np.ndarray:
    """Tip position (3,) [m] for joint angles q (5,) [rad] WITHOUT assuming the tracing pose.

    Eqs 11-14 with the tool tilted by theta234 (a quantised set point leaves it up to a unit or
    two off vertical, 0.03 mm at the tip with l5 = 0.12 m); the roll does not move the tip.
    """
    q = np.asarray(q, dtype=float)
    t1, t2, t23 = q[0], q[1], q[1] + q[2]
    t234 = t23 + q[3]
    g = geometry
    radius = g.l2 * np.cos(t2) + g.l3 * np.cos(t23) + g.l4 * np.cos(t234) + g.l5 * np.sin(t234)
    height = g.l1 + g.l2 * np.sin(t2) + g.l3 * np.sin(t23) + g.l4 * np.sin(t234) - g.l5 * np.cos(t234)
    return np.array([radius * np.cos(t1), radius * np.sin(t1), height])


def point_q(ws, p_base_m: ArrayLike) -> np.ndarray:
    """Equation angles (5,) [rad] that put the nominal tip at p_base_m (3,) [m]."""
    return inverse(np.asarray([p_base_m], dtype=float), ws.nominal_geometry)[0]


SAFE_Z_M = 0.08
"""Height [m] at which the probe clears every object (prisms are 0.04 m tall)."""


def go_near(ws, p_base_m: ArrayLike, outward: ArrayLike, *, clearance_m: float = 0.02,
            step_m: float = 0.002, descent_step_m: float = 0.01) -> None:
    """Bring the probe safely to p_base_m (3,) [m] from outside, along `outward` (3,) reversed.

    Lifts to SAFE_Z_M, moves above a point clearance_m outward of the target, descends by
    descent_step_m, then closes in by step_m [m]. Step inputs take curved paths (each joint
    slews on its own): a 70 mm descent in one move strays about 15 mm sideways, a 10 mm step
    about 4 mm, a 2 mm step under 1 mm.
    """
    p = np.asarray(p_base_m, dtype=float)
    u = np.asarray(outward, dtype=float) / np.linalg.norm(outward)
    tip = ws.tip_true_base_m()
    start = p + clearance_m * u
    lift = [[tip[0], tip[1], SAFE_Z_M]] if tip[2] < SAFE_Z_M else []
    descent = [[start[0], start[1], z] for z in np.arange(SAFE_Z_M, p[2], -descent_step_m)]
    closing = [p + s * u for s in np.arange(clearance_m, -1e-12, -step_m)]
    for waypoint in [*lift, *descent, *closing]:
        ws.arm.move(point_q(ws, waypoint))


def find_contact(ws, start_m: ArrayLike, direction: ArrayLike, *, step_m: float = 5e-5,
                 threshold_n: float = 0.3, max_m: float = 0.02) -> np.ndarray:
    """Step from start_m (3,) along direction (3,) until the force along it exceeds threshold_n.

    Returns:
        The first set point in contact, (3,) [m] in the base frame.
    """
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    for s in np.arange(0.0, max_m, step_m):
        p = np.asarray(start_m, dtype=float) + s * u
        ws.arm.move(point_q(ws, p))
        if _force_along(ws, u) > threshold_n:
            return p
    raise RuntimeError(f"no contact within {max_m} m of {start_m!r} along {u}")


def push(ws, contact_m: ArrayLike, direction: ArrayLike, distances_m: ArrayLike) -> Push:
    """Set points at contact_m + d * direction for each d; record force and deflection."""
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    rows = []
    for d in np.asarray(distances_m, dtype=float):
        q = point_q(ws, np.asarray(contact_m, dtype=float) + d * u)
        ws.arm.move(q)
        sent = ws.nominal_geometry.from_controller(ws.nominal_geometry.to_controller(q))
        commanded = tool_tip_m(sent, ws.nominal_geometry)
        rows.append((commanded @ u, _force_along(ws, u), (commanded - ws.tip_true_base_m()) @ u))
    return Push(*(np.array(column) for column in zip(*rows)))


def _force_along(ws, u: np.ndarray) -> float:
    """Sensor force along u (base frame) [N]."""
    return float((ws.sensor.R_base_sensor @ ws.sensor.read().force) @ u)
