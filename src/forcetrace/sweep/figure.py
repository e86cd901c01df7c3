"""Box plots of a sweep table: error and time per part, the paper baseline beside improved."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

PANELS = (("rms_error_mm", "rms error [mm]"), ("max_error_mm", "max error [mm]"),
          ("sim_time_s", "workstation time [s]"), ("wall_time_s", "wall time per run [s]"))
"""(column, axis label) of each panel, top to bottom. Error panels turn logarithmic when the
values span more than LOG_SPAN (the improved algorithm is some 50x more accurate)."""

LOG_SPAN = 20.0

ALGORITHM_ORDER = ("paper", "improved")
"""Left to right within a part: the baseline first."""

COLOURS = {"paper": "#4c72b0", "improved": "#dd8452"}


def sweep_figure(rows: Sequence[dict[str, Any]], *, title: str):
    """A matplotlib Figure: one panel per PANELS entry, one group of boxes per shape, one box per
    algorithm (its runs' values, with the runs drawn as dots); failed runs (exit not 0: an
    error, or a trace that did not close) are left out of every panel, the time panels too (a
    run that failed at once is no measure of a run's time), and counted in the part's label.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    shapes = list(dict.fromkeys(r["shape"] for r in rows))
    algorithms = [a for a in ALGORITHM_ORDER if any(r["algorithm"] == a for r in rows)]
    algorithms += sorted({r["algorithm"] for r in rows} - set(algorithms))
    figure = Figure(figsize=(max(6.0, 1.6 * len(shapes) * max(1, len(algorithms)) + 2), 11))
    axes = figure.subplots(len(PANELS), 1, sharex=True)
    width = 0.8 / max(1, len(algorithms))
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, (column, label) in zip(axes, PANELS):
        for i, shape in enumerate(shapes):
            for j, algorithm in enumerate(algorithms):
                values = [r[column] for r in rows if r["shape"] == shape and r["algorithm"] == algorithm
                          and r[column] is not None and r["exit"] == 0]
                if not values:
                    continue
                x = i + (j - (len(algorithms) - 1) / 2) * width
                box = ax.boxplot(values, positions=[x], widths=width * 0.8, patch_artist=True,
                                 showfliers=False, medianprops={"color": "black"})
                colour = COLOURS.get(algorithm, f"C{j + 2}")
                for patch in box["boxes"]:
                    patch.set(facecolor=colour, alpha=0.45, edgecolor=colour)
                ax.scatter(x + rng.uniform(-width / 5, width / 5, len(values)), values, s=9,
                           color=colour, zorder=3)
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
        shown = [v for r in rows if (v := r[column]) is not None and v > 0]
        if column.endswith("_mm") and shown and max(shown) > LOG_SPAN * min(shown):
            ax.set_yscale("log")
        else:
            ax.set_ylim(bottom=0)
    axes[-1].set_xticks(range(len(shapes)), [_shape_label(s, rows) for s in shapes])
    axes[0].legend(handles=[Patch(facecolor=COLOURS.get(a, f"C{j + 2}"), alpha=0.6, label=a)
                            for j, a in enumerate(algorithms)], loc="upper right")
    axes[0].set_title(title)
    figure.tight_layout()
    return figure


def _shape_label(shape: str, rows: Sequence[dict[str, Any]]) -> str:
    mine = [r for r in rows if r["shape"] == shape]
    failed = sum(1 for r in mine if r["exit"] != 0)
    name = shape.rsplit("/", 1)[-1]
    return f"{name}\n{len(mine)} runs" + (f", {failed} failed" if failed else "")
