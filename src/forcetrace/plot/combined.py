"""All trace plots in one figure, and the figure of a chosen kind for the command line."""

from __future__ import annotations

from matplotlib.figure import Figure
from shapely.geometry import Polygon

from forcetrace.contour import Contour
from forcetrace.errors import UsageError
from forcetrace.plot.data import ForceData, OutlineData
from forcetrace.plot.error import draw_error, plot_error
from forcetrace.plot.figures import single_axes_figure
from forcetrace.plot.force import draw_force, plot_force
from forcetrace.plot.kinds import KINDS
from forcetrace.plot.outline import draw_contour, draw_outline, plot_outline


def plot_all(outline: OutlineData, force: ForceData, *, title: str | None = None) -> Figure:
    """Outline (left), force and error (right, stacked) in one Figure; returns it."""
    figure = Figure(figsize=(15, 7), layout="constrained")
    grid = figure.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    draw_outline(figure.add_subplot(grid[:, 0]), outline)
    draw_force(figure.add_subplot(grid[0, 1]), force)
    draw_error(figure.add_subplot(grid[1, 1]), outline)
    if title:
        figure.suptitle(title)
    return figure


def trace_figure(kind: str, contour: Contour, outline_base: Polygon | None, probe_radius_m: float, *,
                 f_contact_min_oz: float = 5.0, f_jam_oz: float = 15.0,
                 peaks_n: list[tuple[float, float]] | None = None, lockup_oz: float | None = None,
                 title: str | None = None, max_force_oz: float | None = None) -> Figure:
    """The plot of one kind ("outline", "force", "error" or "all") of a recorded contour.

    Args:
        kind: Which plot.
        contour: The recorded contour (base frame).
        outline_base: True object outline, in [m] in the base frame; None for a part without
            one (the contour is drawn alone and no error is measured).
        probe_radius_m: Probe tip radius [m].
        f_contact_min_oz: Contact threshold [oz] (paper: 5).
        f_jam_oz: Top of the paper's force band [oz] (paper: 15).
        peaks_n: (t_s [s], |F_xy| [N]) of the force peaks between points (`forcetrace.tracing.peaks`).
        lockup_oz: The simulator's jam (lock-up) force [oz], or None.
        title: Figure title, or None for the default.
        max_force_oz: The trace's stored peak force [oz] (the figure its record and JSON give),
            or None: the largest force drawn.
    """
    if kind not in KINDS:
        raise UsageError(f"unknown plot kind {kind!r}; kinds are {', '.join(KINDS)}")
    force = ForceData.from_contour(contour, f_contact_min_oz=f_contact_min_oz, f_jam_oz=f_jam_oz,
                                   peaks_n=peaks_n, lockup_oz=lockup_oz, max_force_oz=max_force_oz)
    if kind == "force":
        return plot_force(force, title=title)
    if outline_base is None:
        return _without_truth(kind, contour, force, title=title)
    outline = OutlineData.from_contour(contour, outline_base, probe_radius_m)
    if kind == "outline":
        return plot_outline(outline, title=title)
    if kind == "error":
        return plot_error(outline, title=title)
    return plot_all(outline, force, title=title)


def _without_truth(kind: str, contour: Contour, force: ForceData, *, title: str | None) -> Figure:
    """The plots of a contour that has no true outline: the contour alone; no error plot."""
    if kind == "error":
        raise UsageError("the trace has no true outline, so there is no error to plot; "
                         "use --kind outline, force or all")
    if kind == "outline":
        return single_axes_figure(lambda axes, p, title: draw_contour(axes, p, title=title),
                                  contour.p_base_m[:, :2], size=(7, 6), title=title)
    figure = Figure(figsize=(15, 6), layout="constrained")
    left, right = figure.subplots(1, 2)
    draw_contour(left, contour.p_base_m[:, :2])
    draw_force(right, force)
    if title:
        figure.suptitle(title)
    return figure
