"""Contact force magnitude |F_xy| against workstation time: every recorded point, every peak
between points, the paper's force band (eqs 70-71) and the simulator's jam (lock-up) force.

Two different "jam" forces are named apart: the paper's F_jam (15 oz) is the *top of its force
band*, chosen "considerably less" than the force at which the arm jams; the simulated arm's
actuators saturate and its controller locks up at the *jam (lock-up) force* F_jam_max (40 oz in
the shipped profiles).
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from forcetrace.plot.data import ForceData
from forcetrace.plot.figures import single_axes_figure


def draw_force(axes: Axes, data: ForceData, *, title: str | None = None) -> None:
    """Draw |F_xy| [oz] of each recorded point and each peak between points against workstation
    time [s], the paper's band (F_jam + F_contact_min)/2 .. F_jam shaded, lines at F_contact_min,
    the band's limits and, when known, the simulator's jam (lock-up) force."""
    n = len(data.f_xy_oz)
    timed = data.t_s is not None and len(data.t_s) == n
    x = np.asarray(data.t_s, dtype=float) if timed else np.arange(n)
    low, top = data.band_low_oz, data.f_jam_oz
    axes.axhspan(low, top, color="tab:green", alpha=0.12,
                 label=f"paper's force band {low:g}-{top:g} oz (eq 71)")
    axes.axhline(top, color="tab:red", lw=1.0, label=f"band top F_jam {top:g} oz (paper)")
    axes.axhline(low, color="tab:green", lw=1.0, ls="--", label=f"band low {low:g} oz")
    axes.axhline(data.f_contact_min_oz, color="0.4", lw=1.0, ls=":",
                 label=f"contact threshold F_contact_min {data.f_contact_min_oz:g} oz")
    if data.lockup_oz is not None:
        axes.axhline(data.lockup_oz, color="black", lw=1.2, ls="-.",
                     label=f"jam (lock-up) force {data.lockup_oz:g} oz (simulator)")
    axes.plot(x, data.f_xy_oz, ".-", color="tab:blue", lw=0.6, ms=3, label="|F_xy| of recorded points")
    if timed and len(data.peak_oz):
        axes.plot(data.peak_t_s, data.peak_oz, "^", color="tab:red", mec="black", mew=0.5, ms=6,
                  ls="none", zorder=4, label="peaks between points (approach, corners)")
    axes.set(xlabel="workstation time [s]" if timed else "point index", ylabel="|F_xy| [oz]",
             ylim=(0, None), title=title or _default_title(data))
    axes.grid(True, alpha=0.3)
    axes.legend(loc="upper center", bbox_to_anchor=(0.5, 0.93), ncols=2, fontsize="small",
                framealpha=0.9)  # under the lock-up line, above the band


def plot_force(data: ForceData, *, title: str | None = None) -> Figure:
    """The force plot on its own figure; returns the Figure."""
    return single_axes_figure(draw_force, data, size=(8, 4.5), title=title)


def _default_title(data: ForceData) -> str:
    if not len(data.f_xy_oz):
        return "no recorded points"
    recorded = float(np.max(data.f_xy_oz))
    text = f"contact force: {100 * data.band_fraction:.0f} % of points in the band, max {data.max_oz:.1f} oz"
    return text + (f" (points {recorded:.1f})" if data.max_oz > recorded else "")
