"""An operator's start on or inside the part: the probe comes down on the part (or against its
side), moves the start back, finds the edge in fine steps and traces; the first contact stays
within the band instead of a step past it."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrace.algorithms import resolve
from forcetrace.shapes import shape_from_outline
from forcetrace.shapes.primitives import circle_outline
from forcetrace.sim import Workstation
from forcetrace.tracing.approach import approach_from
from forcetrace.tracing.pipeline import Sinks, run
from forcetrace.tracing.strategies import AlgorithmSetup
from forcetrace.units import newtons_to_ozf

pytestmark = pytest.mark.slow

DISC = shape_from_outline("disc", circle_outline(0.006))


def _trace_from(start_xy, toward=(1.0, 0.0)):
    """Trace the disc from an operator's start: (metrics, event kinds, first point's |F| [oz])."""
    events: list[str] = []
    with Workstation.from_profile("ideal", shape=DISC, seed=0) as ws:
        approach = approach_from(start_xy, toward, table_origin_m=ws.table_origin_m)
        algorithm = resolve("paper").build(AlgorithmSetup(geometry=ws.nominal_geometry))
        outcome = run(ws, algorithm, approach, Sinks(on_event=lambda kind, t, detail: events.append(kind)))
    first = outcome.result.contour.points[0].f_base_n
    return outcome.metrics, events, float(newtons_to_ozf(np.hypot(first[0], first[1])))


@pytest.mark.parametrize("start_xy", [(0.302, 0.001),     # inside the disc: comes down on its top
                                      (0.2922, 0.0)])     # the ball 0.2 mm over its edge
def test_a_start_on_the_part_backs_off_finds_the_edge_and_closes(start_xy):
    metrics, events, first_force = _trace_from(start_xy)
    assert metrics["closed"] and not metrics["stopped_safely"], metrics["message"]
    assert "start_on_part" in events and events.index("start_on_part") < events.index("contact")
    # each press on the top (the drives stalled on it) is counted as a jam, nothing else is a fault
    assert metrics["jams"] <= events.count("start_on_part") and metrics["faults_detected"] == {}
    # max_force_oz counts the press on the top (|F| in 3-D, the jam); the approach's first
    # contact, in fine steps, stays inside the band:
    assert first_force < 15.0
