#!/usr/bin/env python3
"""How far one `MJ` (a per-joint step input) takes the probe off the straight line.

    PYTHONPATH=src python benchmarks/step_input_path.py

On the simulated workstation (ideal profile, seed 0, an empty force table) the arm goes to SAFE
(0.22, 0, 0.09) m, then one set point is sent for each target; the true probe-centre path of
that move is recorded every control period. Prints, per target: the path's largest distance
from the straight segment [mm], its lowest z [mm] (the table top is z = 0, the probe ball's
radius 3 mm) and where it ended [mm]. docs/protocol.md (section 1, "Moving the arm") cites it.
"""

from __future__ import annotations

import numpy as np

from forcetrace.arm.kinematics import inverse
from forcetrace.sim import Workstation

SAFE_M = np.array([0.22, 0.0, 0.09])
TARGETS_M = ([0.26, 0.0, 0.02], [0.30, 0.0, 0.02], [0.36, 0.06, 0.02], [0.30, 0.0, 0.05])


def main() -> None:
    with Workstation.from_profile("ideal", shape=None, seed=0) as ws:
        arm, geometry = ws.arm, ws.nominal_geometry
        arm.record_path = True
        print(f"{'target [mm]':>22} {'off the line [mm]':>18} {'lowest z [mm]':>14} {'end [mm]':>22}")
        for target in TARGETS_M:
            arm.move(inverse(SAFE_M, geometry))
            arm.move(inverse(np.array(target), geometry))
            path = np.asarray(arm.last_path_m)
            start, end = path[0], np.array(target)
            along = end - start
            t = np.clip(((path - start) @ along) / (along @ along), 0.0, 1.0)
            off = np.linalg.norm(path - (start + t[:, None] * along), axis=1)
            print(f"{str([round(1e3 * v) for v in target]):>22} {1e3 * off.max():18.1f} "
                  f"{1e3 * path[:, 2].min():14.1f} {str(np.round(1e3 * path[-1], 1).tolist()):>22}")


if __name__ == "__main__":
    main()
