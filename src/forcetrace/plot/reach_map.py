"""The arm's reachable workspace, which points inverse kinematics accepts, with the force table
and (optionally) the part drawn where they stand.

Only what is above the table top (z >= 0, the base frame's table plane) is shaded: the probe
cannot go below it. The top view is a horizontal cut at the tracing height z, seen from above
with base x to the right and y up, as the outline plot; the side view is the vertical plane
y = 0 (radius R along base x).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from forcetrace.arm.kinematics import ArmGeometry, inverse
from forcetrace.errors import Unreachable, UsageError


@dataclass(frozen=True)
class ReachableGrid:
    """Reachability sampled on two grids.

    Attributes:
        x_m, y_m: Top-view axes, shapes (nx,), (ny,), in [m] in the base frame.
        top: Reachable at height z_m, shape (ny, nx), bool.
        r_m, h_m: Side-view axes (radius, height), shapes (nr,), (nh,), in [m]; h_m >= 0.
        side: Reachable at (r, 0, h), shape (nh, nr), bool.
        z_m: Height of the top view [m].
    """

    x_m: np.ndarray
    y_m: np.ndarray
    top: np.ndarray
    r_m: np.ndarray
    h_m: np.ndarray
    side: np.ndarray
    z_m: float


@dataclass(frozen=True)
class TableView:
    """What stands on the base plane, to draw over the workspace.

    Attributes:
        origin_xy_m: Force-table origin (its top's centre), shape (2,), [m], base frame.
        half_size_m: Half sizes of the table plate (x, y, z) [m]; its top is at z = 0.
        part_base: The part's outline in the base frame [m], or None.
        part_height_m: The part's height above the table top [m].
        part_name: What the legend calls the part.
    """

    origin_xy_m: tuple[float, float]
    half_size_m: tuple[float, float, float]
    part_base: Polygon | None = None
    part_height_m: float = 0.0
    part_name: str = "part"


def _reachable(points: np.ndarray, geometry: ArmGeometry) -> np.ndarray:
    """Boolean mask of points (n, 3) [m] that inverse kinematics accepts."""
    mask = np.zeros(len(points), dtype=bool)
    for i, point in enumerate(points):
        try:
            inverse(point, geometry)
            mask[i] = True
        except Unreachable:
            pass
    return mask


def height_range_m(geometry: ArmGeometry, *, n: int = 61) -> tuple[float, float]:
    """Lowest and highest tip height above the table top (z >= 0) the arm reaches [m], sampled
    on the side view at n x n points (resolution about (l1 + l2 + l3) / n)."""
    reach = geometry.l2 + geometry.l3 + geometry.l4
    r = np.linspace(0.0, reach, n)
    h = np.linspace(0.0, geometry.l1 + reach, n)
    rr, hh = np.meshgrid(r, h)
    side = _reachable(np.stack([rr.ravel(), np.zeros(rr.size), hh.ravel()], axis=1), geometry)
    heights = hh.ravel()[side]
    if not len(heights):
        raise UsageError("the arm reaches no point above the table top")
    return float(heights.min()), float(heights.max())


def check_height(z_m: float, geometry: ArmGeometry) -> None:
    """Raise UsageError (one line, naming the valid range) unless the arm reaches some point
    at height z_m [m] above the table top."""
    low, high = height_range_m(geometry)
    if not (np.isfinite(z_m) and low <= z_m <= high):
        raise UsageError(f"--z {z_m:g} m is outside the arm's range above the table; "
                         f"give a height from {low:.3f} to {high:.3f} m")


def reachable_grid(geometry: ArmGeometry, *, z_m: float = 0.02, n: int = 81) -> ReachableGrid:
    """Sample reachability on an n x n top view at height z_m [m] and an n x n side view
    (heights from the table top up)."""
    reach = geometry.l2 + geometry.l3 + geometry.l4
    x = np.linspace(-reach - 0.02, reach + 0.02, n)
    y = np.linspace(-reach - 0.02, reach + 0.02, n)
    xx, yy = np.meshgrid(x, y)
    top = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z_m)], axis=1)
    r = np.linspace(0.0, reach + 0.02, n)
    h = np.linspace(0.0, geometry.l1 + reach, n)
    rr, hh = np.meshgrid(r, h)
    side = np.stack([rr.ravel(), np.zeros(rr.size), hh.ravel()], axis=1)
    return ReachableGrid(x, y, _reachable(top, geometry).reshape(xx.shape), r, h,
                         _reachable(side, geometry).reshape(rr.shape), z_m)


def plot_workspace(grid: ReachableGrid, table: TableView | None = None):
    """Top view and side view of the reachable region, with the table and the part; returns
    the matplotlib Figure."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    figure = Figure(figsize=(11, 5), layout="constrained")
    top, side = figure.subplots(1, 2, width_ratios=(1.0, 0.9))
    top.contourf(grid.x_m, grid.y_m, grid.top, levels=[0.5, 1.5], colors=["#9ecae1"])
    side.contourf(grid.r_m, grid.h_m, grid.side, levels=[0.5, 1.5], colors=["#a1d99b"])
    top.plot(0, 0, "k+", ms=10)
    side.axhline(0.0, color="k", lw=1.0)
    side.axhline(grid.z_m, color="tab:blue", lw=1.0, ls="--")
    handles = [Patch(color="#9ecae1", label=f"reachable at z = {grid.z_m:.3f} m (top view)"),
               Patch(color="#a1d99b", label="reachable above the table (side view, y = 0)"),
               top.plot([], [], "k+", ms=10, label="arm base (waist axis)")[0],
               side.plot([], [], color="tab:blue", ls="--", label="height of the top view")[0]]
    if table is not None:
        handles += _draw_table(top, side, table, Rectangle)
    top.set(title=f"Top view at z = {grid.z_m:.3f} m", xlabel="x [m] (base frame)", ylabel="y [m]",
            aspect="equal")
    side.set(title="Side view (y = 0), above the table top", xlabel="radius R = x [m]",
             ylabel="height z [m]", aspect="equal", ylim=(-0.02, None))
    for axes in (top, side):
        axes.grid(True, alpha=0.3)
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small")
    return figure


def _draw_table(top, side, table: TableView, rectangle) -> list:
    """The table (and part) on both views; returns their legend handles."""
    ox, oy = table.origin_xy_m
    hx, hy, hz = table.half_size_m
    style = dict(fc="0.55", ec="black", alpha=0.35, lw=1.0)
    top.add_patch(rectangle((ox - hx, oy - hy), 2 * hx, 2 * hy, label="force table", **style))
    side.add_patch(rectangle((ox - hx, -2 * hz), 2 * hx, 2 * hz, **style))
    handles = [top.patches[-1]]
    if table.part_base is not None:
        xy = np.asarray(table.part_base.exterior.coords)
        handles.append(top.fill(xy[:, 0], xy[:, 1], fc="#e6c25a", ec="black", lw=1.0,
                                label=f"part: {table.part_name}")[0])
        x_low, _, x_high, _ = table.part_base.bounds
        side.add_patch(rectangle((x_low, 0.0), x_high - x_low, table.part_height_m, fc="#e6c25a",
                                 ec="black", lw=1.0))
    return handles
