"""Shared figure plumbing of the trace plots: one-axes figures and the common axes finish."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure


def single_axes_figure(draw: Callable[..., None], data: Any, *, size: tuple[float, float],
                       title: str | None) -> Figure:
    """A new Figure (size in inches) with one axes, drawn by ``draw(axes, data, title=title)``."""
    figure = Figure(figsize=size, layout="constrained")
    draw(figure.subplots(), data, title=title)
    return figure


def finish_axes(axes: Axes, *, legend_loc: str) -> None:
    """Light grid and a small legend."""
    axes.grid(True, alpha=0.3)
    axes.legend(loc=legend_loc, fontsize="small")  # type: ignore[call-overload]  # loc: a Literal in the stubs
