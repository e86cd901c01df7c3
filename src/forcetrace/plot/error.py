"""Per-point error against the true probe-centre path, against point index.

Three curves in [mm]: e_x and e_y, the base-frame components of the vector from the nearest
point of the true path to the recorded point, and the signed normal error (negative = the point
lies inside the path, i.e. the recorded outline has shrunk there). The paper's compliance
finding shows as larger |e_x| than |e_y| where the contact is radial (along x).
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from forcetrace.plot.data import OutlineData
from forcetrace.plot.figures import finish_axes, single_axes_figure


def draw_error(axes: Axes, data: OutlineData, *, title: str | None = None) -> None:
    """Draw e_x, e_y and the signed normal error [mm] per point index on axes."""
    index = np.arange(len(data.error_m))
    error_xy_mm = data.error_xy_m * 1e3
    axes.axhline(0.0, color="black", lw=0.8)
    axes.plot(index, error_xy_mm[:, 0], "-", color="tab:orange", lw=1.0, label="e_x")
    axes.plot(index, error_xy_mm[:, 1], "-", color="tab:purple", lw=1.0, label="e_y")
    axes.plot(index, data.signed_error_m * 1e3, "-", color="black", lw=1.4,
              label="normal (− inside)")
    axes.set(xlabel="point index", ylabel="error [mm]",
             title=title or "error against the true probe-centre path")
    finish_axes(axes, legend_loc="best")


def plot_error(data: OutlineData, *, title: str | None = None) -> Figure:
    """The error plot on its own figure; returns the Figure."""
    return single_axes_figure(draw_error, data, size=(8, 4), title=title)
