"""The `improved` algorithm (issue 7, beyond the paper): compliance and probe-radius compensation,
kinematic calibration from a known artefact, blended force regulation, adaptive step.

The paper's algorithm (`forcetrace.tracing.paper`) stays the `paper` baseline; this one is measured
against it on the same runs (benchmarks/compare.py).
"""

from forcetrace.improved.algorithm import ImprovedResult, trace_improved
from forcetrace.improved.parameters import IMPROVED_CONFIG, ImprovedConfig

__all__ = ["IMPROVED_CONFIG", "ImprovedConfig", "ImprovedResult", "trace_improved"]
