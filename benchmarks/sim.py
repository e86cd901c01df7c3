"""Benchmark and characterise the MuJoCo workstation: real-time factors and stiffnesses.

Run: PYTHONPATH=src python benchmarks/sim.py [--moves N]

Prints, per profile: the real-time factor (workstation seconds per wall second) of free
physics stepping and of the controller in the loop (0.5 mm moves along a wall in contact), the
tip stiffness radially (x) and tangentially (y) with the stiff probe (drive trains alone), the
effective stiffness K of eq 77 with either probe, and the shoulder's 2-degree step time with
the arm near and far. Stiffnesses are measured as a user would: force change over commanded
set-point change, against the square's faces at the reference pose x = 0.27-0.30 m, z = 0.02 m.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from forcetrace.errors import ControllerLocked
from forcetrace.shapes import load_shape
from forcetrace.sim import PROFILE_NAMES, Workstation
from forcetrace.sim.compliance import stiffness_along_n_per_m, tip_compliance_m_per_n
from forcetrace.sim.wallpush import find_contact, go_near, point_q, push

SQUARE = load_shape("square")
X_WALL, Y_WALL = np.array([0.270, 0.0, 0.02]), np.array([0.30, -0.030, 0.02])


def free_rtf(ws, steps: int = 20000) -> float:
    """Workstation seconds per wall second of bare mj_step (the arm slewing, no contact)."""
    ws.plant.data.ctrl[:] = ws.plant.motor_rad() + 0.3
    start = time.perf_counter()
    mujoco.mj_step(ws.model, ws.data, steps)
    return steps * ws.model.opt.timestep / (time.perf_counter() - start)


def contact_rtf(ws, moves: int) -> tuple[float, float, int]:
    """Real-time factor of 0.5 mm moves along the square's x face, pressed 0.2 mm in.

    Returns:
        (real-time factor, mean workstation time per move [s], lock-ups).
    """
    go_near(ws, X_WALL, [-1, 0, 0])
    contact = find_contact(ws, X_WALL, [1, 0, 0])
    t0, wall, locks = ws.clock.now(), time.perf_counter(), 0
    for y in np.arange(moves) * 5e-4 - 0.02:
        try:
            ws.arm.move(point_q(ws, [contact[0] + 2e-4, y, 0.02]))
            ws.sensor.read()
        except ControllerLocked:
            locks += 1
            ws.arm.reset()
    elapsed = ws.clock.now() - t0
    return elapsed / (time.perf_counter() - wall), elapsed / moves, locks


def wall_stiffness(ws, start, direction, distances) -> str:
    """Measured and predicted stiffness along direction pushing into a square face [N/mm]."""
    go_near(ws, start, -np.asarray(direction, dtype=float))
    contact = find_contact(ws, start, direction, step_m=2e-5)
    predicted = stiffness_along_n_per_m(tip_compliance_m_per_n(ws.plant, ws.profile), direction)
    try:
        measured = f"{push(ws, contact, direction, distances).stiffness_n_per_m() / 1e3:.1f}"
    except (ControllerLocked, TypeError, ValueError):
        measured = "jams (one controller unit exceeds F_jam_max)"
    return f"{measured} N/mm (predicted {predicted / 1e3:.1f})"


def shoulder_step_s(ws, reach_m: float) -> float:
    """Workstation time of a 2-degree shoulder step from (reach, -0.15, 0.1) [s]."""
    q = point_q(ws, [reach_m, -0.15, 0.1])
    ws.arm.move(q)
    start = ws.clock.now()
    ws.arm.move(q + np.radians([0, 2.0, 0, 0, 0]))
    return ws.clock.now() - start


def opened(profile: str, probe: str | None = None) -> Workstation:
    """An entered workstation with the sensor initialised and biased."""
    ws = Workstation.from_profile(profile, shape=SQUARE, probe=probe, seed=1).__enter__()
    ws.sensor.initialise()
    ws.sensor.bias()
    return ws


def characterise(profile: str, moves: int) -> None:
    """Print one profile's figures."""
    ws = opened(profile)
    rtf, per_move, locks = contact_rtf(ws, moves)
    print(f"[{profile}] free stepping RTF {free_rtf(opened(profile)):.0f}x; controller in the loop "
          f"RTF {rtf:.0f}x ({moves} moves of 0.5 mm in contact, {per_move * 1e3:.0f} ms each, "
          f"{locks} lock-ups)")
    pushes = {"compliant": (np.arange(0.0, 3.1e-4, 5e-5),) * 2,
              "stiff": (np.arange(0.0, 1.6e-4, 5e-5), np.array([0.0, 5e-5, 7e-5]))}
    for probe, (dx, dy) in pushes.items():
        kx = wall_stiffness(opened(profile, probe), X_WALL, [1, 0, 0], dx)
        ky = wall_stiffness(opened(profile, probe), Y_WALL, [0, 1, 0], dy)
        print(f"[{profile}] {probe:9s} probe: K radial (x) {kx}; K tangential (y) {ky}")
    near, far = shoulder_step_s(ws, 0.20), shoulder_step_s(ws, 0.40)
    print(f"[{profile}] shoulder 2-deg step: near (R 0.20 m) {near * 1e3:.0f} ms, far (R 0.40 m) "
          f"{far * 1e3:.0f} ms (incl. {sum(ws.profile.move_bytes) / ws.profile.serial_bytes_per_s * 1e3:.0f} ms serial)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=80, help="moves in contact (default 80)")
    args = parser.parse_args()
    for profile in PROFILE_NAMES:
        characterise(profile, args.moves)


if __name__ == "__main__":
    main()
