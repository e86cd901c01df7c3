"""Contact force magnitude |F_xy| against point index, with the force band of eqs 70-71."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from forcetrace.plot.data import ForceData
from forcetrace.plot.figures import finish_axes, single_axes_figure


def draw_force(axes: Axes, data: ForceData, *, title: str | None = None) -> None:
    """Draw |F_xy| [oz] per point with the band (F_jam + F_contact_min)/2 .. F_jam shaded,
    and horizontal lines at F_contact_min, the lower band limit and F_jam."""
    index = np.arange(len(data.f_xy_oz))
    axes.axhspan(data.band_low_oz, data.f_jam_oz, color="tab:green", alpha=0.12, label="band")
    axes.axhline(data.f_jam_oz, color="tab:red", lw=1.0, label=f"F_jam {data.f_jam_oz:g} oz")
    axes.axhline(data.band_low_oz, color="tab:green", lw=1.0, ls="--",
                 label=f"band low {data.band_low_oz:g} oz")
    axes.axhline(data.f_contact_min_oz, color="0.4", lw=1.0, ls=":",
                 label=f"F_contact_min {data.f_contact_min_oz:g} oz")
    axes.plot(index, data.f_xy_oz, ".-", color="tab:blue", lw=0.6, ms=3, label="|F_xy|")
    axes.set(xlabel="point index", ylabel="|F_xy| [oz]", ylim=(0, None),
             title=title or _default_title(data))
    finish_axes(axes, legend_loc="lower right")


def plot_force(data: ForceData, *, title: str | None = None) -> Figure:
    """The force plot on its own figure; returns the Figure."""
    return single_axes_figure(draw_force, data, size=(8, 4), title=title)


def _default_title(data: ForceData) -> str:
    if not len(data.f_xy_oz):
        return "no recorded points"
    return (f"contact force: {100 * data.band_fraction:.0f} % of points in the band, "
            f"max {np.max(data.f_xy_oz):.1f} oz")
