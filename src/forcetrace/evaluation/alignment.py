"""Best-fit rigid alignment of a closed outline onto measured points (evaluation layer).

A nominal ring (a drawing's outline, or a probe path) is given in its own frame; measured
points in another (the force-table frame). The fit finds the rigid transform

    p_points = R(rotation) p_ring + (dx, dy)

(rotation about the ring frame's origin, then translation) that minimises the points' signed
distances to the transformed ring: their sum of squares (``least-squares``, what CMM software
calls a Gaussian best fit) or their largest magnitude (``minimax``, Chebyshev: the minimum zone
of a profile tolerance). No prior placement is assumed: a global start (principal axes and
rotations every 15 degrees, centroids matched) is refined by Gauss-Newton; minimax is then
polished by sequential linear Chebyshev steps (Lawson's reweighting). Symmetric rings have several
equally good fits; one of them is returned.

Signed distance: + outside the ring's polygon, - inside. Lengths in [m], angles in [rad].
numpy and shapely only (a 3-parameter fit needs no scipy).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import LinearRing, Polygon

from forcetrace.errors import ForcetraceError

FIT_METHODS = ("least-squares", "minimax")
"""Fit criteria: sum of squared signed distances, or the largest |distance|."""

START_STEP_DEG = 15.0
"""Spacing of the rotations tried as global starts [deg]."""

COARSE_POINTS = 64
"""Points (evenly picked along the contour) the global starts are scored on; the refinement
uses all of them."""

COARSE_RING_M = 2e-3
"""The global starts are scored on the ring simplified to this fraction of its size."""

REFINED_STARTS = 4
"""The best few global starts are refined on every point."""

EQUAL_FIT = 1e-3
"""Fits whose costs differ by less than this fraction are equivalent (a symmetric part):
the one with the smallest rotation is reported."""

EQUAL_RMS_M = 1e-7
"""...and so are fits whose rms distances differ by less than this [m] (0.1 um)."""

STEP_TOLERANCE_M = 1e-10
"""A refinement stops when its step moves no point by more than this [m] (0.1 nm)."""

MIN_POINTS = 3
"""Fewest points a fit accepts (three unknowns)."""


class AlignmentError(ForcetraceError, ValueError):
    """Points or a ring a fit cannot use (too few points, an empty ring, an unknown method)."""


@dataclass(frozen=True)
class RigidTransform:
    """p_to = R(rotation_rad) p_from + (dx_m, dy_m), in the xy plane.

    Attributes:
        rotation_rad: Counter-clockwise rotation about the from-frame origin [rad].
        dx_m, dy_m: Translation applied after the rotation [m].
    """

    rotation_rad: float = 0.0
    dx_m: float = 0.0
    dy_m: float = 0.0

    @property
    def matrix(self) -> np.ndarray:
        """The rotation matrix R, shape (2, 2)."""
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        return np.array([[c, -s], [s, c]])

    def apply(self, xy_m: ArrayLike) -> np.ndarray:
        """Points carried from the from-frame to the to-frame, (n, 2) [m]."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        return xy @ self.matrix.T + np.array([self.dx_m, self.dy_m])

    def inverse_apply(self, xy_m: ArrayLike) -> np.ndarray:
        """Points carried from the to-frame back to the from-frame, (n, 2) [m]."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        return (xy - np.array([self.dx_m, self.dy_m])) @ self.matrix

    @property
    def rotation_deg(self) -> float:
        """The rotation in degrees, in (-180, 180]."""
        deg = math.degrees(self.rotation_rad) % 360.0
        return deg - 360.0 if deg > 180.0 else deg


@dataclass(frozen=True)
class Fit:
    """A best fit and the signed distances it leaves.

    Attributes:
        transform: Carries ring coordinates onto the points' frame.
        distances_m: Signed distance of each point to the transformed ring, (n,) [m].
        method: "least-squares" or "minimax".
    """

    transform: RigidTransform
    distances_m: np.ndarray
    method: str

    @property
    def rms_m(self) -> float:
        """Root mean square of the signed distances [m]."""
        return float(np.sqrt(np.mean(self.distances_m**2)))

    @property
    def max_abs_m(self) -> float:
        """Largest |signed distance| [m]."""
        return float(np.max(np.abs(self.distances_m)))


class RingDistance:
    """Signed distances of points to a fixed closed ring, and their outward normals.

    Nearest points are found segment by segment in numpy (exact, vectorised over points and
    segments in chunks); the sign comes from shapely's point-in-polygon test.

    Args:
        ring_xy_m: The ring's vertices, shape (k, 2), k >= 3, [m] (closed implicitly).
    """

    _CHUNK = 2_000_000
    """Point-segment pairs handled at once (bounds the memory of one evaluation)."""

    def __init__(self, ring_xy_m: ArrayLike):
        xy = np.asarray(ring_xy_m, dtype=float).reshape(-1, 2)
        if len(xy) < 3 or not np.all(np.isfinite(xy)):
            raise AlignmentError("a ring needs at least 3 finite [x, y] vertices in m")
        self.ring = LinearRing(xy)
        self.polygon = shapely.make_valid(Polygon(self.ring))
        shapely.prepare(self.polygon)
        self.size_m = float(max(np.ptp(xy, axis=0)))
        self.centroid_m = np.array(self.polygon.centroid.coords[0]) if not self.polygon.is_empty \
            else xy.mean(axis=0)
        closed = np.vstack([xy, xy[:1]])
        self._a, self._ab = closed[:-1], np.diff(closed, axis=0)
        self._ab2 = np.maximum(np.einsum("ij,ij->i", self._ab, self._ab), 1e-300)
        outward = np.column_stack([self._ab[:, 1], -self._ab[:, 0]]) / np.sqrt(self._ab2)[:, None]
        self._edge_normals = outward if self.ring.is_ccw else -outward

    @property
    def vertices_m(self) -> np.ndarray:
        """The ring's vertices, (k, 2) [m], first not repeated."""
        return self._a.copy()

    def signed(self, xy_m: np.ndarray) -> np.ndarray:
        """Signed distances (n,) [m] of points (n, 2): + outside the ring's polygon."""
        return self.signed_and_normals(xy_m)[0]

    def signed_and_normals(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (n,) [m] and unit outward normals (n, 2) at the nearest ring points."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        nearest, segment = self._nearest(xy)
        offset = xy - nearest
        length = np.linalg.norm(offset, axis=1)
        inside = shapely.contains_xy(self.polygon, xy[:, 0], xy[:, 1])
        sign = np.where(inside, -1.0, 1.0)
        normals = offset * (sign / np.maximum(length, 1e-300))[:, None]
        flat = length < 1e-12 * max(self.size_m, 1e-9)
        normals[flat] = self._edge_normals[segment[flat]]
        return sign * length, normals

    def _nearest(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest ring point (n, 2) [m] and its segment index (n,) for each point."""
        nearest = np.empty_like(xy)
        segment = np.empty(len(xy), dtype=int)
        ax, ay = self._a[:, 0], self._a[:, 1]
        bx, by = self._ab[:, 0], self._ab[:, 1]
        rows = max(1, self._CHUNK // len(self._a))
        for lo in range(0, len(xy), rows):
            px, py = xy[lo:lo + rows, 0:1], xy[lo:lo + rows, 1:2]
            apx, apy = px - ax, py - ay
            t = np.clip((apx * bx + apy * by) / self._ab2, 0.0, 1.0)
            dx, dy = apx - t * bx, apy - t * by
            k = np.argmin(dx * dx + dy * dy, axis=1)
            rows_here = np.arange(len(k))
            tk = t[rows_here, k]
            nearest[lo:lo + rows, 0] = ax[k] + tk * bx[k]
            nearest[lo:lo + rows, 1] = ay[k] + tk * by[k]
            segment[lo:lo + rows] = k
        return nearest, segment


def fit_ring(points_m: ArrayLike, ring_xy_m: ArrayLike, *, method: str = "least-squares",
             offset_m: float = 0.0) -> Fit:
    """Best rigid fit of a ring (its own frame) onto points (another frame), globally.

    Args:
        points_m: Measured points, shape (n, 2), n >= 3, [m] in the points' frame.
        ring_xy_m: The nominal ring's vertices, shape (k, 2), [m] in its own frame.
        method: "least-squares" or "minimax".
        offset_m: Offset the ring outwards by this much before fitting [m] (the probe radius:
            a probe centre touching the outline lies on the outline offset by its radius).

    Returns:
        The fit: transform ring -> points frame, signed distances of the points.

    Raises:
        AlignmentError: fewer than MIN_POINTS finite points, a bad ring, an unknown method.
    """
    if method not in FIT_METHODS:
        raise AlignmentError(f"fit method {method!r} is not valid; valid: {', '.join(FIT_METHODS)}")
    points = _points(points_m)
    ring = offset_ring(ring_xy_m, offset_m)
    target = RingDistance(ring)
    coarse = points[np.linspace(0, len(points) - 1, min(len(points), COARSE_POINTS)).astype(int)]
    rough = RingDistance(_simplified(ring, COARSE_RING_M * target.size_m))
    scored = sorted((_refine_lsq(coarse, rough, start, iterations=6) for start in _starts(points, rough)),
                    key=lambda fit: fit[1])
    transform = _preferred([_refine_lsq(points, target, start, iterations=60)
                            for start in _distinct([t for t, _ in scored], REFINED_STARTS)],
                           slack_m2=len(points) * EQUAL_RMS_M**2)
    if method == "minimax":
        transform = _refine_minimax(points, target, transform)
    return Fit(transform=transform, distances_m=signed_distances(points, target, transform),
               method=method)


def offset_ring(ring_xy_m: ArrayLike, offset_m: float) -> np.ndarray:
    """The ring's polygon offset outwards by offset_m [m] (round corners), vertices (k, 2)."""
    xy = np.asarray(ring_xy_m, dtype=float).reshape(-1, 2)
    if offset_m == 0.0:
        return xy
    polygon = shapely.make_valid(Polygon(xy)).buffer(offset_m, quad_segs=64)
    if polygon.is_empty or polygon.geom_type != "Polygon":
        raise AlignmentError(f"the outline offset by {offset_m * 1e3:.3g} mm is not one polygon")
    return np.asarray(polygon.exterior.coords)[:-1]


def _distinct(transforms: list[RigidTransform], count: int) -> list[RigidTransform]:
    """The first `count` transforms whose rotations differ by more than a degree."""
    chosen: list[RigidTransform] = []
    for t in transforms:
        if all(abs((t.rotation_deg - c.rotation_deg + 180.0) % 360.0 - 180.0) > 1.0 for c in chosen):
            chosen.append(t)
        if len(chosen) == count:
            break
    return chosen


def _preferred(fits: list[tuple[RigidTransform, float]], *, slack_m2: float) -> RigidTransform:
    """The best fit; among equally good ones (a symmetric part's) the smallest rotation."""
    best_cost = min(cost for _, cost in fits)
    equal = [t for t, cost in fits if cost <= best_cost * (1.0 + EQUAL_FIT) + slack_m2]
    return min(equal, key=lambda t: abs(t.rotation_deg))


def _simplified(ring_xy_m: np.ndarray, tolerance_m: float) -> np.ndarray:
    """The ring with vertices within tolerance_m [m] of their neighbours' chord dropped."""
    polygon = Polygon(ring_xy_m).simplify(tolerance_m, preserve_topology=True)
    coords = np.asarray(polygon.exterior.coords)[:-1] if not polygon.is_empty else ring_xy_m
    return coords if len(coords) >= 3 else ring_xy_m


def signed_distances(points_m: np.ndarray, target: RingDistance, transform: RigidTransform) -> np.ndarray:
    """Signed distances (n,) [m] of points to the target ring carried by `transform`."""
    return target.signed(transform.inverse_apply(points_m))


def _points(points_m: ArrayLike) -> np.ndarray:
    points = np.asarray(points_m, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or not np.all(np.isfinite(points)):
        raise AlignmentError("points must be finite [x, y] pairs in m, shape (n, 2)")
    if len(points) < MIN_POINTS:
        raise AlignmentError(f"a fit needs at least {MIN_POINTS} points, got {len(points)}")
    return points


def _starts(points: np.ndarray, target: RingDistance) -> list[RigidTransform]:
    """Global starts: centroids matched, rotations every START_STEP_DEG plus principal axes."""
    centre = _centroid(points)
    angles = [math.radians(a) for a in np.arange(0.0, 360.0, START_STEP_DEG)]
    ring_xy = target.vertices_m
    axis = _principal_angle(points) - _principal_angle(ring_xy)
    angles += [axis, axis + math.pi]
    starts = []
    for angle in angles:
        rotation = RigidTransform(angle).matrix
        shift = centre - rotation @ target.centroid_m
        starts.append(RigidTransform(angle, float(shift[0]), float(shift[1])))
    return starts


def _centroid(points: np.ndarray) -> np.ndarray:
    """The centroid of the closed polyline through the points, weighted by segment length
    (uneven spacing does not bias it, self-intersections do not matter)."""
    ends = np.roll(points, -1, axis=0)
    length = np.linalg.norm(ends - points, axis=1)
    if float(length.sum()) <= 0.0:
        return points.mean(axis=0)
    return np.asarray(((points + ends) / 2.0 * length[:, None]).sum(axis=0) / length.sum())


def _principal_angle(xy: np.ndarray) -> float:
    """Direction of the major principal axis of a point set [rad]."""
    centred = xy - xy.mean(axis=0)
    eigenvalues, vectors = np.linalg.eigh(centred.T @ centred)
    major = vectors[:, int(np.argmax(eigenvalues))]
    return math.atan2(major[1], major[0])


def refine_least_squares(points_m: np.ndarray, target: RingDistance, start: RigidTransform, *,
                         iterations: int = 60) -> RigidTransform:
    """The least-squares fit reached from `start` (a local refinement: no global search).

    Args:
        points_m: Measured points, (n, 2), [m].
        target: The ring (already offset by the probe radius).
        start: A transform near the answer.
        iterations: Most Gauss-Newton steps.
    """
    return _refine_lsq(np.asarray(points_m, dtype=float), target, start, iterations=iterations)[0]


def refine_minimum_zone(points_m: np.ndarray, target: RingDistance, start: RigidTransform) -> RigidTransform:
    """The minimum-zone (minimax) fit reached from `start` (a local refinement).

    Args:
        points_m: Measured points, (n, 2), [m].
        target: The ring (already offset by the probe radius).
        start: A transform near the answer (the least-squares fit).
    """
    return _refine_minimax(np.asarray(points_m, dtype=float), target, start)


def _refine_lsq(points: np.ndarray, target: RingDistance, start: RigidTransform, *,
                iterations: int) -> tuple[RigidTransform, float]:
    """Gauss-Newton on the sum of squared signed distances, with step halving; (fit, cost [m^2])."""
    transform = start
    d, normals = target.signed_and_normals(transform.inverse_apply(points))
    cost = float(np.sum(d**2))
    for _ in range(iterations):
        step = _gauss_newton_step(points, transform, d, normals)
        trial = _descend(points, target, transform, step, lambda dist: float(np.sum(dist**2)), cost)
        if trial is None:
            break
        gain = cost - trial[2]
        transform, (d, normals), cost = trial[0], trial[1], trial[2]
        if gain <= 1e-10 * cost or _small(step, points):
            break
    return transform, cost


def _descend(points: np.ndarray, target: RingDistance, transform: RigidTransform, step: np.ndarray,
             cost_of: Callable[[np.ndarray], float], cost: float
             ) -> tuple[RigidTransform, tuple[np.ndarray, np.ndarray], float] | None:
    """Halve `step` until cost_of(distances) drops below `cost`: (transform, (d, normals), cost),
    or None when the step has become too small to matter."""
    for _halving in range(20):
        if _small(step, points):
            return None
        trial = _compose(transform, step)
        d_trial, n_trial = target.signed_and_normals(trial.inverse_apply(points))
        trial_cost = cost_of(d_trial)
        if trial_cost < cost:
            return trial, (d_trial, n_trial), trial_cost
        step = step / 4.0
    return None


def _small(step: np.ndarray, points: np.ndarray) -> bool:
    """True when a step moves no point by more than STEP_TOLERANCE_M."""
    radius = float(np.max(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    return bool(abs(step[0]) * radius + math.hypot(step[1], step[2]) < STEP_TOLERANCE_M)


def _gauss_newton_step(points: np.ndarray, transform: RigidTransform, d: np.ndarray,
                       normals: np.ndarray) -> np.ndarray:
    """(d_rotation [rad], d_dx [m], d_dy [m]) lowering sum d^2, from the linearised distances.

    u = R^T (p - t) are the points in the ring frame; dd/dtheta = -n . (J u) and
    dd/dt = -(R n), with J the 90-degree rotation and n the outward normal in the ring frame.
    """
    step, *_ = np.linalg.lstsq(_jacobian(points, transform, normals), -d, rcond=None)
    return step


def _jacobian(points: np.ndarray, transform: RigidTransform, normals: np.ndarray) -> np.ndarray:
    """d(signed distance)/d(rotation, dx, dy), shape (n, 3), at the current transform."""
    u = transform.inverse_apply(points)
    ju = np.column_stack([-u[:, 1], u[:, 0]])
    rn = normals @ transform.matrix.T
    return np.column_stack([-np.einsum("ij,ij->i", normals, ju), -rn[:, 0], -rn[:, 1]])


def _compose(transform: RigidTransform, step: np.ndarray) -> RigidTransform:
    return RigidTransform(transform.rotation_rad + float(step[0]), transform.dx_m + float(step[1]),
                          transform.dy_m + float(step[2]))


def _refine_minimax(points: np.ndarray, target: RingDistance, start: RigidTransform, *,
                    iterations: int = 30) -> RigidTransform:
    """Sequential linear Chebyshev fit on max |signed distance| from the least-squares fit.

    Each outer step linearises the distances (as Gauss-Newton does) and solves the linear
    minimax problem min_delta max_i |d_i + J_i delta| by Lawson's reweighted least squares;
    the step is halved until the true largest distance goes down.
    """
    transform = start
    d, normals = target.signed_and_normals(transform.inverse_apply(points))
    worst = float(np.max(np.abs(d)))
    for _ in range(iterations):
        step = _lawson_step(_jacobian(points, transform, normals), d)
        trial = _descend(points, target, transform, step, lambda dist: float(np.max(np.abs(dist))), worst)
        if trial is None:
            break
        gain = worst - trial[2]
        transform, (d, normals), worst = trial[0], trial[1], trial[2]
        if gain <= 1e-9 * worst:
            break
    return _compass(points, target, transform, worst)


def _compass(points: np.ndarray, target: RingDistance, start: RigidTransform, worst: float) -> RigidTransform:
    """Compass search on max |distance|: try +-h along the rotation (as arc length at the
    points' radius) and both shifts, h from 10 um down to 1 nm; move while it improves.

    The largest distance is not smooth, so a linearised step can stall on a ridge; this makes
    sure no transform a few nanometres to micrometres away along an axis fits better.
    """
    radius = max(float(np.max(np.linalg.norm(points - points.mean(axis=0), axis=1))), 1e-9)
    transform = start
    for h_m in 10.0 ** np.arange(-5.0, -9.5, -0.5):
        improved = True
        while improved:
            improved = False
            for step in np.vstack([np.eye(3), -np.eye(3)]) * h_m:
                trial = _compose(transform, step / np.array([radius, 1.0, 1.0]))
                trial_worst = float(np.max(np.abs(signed_distances(points, target, trial))))
                if trial_worst < worst:
                    transform, worst, improved = trial, trial_worst, True
                    break
    return transform


def _lawson_step(jacobian: np.ndarray, d: np.ndarray, *, iterations: int = 300) -> np.ndarray:
    """delta minimising max |d + J delta| (Lawson's algorithm: weights w_i *= |r_i|).

    Each pass solves the 3 x 3 weighted normal equations (a tiny ridge keeps a free rotation,
    a circle's, from making them singular).
    """
    weights = np.full(len(d), 1.0 / len(d))
    step = np.zeros(jacobian.shape[1])
    best_step, best_worst = step, float(np.max(np.abs(d)))
    for _ in range(iterations):
        weighted = jacobian * weights[:, None]
        normal = jacobian.T @ weighted
        normal += np.eye(len(normal)) * (1e-12 * float(np.trace(normal)) + 1e-300)
        step = np.linalg.solve(normal, -(weighted.T @ d))
        residual = np.abs(d + jacobian @ step)
        worst = float(residual.max())
        if worst < best_worst:
            best_step, best_worst = step, worst
        updated = weights * residual
        total = float(updated.sum())
        if total <= 0.0 or float(np.max(np.abs(updated / total - weights))) < 1e-10:
            break
        weights = updated / total
    return best_step
