"""The analysis figure: what a student reads next to the paper's Figures 13-15.

Three panels along the recorded path: the signed deviation after the rigid fit with its broad
low-pass (parametric distortion); the jagged high-pass beside force variation x compliance
(force thresholding); the force with the band and the chatter flips. Data first
(`forcetrace.analysis.findings`), plot second; the function returns the figure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from forcetrace.tracing.chatter import flip_indices
from forcetrace.analysis.findings import Findings, PathDeviation, moving_mean

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def analysis_figure(findings: Findings, deviation: PathDeviation | None, force_n: np.ndarray,
                    *, band_n: tuple[float, float], title: str) -> Figure:
    """The three-panel analysis figure.

    Args:
        findings: The measured error kinds.
        deviation: The deviation along the path, or None (no truth: the first two panels say so).
        force_n: |F| of each recorded point, shape (n,), in [N].
        band_n: The band (lower limit, F_jam) (eq 71) [N].
        title: The figure's title (trace id and part).
    """
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.0, 8.0), layout="constrained")
    top, middle, bottom = figure.subplots(3, 1)
    figure.suptitle(title)
    if deviation is None:
        for axes in (top, middle):
            axes.text(0.5, 0.5, "no truth: deviations not measured", ha="center", va="center",
                      transform=axes.transAxes)
        s_mm = np.arange(len(force_n), dtype=float)
        bottom.set_xlabel("point")
    else:
        s_mm = deviation.s_mm
        _deviation_panel(top, deviation, findings)
        _jagged_panel(middle, deviation, findings)
        bottom.set_xlabel("path length [mm]")
    _force_panel(bottom, s_mm, force_n, band_n, findings)
    return figure


def _deviation_panel(axes, deviation: PathDeviation, findings: Findings) -> None:
    axes.plot(deviation.s_mm, deviation.deviation_mm, lw=0.7, color="0.5", label="deviation after rigid fit")
    axes.plot(deviation.s_mm, deviation.broad_mm, lw=1.6, color="C3",
              label=f"low-pass ({findings.window_mm:g} mm): broad distortion "
              f"{findings.broad_distortion_rms_mm:.3f} mm rms")
    axes.set_ylabel("deviation [mm] (+ out)")
    axes.set_title(f"shrink x {findings.x_extent_error_mm:+.2f} mm, y {findings.y_extent_error_mm:+.2f} mm",
                   fontsize=9)
    axes.legend(fontsize=8, loc="lower right")


def _jagged_panel(axes, deviation: PathDeviation, findings: Findings) -> None:
    axes.plot(deviation.s_mm, deviation.jagged_mm, lw=0.8, color="C0",
              label=f"high-pass: jaggedness {findings.jaggedness_rms_mm:.3f} mm rms")
    if findings.compliance_mm_per_n is not None:
        force_high = deviation.force_n - moving_mean(deviation.s_mm, deviation.force_n,
                                                     window=findings.window_mm, closed=True)
        axes.plot(deviation.s_mm, -force_high * findings.compliance_mm_per_n, lw=0.6, color="C1", alpha=0.7,
                  label=f"force threshold: -high-pass |F| x compliance {findings.compliance_mm_per_n:.3f} mm/N")
    axes.set_ylabel("jagged [mm]")
    axes.legend(fontsize=8, loc="lower right")


def _force_panel(axes, s_mm: np.ndarray, force_n: np.ndarray, band_n: tuple[float, float],
                 findings: Findings) -> None:
    axes.plot(s_mm, force_n, lw=0.8, color="k", label="|F|")
    for level, name in zip(band_n, ("band low (eq 71)", "F_jam"), strict=True):
        axes.axhline(level, ls="--", lw=0.8, color="C2")
        axes.text(s_mm[0] if len(s_mm) else 0.0, level, name, fontsize=7, va="bottom")
    flips = flip_indices(force_n, low_n=band_n[0], high_n=band_n[1])
    if len(flips):
        axes.plot(s_mm[flips], force_n[flips], "rx", ms=4, label=f"{findings.chatter_flips} chatter flips")
    axes.set_ylabel("force [N]")
    axes.legend(fontsize=8, loc="upper right")
