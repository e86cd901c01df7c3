"""Pictures of an inspection: the deviation map and a one-page report.

Colours follow inspection software: blue under the tolerance zone (inside the nominal by more
than -TOL), green within it, red over it (beyond +TOL). What the probe ball cannot reach is
hatched. Axes in [mm] in the force-table frame.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from forcetrace.evaluation.inspection import Inspection

UNDER, WITHIN, OVER = "tab:blue", "tab:green", "tab:red"
"""Colours of points under, within and over the tolerance zone."""

UNREACHED = "tab:purple"
"""Colour of the hatched stretches the probe ball cannot reach."""


def verdict(inspection: Inspection) -> str:
    """Two lines: the verdict in capitals with U, then the two-value profile against the
    limits [mm]."""
    out, inward = (v * 1e3 for v in inspection.two_value_m)
    zone = inspection.zone
    u = inspection.uncertainty_m
    beside = "" if u is None else f" (U = {u * 1e3:.3f} mm, k = 2)"
    return (f"{inspection.verdict.split(' (')[0].upper()}{beside}\nprofile +{out:.3f} / -{inward:.3f} mm "
            f"against +{zone.plus_m * 1e3:.3f} / -{zone.minus_m * 1e3:.3f} mm")


def draw_deviation_map(axes: Axes, inspection: Inspection, *, title: str) -> None:
    """The fitted nominal, its probe-centre path and the points coloured by deviation class.

    The largest deviations are labelled with their value [mm].
    """
    nominal = _closed(inspection.nominal_table_m() * 1e3)
    path = _closed(inspection.probe_path_table_m() * 1e3)
    points = inspection.points_table_m * 1e3
    placed_by = {"none": "as placed", "datum": f"datums {', '.join(inspection.datums or ())}"}
    axes.fill(nominal[:, 0], nominal[:, 1], color="0.88", ec="black", lw=1.2,
              label=f"nominal ({placed_by.get(inspection.fit.method, 'best fit')})")
    axes.plot(path[:, 0], path[:, 1], "--", color="0.35", lw=0.8,
              label=f"nominal + probe radius {inspection.probe_radius_m * 1e3:.2f} mm")
    axes.plot(points[:, 0], points[:, 1], "-", color="0.6", lw=0.4, zorder=2)
    _unreached(axes, inspection)
    _whiskers(axes, inspection, path)
    classes = inspection.classes()
    plus_mm, minus_mm = inspection.zone.plus_m * 1e3, inspection.zone.minus_m * 1e3
    for value, colour, label in ((-1, UNDER, f"under (< -{minus_mm:.3g} mm)"),
                                 (0, WITHIN, f"within +{plus_mm:.3g} / -{minus_mm:.3g} mm"),
                                 (1, OVER, f"over (> +{plus_mm:.3g} mm)")):
        chosen = classes == value
        if np.any(chosen):
            axes.scatter(points[chosen, 0], points[chosen, 1], s=10, color=colour, zorder=3,
                         label=f"{label}: {int(chosen.sum())}")
    _label_largest(axes, inspection, points)
    axes.set(xlabel="x [mm] (force-table frame)", ylabel="y [mm]", aspect="equal", title=title)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best", fontsize="x-small")


def _unreached(axes: Axes, inspection: Inspection) -> None:
    """The pockets the probe ball cannot enter, hatched, and the nominal stretches in them."""
    reach = inspection.reach
    if reach is None or not reach.stretches_m:
        return
    for index, pocket in enumerate(reach.pockets):
        xy = inspection.transform.apply(np.asarray(pocket.exterior.coords)) * 1e3
        axes.fill(xy[:, 0], xy[:, 1], facecolor="none", edgecolor=UNREACHED, hatch="////", lw=0.6,
                  zorder=2, label=None if index else "the ball cannot enter")
    for index, stretch in enumerate(reach.stretches_m):
        xy = inspection.transform.apply(stretch) * 1e3
        axes.plot(xy[:, 0], xy[:, 1], "-", color=UNREACHED, lw=2.5, zorder=3,
                  label=None if index else f"not inspected: {reach.length_m * 1e3:.2f} mm")


def _whiskers(axes: Axes, inspection: Inspection, path_mm: np.ndarray) -> None:
    """Each deviation drawn from the nominal path along its normal, magnified so that the
    largest is about 6 % of the part's size (inspection software's deviation whiskers)."""
    from forcetrace.evaluation.alignment import RingDistance

    points = inspection.points_table_m * 1e3
    d, normals = RingDistance(path_mm[:-1]).signed_and_normals(points)
    largest = float(np.max(np.abs(d))) if len(d) else 0.0
    if largest <= 0.0:
        return
    gain = max(1.0, 0.06 * float(np.max(np.ptp(path_mm, axis=0))) / largest)
    base = points - d[:, None] * normals
    tips = base + gain * d[:, None] * normals
    segments = np.stack([base, tips], axis=1)
    from matplotlib.collections import LineCollection

    colours = np.array([UNDER, WITHIN, OVER])[inspection.classes() + 1]
    axes.add_collection(LineCollection(list(segments), colors=colours, linewidths=0.6, alpha=0.6,
                                       label=f"deviation x {gain:.0f}", zorder=2))


def _label_largest(axes: Axes, inspection: Inspection, points_mm: np.ndarray) -> None:
    """Label the three largest deviations, each pushed out from the part's centre (the axes get
    a margin so that the labels stay inside them)."""
    centre = points_mm.mean(axis=0)
    axes.margins(0.18)
    for index in inspection.largest(3):
        point = points_mm[index]
        outward = point - centre
        outward = outward / max(float(np.linalg.norm(outward)), 1e-9)
        axes.annotate(f"{inspection.deviations_m[index] * 1e3:+.3f} mm", xy=point,
                      xytext=tuple(32.0 * outward), textcoords="offset points", fontsize="small",
                      ha="center", va="center", arrowprops={"arrowstyle": "->", "lw": 0.7},
                      bbox={"boxstyle": "round", "fc": "white", "ec": "0.5", "lw": 0.5})


def draw_deviation_profile(axes: Axes, inspection: Inspection) -> None:
    """Deviation [mm] of each point in recording order, with the tolerance zone shaded."""
    d_mm = inspection.deviations_m * 1e3
    index = np.arange(len(d_mm))
    axes.axhspan(-inspection.zone.minus_m * 1e3, inspection.zone.plus_m * 1e3, color=WITHIN, alpha=0.15,
                 label="tolerance zone")
    colours = np.array([UNDER, WITHIN, OVER])[inspection.classes() + 1]
    axes.scatter(index, d_mm, s=6, c=colours)
    axes.axhline(0.0, color="black", lw=0.6)
    axes.set(xlabel="point (recording order)", ylabel="deviation [mm] (+ outside)")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="upper right", fontsize="x-small")


def inspection_figure(inspection: Inspection, *, title: str) -> Figure:
    """The deviation map on its own figure, the verdict in its title."""
    figure = Figure(figsize=(7.5, 6.5), layout="constrained")
    draw_deviation_map(figure.subplots(), inspection, title=f"{title}\n{verdict(inspection)}")
    return figure


def inspection_report(inspection: Inspection, *, title: str, facts: dict[str, str]) -> Figure:
    """A one-page (A4 portrait) report: the map, the deviations along the contour, the figures.

    Args:
        inspection: The inspection.
        title: What was inspected ("trace 7 against bracket.dxf").
        facts: Extra lines for the table (trace, part, profile, date, ...), name -> text.
    """
    figure = Figure(figsize=(8.27, 11.69), layout="constrained")
    grid = figure.add_gridspec(3, 2, height_ratios=[3.2, 1.2, 1.4])
    draw_deviation_map(figure.add_subplot(grid[0, :]), inspection, title=verdict(inspection))
    draw_deviation_profile(figure.add_subplot(grid[1, :]), inspection)
    table_axes = figure.add_subplot(grid[2, :])
    table_axes.axis("off")
    rows = [[name, text] for name, text in {**facts, **_figure_rows(inspection)}.items()]
    table = table_axes.table(cellText=rows, colLabels=["", "value"], loc="upper center",
                             cellLoc="left", colWidths=[0.4, 0.5])
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    figure.suptitle(title, fontsize="large", fontweight="bold")
    return figure


def _figure_rows(inspection: Inspection) -> dict[str, str]:
    j = inspection.as_json()
    u = j["uncertainty_mm"]
    return {
        "alignment": f"{j['fit_name']} (rotation about the drawing origin, then shift)",
        "placement dx, dy": f"{j['dx_mm']:.3f} mm, {j['dy_mm']:.3f} mm",
        "rotation": f"{j['rotation_deg']:.3f} deg",
        "deviation rms": f"{j['rms_deviation_mm']:.4f} mm",
        "deviation min / max": f"{j['min_deviation_mm']:+.4f} mm / {j['max_deviation_mm']:+.4f} mm",
        "profile (2 max |dev|)": f"{j['profile_mm']:.4f} mm",
        "profile, two values (out / in)": "{:.4f} / {:.4f} mm".format(*j["profile_two_value_mm"]),
        "tolerance zone": f"+{j['tolerance_plus_mm']:.4f} / -{j['tolerance_minus_mm']:.4f} mm",
        "uncertainty U (k = 2)": "unknown" if u is None else f"{u:.4f} mm",
        "not inspected (ball cannot reach)": f"{j['not_inspected_mm'] or 0.0:.2f} mm",
        "nominal covered": "unknown" if j["nominal_covered"] is None else f"{100 * j['nominal_covered']:.1f} %",
        "points (under / over)": f"{j['points']} ({j['points_under']} / {j['points_over']})",
        "verdict": j["verdict"],
    }


def _closed(xy: np.ndarray) -> np.ndarray:
    return np.vstack([xy, xy[:1]]) if len(xy) else xy
