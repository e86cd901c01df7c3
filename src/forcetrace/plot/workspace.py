"""The arm's reachable workspace: which points inverse kinematics accepts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrace.errors import Unreachable
from forcetrace.kinematics import ArmGeometry, inverse


@dataclass(frozen=True)
class ReachableGrid:
    """Reachability sampled on two grids.

    Attributes:
        x_m, y_m: Top-view axes, shapes (nx,), (ny,), in [m] in the base frame.
        top: Reachable at height z_m, shape (ny, nx), bool.
        r_m, h_m: Side-view axes (radius, height), shapes (nr,), (nh,), in [m].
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


def reachable_grid(geometry: ArmGeometry, *, z_m: float = 0.02, n: int = 81) -> ReachableGrid:
    """Sample reachability on an n x n top view at height z_m [m] and an n x n side view."""
    reach = geometry.l2 + geometry.l3 + geometry.l4
    x = np.linspace(-0.1, reach + 0.02, n)
    y = np.linspace(-reach - 0.02, reach + 0.02, n)
    xx, yy = np.meshgrid(x, y)
    top = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z_m)], axis=1)
    r = np.linspace(0.0, reach + 0.02, n)
    h = np.linspace(-0.05, geometry.l1 + reach, n)
    rr, hh = np.meshgrid(r, h)
    side = np.stack([rr.ravel(), np.zeros(rr.size), hh.ravel()], axis=1)
    return ReachableGrid(x, y, _reachable(top, geometry).reshape(xx.shape), r, h,
                         _reachable(side, geometry).reshape(rr.shape), z_m)


def plot_workspace(grid: ReachableGrid):
    """Top view and side view of the reachable region; returns the matplotlib Figure."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 4.5), layout="constrained")
    top, side = figure.subplots(1, 2)
    top.contourf(grid.x_m, grid.y_m, grid.top, levels=[0.5, 1.5], colors=["#9ecae1"])
    top.set(title=f"Top view, z = {grid.z_m:.3f} m", xlabel="x [m]", ylabel="y [m]", aspect="equal")
    side.contourf(grid.r_m, grid.h_m, grid.side, levels=[0.5, 1.5], colors=["#a1d99b"])
    side.axhline(0.0, color="k", lw=0.8)
    side.set(title="Side view (y = 0)", xlabel="radius R [m]", ylabel="height z [m]", aspect="equal")
    for axes in (top, side):
        axes.grid(True, alpha=0.3)
    return figure
