"""Data behind the trace plots, computed before anything is drawn.

Errors are measured against the true probe-centre path (the object outline offset by the probe
radius, ``forcetrace.evaluation.metrics``, the only reader of a true outline). For each recorded point p, the nearest point n on the path gives
the error vector e = p - n with components e_x, e_y in the base frame, and the signed normal
error: |e|, negative when p lies inside the path (the recorded outline has shrunk there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon

from forcetrace.contour import Contour
from forcetrace.evaluation.metrics import point_errors_m, probe_centre_path
from forcetrace.units import newtons_to_ozf


@dataclass(frozen=True)
class OutlineData:
    """Recorded points against the ground truth.

    Attributes:
        p_xy_m: Recorded tip centres, shape (n, 2), in [m] in the base frame.
        error_m: Distance of each point to the true path, shape (n,), in [m].
        signed_error_m: The same, negative inside the path, shape (n,), in [m].
        error_xy_m: Error vector point minus nearest path point, shape (n, 2), in [m].
        outline_xy_m: True object outline (closed ring), shape (k, 2), in [m], base frame.
        path_xy_m: True probe-centre path (closed ring), shape (m, 2), in [m], base frame.
    """

    p_xy_m: np.ndarray
    error_m: np.ndarray
    signed_error_m: np.ndarray
    error_xy_m: np.ndarray
    outline_xy_m: np.ndarray
    path_xy_m: np.ndarray

    @classmethod
    def from_contour(cls, contour: Contour, outline_base: Polygon, probe_radius_m: float) -> OutlineData:
        """Measure a contour against the true outline.

        Args:
            contour: The recorded contour (base frame).
            outline_base: True object outline, in [m] in the base frame.
            probe_radius_m: Probe tip radius [m].
        """
        path = probe_centre_path(outline_base, probe_radius_m)
        p_xy = contour.p_base_m[:, :2]
        points = shapely.points(p_xy)
        nearest = shapely.get_coordinates(shapely.line_interpolate_point(
            path, shapely.line_locate_point(path, points))).reshape(-1, 2)
        error = point_errors_m(p_xy, path)
        inside = shapely.contains_xy(Polygon(path.coords), p_xy[:, 0], p_xy[:, 1])
        return cls(p_xy_m=p_xy, error_m=error, signed_error_m=np.where(inside, -error, error),
                   error_xy_m=p_xy - nearest, outline_xy_m=np.asarray(outline_base.exterior.coords),
                   path_xy_m=np.asarray(path.coords))

    @property
    def rms_error_mm(self) -> float:
        """Root-mean-square distance to the true path [mm] (NaN without points)."""
        return float(np.sqrt(np.mean(self.error_m**2)) * 1000.0) if len(self.error_m) else float("nan")


@dataclass(frozen=True)
class ForceData:
    """Contact force magnitude per point, the peaks between points and the force levels.

    Attributes:
        f_xy_oz: |F_xy| per recorded point, shape (n,), in [oz].
        f_contact_min_oz: Contact threshold F_contact_min [oz] (paper: 5, eq 70).
        f_jam_oz: Top of the paper's force band F_jam [oz] (paper: 15, eq 71).
        t_s: Workstation time of each recorded point, shape (n,), in [s].
        peak_t_s: Workstation time of each force peak above F_jam between points (approach,
            corners), shape (m,), in [s] (`forcetrace.tracing.peaks`).
        peak_oz: |F_xy| of each peak, shape (m,), in [oz].
        lockup_oz: The simulator's jam (lock-up) force F_jam_max [oz], where the actuators
            saturate and the controller locks up; None when unknown (not the paper's F_jam).
        max_force_oz: The trace's own peak force (its stored ``max_force_oz``: the largest
            reading of the whole trace, between points too) [oz], or None if not stored.
    """

    f_xy_oz: np.ndarray
    f_contact_min_oz: float = 5.0
    f_jam_oz: float = 15.0
    t_s: np.ndarray | None = None
    peak_t_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    peak_oz: np.ndarray = field(default_factory=lambda: np.empty(0))
    lockup_oz: float | None = None
    max_force_oz: float | None = None

    @classmethod
    def from_contour(cls, contour: Contour, *, f_contact_min_oz: float = 5.0,
                     f_jam_oz: float = 15.0, peaks_n: list[tuple[float, float]] | None = None,
                     lockup_oz: float | None = None, max_force_oz: float | None = None) -> ForceData:
        """|F_xy| in [oz] of every point of a contour, with the band limits in [oz].

        Args:
            contour: The recorded contour.
            f_contact_min_oz, f_jam_oz: The paper's contact threshold and band top [oz].
            peaks_n: (t_s [s], |F_xy| [N]) of each peak between points, or None.
            lockup_oz: The simulator's jam (lock-up) force [oz], or None.
            max_force_oz: The trace's stored peak force [oz], or None.
        """
        f = contour.f_base_n
        peaks = np.asarray(peaks_n or [], dtype=float).reshape(-1, 2)
        return cls(np.asarray(newtons_to_ozf(np.hypot(f[:, 0], f[:, 1])), dtype=float),
                   f_contact_min_oz, f_jam_oz, t_s=contour.t_s, peak_t_s=peaks[:, 0],
                   peak_oz=np.asarray(newtons_to_ozf(peaks[:, 1]), dtype=float), lockup_oz=lockup_oz,
                   max_force_oz=max_force_oz)

    @property
    def band_low_oz(self) -> float:
        """Lower band limit (F_jam + F_contact_min) / 2 (eq 71) [oz]."""
        return 0.5 * (self.f_jam_oz + self.f_contact_min_oz)

    @property
    def band_fraction(self) -> float:
        """Fraction of points strictly inside the band (NaN without points)."""
        inside = (self.f_xy_oz > self.band_low_oz) & (self.f_xy_oz < self.f_jam_oz)
        return float(np.mean(inside)) if len(inside) else float("nan")

    @property
    def max_oz(self) -> float:
        """The trace's peak force [oz]: the stored ``max_force_oz`` when known (it counts every
        reading), else the largest of the points and peaks shown (NaN if none)."""
        stored = [] if self.max_force_oz is None else [self.max_force_oz]
        every = np.concatenate([self.f_xy_oz, self.peak_oz, stored])
        return float(np.max(every)) if len(every) else float("nan")
