"""Outline plot like the paper's Figures 13-15: recorded points coloured by their error."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from forcetrace.plot.data import OutlineData
from forcetrace.plot.figures import finish_axes, single_axes_figure


def draw_outline(axes: Axes, data: OutlineData, *, title: str | None = None) -> None:
    """Draw the true outline, the recorded points and, above them, the true probe-centre path.

    Axes are in [mm] in the base frame with equal aspect; points are coloured by their distance
    to the true path (colourbar "error [mm]"); the first contact is marked. The dashed true path
    is drawn over the points so that it stays visible where they lie on it.
    """
    outline, path, p = data.outline_xy_m * 1e3, data.path_xy_m * 1e3, data.p_xy_m * 1e3
    axes.fill(outline[:, 0], outline[:, 1], color="0.85", ec="black", lw=1.2, label="object outline")
    axes.plot(path[:, 0], path[:, 1], "--", color="tab:red", lw=1.0, zorder=4,
              label="true probe-centre path")
    axes.plot(p[:, 0], p[:, 1], "-", color="0.4", lw=0.5)
    error_mm = data.error_m * 1e3
    vmax = max(float(error_mm.max()), 1e-3) if len(error_mm) else 1.0
    scatter = axes.scatter(p[:, 0], p[:, 1], c=error_mm, cmap="viridis", vmin=0.0, vmax=vmax,
                           s=12, zorder=3, label="recorded points")
    axes.figure.colorbar(scatter, ax=axes, label="error [mm]")
    if len(p):
        axes.plot(*p[0], marker="*", ms=14, color="gold", mec="black", ls="none", zorder=5,
                  label="first contact")
    axes.set(xlabel="x [mm] (base frame)", ylabel="y [mm]", aspect="equal",
             title=title or _default_title(data))
    finish_axes(axes, legend_loc="best")


def draw_contour(axes: Axes, p_xy_m: np.ndarray, *, title: str | None = None) -> None:
    """Draw a recorded contour without a true outline (an unknown part): its points and path.

    Args:
        axes: Where to draw.
        p_xy_m: Recorded tip centres, shape (n, 2), in [m] in the base frame.
        title: Axes title, or None for the default.
    """
    p = np.asarray(p_xy_m, dtype=float).reshape(-1, 2) * 1e3
    axes.plot(p[:, 0], p[:, 1], ".-", color="tab:blue", lw=0.6, ms=3, label="recorded points")
    if len(p):
        axes.plot(*p[0], marker="*", ms=14, color="gold", mec="black", ls="none", zorder=5,
                  label="first contact")
    axes.set(xlabel="x [mm] (base frame)", ylabel="y [mm]", aspect="equal",
             title=title or f"{len(p)} recorded points (no true outline: no error measured)")
    finish_axes(axes, legend_loc="best")


def plot_outline(data: OutlineData, *, title: str | None = None) -> Figure:
    """The outline plot on its own figure; returns the Figure."""
    return single_axes_figure(draw_outline, data, size=(7, 6), title=title)


def _default_title(data: OutlineData) -> str:
    n = len(data.error_m)
    if not n:
        return "no recorded points"
    return (f"{n} points, rms error {data.rms_error_mm:.2f} mm, "
            f"max {np.max(data.error_m) * 1e3:.2f} mm")
