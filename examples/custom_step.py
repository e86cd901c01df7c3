"""A tracing-algorithm plug-in: the paper's algorithm with a longer step on straight stretches.

The paper moves a fixed dr at a right angle to the force (eqs 72-75). Here dr grows by
GROWTH per point, up to MAX_FACTOR times the paper's, while the force direction stays within
STRAIGHT_DEG of the previous point's, and falls back to the paper's dr as soon as it turns
(a corner). Everything else is the paper's: band hold, bisection, recoveries, stopping circle.

    forcetrace trace --shape square --algorithm examples/custom_step.py:make_algorithm --json
    forcetrace trace --shape square --algorithm "examples/custom_step.py:make_algorithm?growth=1.5&max_factor=3" --json
    python benchmarks/trace_suite.py --algorithm examples/custom_step.py:make_algorithm

The factory gets an `AlgorithmSetup` (nominal geometry, the loop's config, a calibration or
None) and returns an `Algorithm`; the run puts it behind the same safety envelope, force
watchdog and recording as the built-in ones.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from forcetrace.tracing.paper import RightAngleStep, magnitude_xy, paper_algorithm
from forcetrace.tracing.strategies import Algorithm, AlgorithmSetup, Tracer

GROWTH = 1.25
"""Ratio of consecutive steps on a straight stretch."""

MAX_FACTOR = 2.5
"""Longest step, in units of the paper's dr (config.step_m)."""

STRAIGHT_DEG = 4.0
"""Turn of the force direction per point still counted as straight [deg] (above the noise)."""


class LongerOnStraights(RightAngleStep):
    """The paper's right-angle step with the step length rule replaced."""

    def __init__(self, *, growth: float = GROWTH, max_factor: float = MAX_FACTOR) -> None:
        self.growth, self.max_factor = growth, max_factor
        self.factor = 1.0
        self.n_last: np.ndarray | None = None

    def step_length_m(self, tracer: Tracer, f_base_n: np.ndarray) -> float:
        """dr [m]: grows on straight stretches, the paper's after a turn."""
        n = f_base_n[:2] / magnitude_xy(f_base_n)
        straight = self.n_last is not None and float(n @ self.n_last) >= math.cos(math.radians(STRAIGHT_DEG))
        self.factor = min(self.factor * self.growth, self.max_factor) if straight else 1.0
        self.n_last = n
        return tracer.config.step_m * self.factor


def make_algorithm(setup: AlgorithmSetup) -> Algorithm:
    """The plug-in's factory: the paper's algorithm with `LongerOnStraights` as its stepper;
    ``?growth=G&max_factor=M`` on the command line (`setup.params`) set its two numbers."""
    paper = paper_algorithm(geometry=setup.geometry, config=setup.config)
    stepper = LongerOnStraights(growth=float(setup.params.get("growth", GROWTH)),
                                max_factor=float(setup.params.get("max_factor", MAX_FACTOR)))
    return replace(paper, name="custom-step", stepper=stepper)
