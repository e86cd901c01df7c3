"""Trace plots: the artists an engineer looks at carry the right data."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from shapely.affinity import translate
from shapely.geometry import Polygon
from test_store import ORIGIN_M, PROBE_M, RADIUS_M, circle_contour, circle_outline_table_m

from forcetrace.contour import Contour, ContourPoint
from forcetrace.errors import UsageError
from forcetrace.plot.combined import plot_all, trace_figure
from forcetrace.plot.data import ForceData, OutlineData
from forcetrace.plot.error import plot_error
from forcetrace.plot.force import plot_force
from forcetrace.plot.outline import plot_outline

OUTLINE_BASE = translate(Polygon(circle_outline_table_m()), *ORIGIN_M)
POLYGON_TOL_MM = 0.05  # the 64-gon outline departs from the true circle by 0.036 mm


@pytest.fixture
def figures():
    """Collects figures and clears them after the test."""
    made: list[Figure] = []
    yield made
    for figure in made:
        figure.clear()


def horizontal_levels(axes) -> set[float]:
    """The y of every horizontal line (axhline) on the axes."""
    levels = set()
    for line in axes.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1] and list(line.get_xdata()) == [0, 1]:
            levels.add(round(float(y[0]), 9))
    return levels


def scatter_of(axes) -> PathCollection:
    (scatter,) = [c for c in axes.collections if isinstance(c, PathCollection)]
    return scatter


def test_outline_scatter_one_dot_per_point_coloured_by_error(figures):
    contour = circle_contour(90, noise_m=4e-4)
    figure = plot_outline(OutlineData.from_contour(contour, OUTLINE_BASE, PROBE_M))
    figures.append(figure)
    axes, colourbar = figure.axes
    scatter = scatter_of(axes)
    assert np.allclose(scatter.get_offsets(), contour.p_base_m[:, :2] * 1e3, atol=1e-9)  # mm
    radial_mm = np.abs(np.hypot(*(contour.p_base_m[:, :2] - ORIGIN_M).T) - RADIUS_M - PROBE_M) * 1e3
    assert np.allclose(scatter.get_array(), radial_mm, atol=POLYGON_TOL_MM)
    assert colourbar.get_ylabel() == "error [mm]"
    assert axes.get_aspect() == 1.0 and "mm" in axes.get_xlabel()
    first = [line for line in axes.get_lines() if line.get_label() == "first contact"]
    assert np.allclose(np.ravel(first[0].get_xydata()), contour.p_base_m[0, :2] * 1e3)
    labels = {line.get_label() for line in axes.get_lines()} | {p.get_label() for p in axes.patches}
    assert {"true probe-centre path", "object outline"} <= labels


def test_force_plot_band_lines_and_magnitudes(figures):
    contour = circle_contour(50)
    figure = plot_force(ForceData.from_contour(contour))
    figures.append(figure)
    (axes,) = figure.axes
    assert horizontal_levels(axes) == {5.0, 10.0, 15.0}
    (trace,) = [line for line in axes.get_lines() if line.get_label() == "|F_xy| of recorded points"]
    expected_oz = np.hypot(contour.f_base_n[:, 0], contour.f_base_n[:, 1]) / 0.278013851
    assert np.allclose(trace.get_ydata(), expected_oz, rtol=1e-12)
    assert np.allclose(trace.get_xdata(), contour.t_s)  # against workstation time
    assert axes.get_xlabel() == "workstation time [s]"
    labels = {patch.get_label() for patch in axes.patches} | {line.get_label() for line in axes.get_lines()}
    assert "paper's force band 10-15 oz (eq 71)" in labels and "band top F_jam 15 oz (paper)" in labels


def test_force_plot_shows_every_peak_and_the_lockup_force_named_apart(figures):
    """Peaks between points are drawn at their time and height; the title's max is the largest
    of everything drawn; the simulator's 40 oz lock-up force is its own line, not F_jam."""
    contour = circle_contour(20)
    peaks_n = [(0.5 * contour.t_s[3] + 0.5 * contour.t_s[4], 27.3 * 0.278013851), (contour.t_s[10], 5.0)]
    figure = plot_force(ForceData.from_contour(contour, peaks_n=peaks_n, lockup_oz=40.0))
    figures.append(figure)
    (axes,) = figure.axes
    (peaks,) = [line for line in axes.get_lines() if line.get_label().startswith("peaks between")]
    assert np.allclose(peaks.get_xdata(), [p[0] for p in peaks_n])
    assert np.allclose(peaks.get_ydata(), [27.3, 5.0 / 0.278013851])
    assert "max 27.3 oz" in axes.get_title()
    assert horizontal_levels(axes) == {5.0, 10.0, 15.0, 40.0}
    assert any(line.get_label() == "jam (lock-up) force 40 oz (simulator)" for line in axes.get_lines())
    assert axes.get_ylim()[1] > 40.0


def test_true_path_is_drawn_above_the_points(figures):
    contour = circle_contour(30)
    figure = plot_outline(OutlineData.from_contour(contour, OUTLINE_BASE, PROBE_M))
    figures.append(figure)
    axes = figure.axes[0]
    (path,) = [line for line in axes.get_lines() if line.get_label() == "true probe-centre path"]
    assert path.get_zorder() > scatter_of(axes).get_zorder()


@pytest.mark.parametrize("kind", ["outline", "force", "all"])
def test_a_contour_without_truth_is_drawn_without_a_true_outline(kind, figures, tmp_path):
    figures.append(figure := trace_figure(kind, circle_contour(12), None, PROBE_M))
    labels = {line.get_label() for axes in figure.axes for line in axes.get_lines()}
    labels |= {patch.get_label() for axes in figure.axes for patch in axes.patches}
    assert "true probe-centre path" not in labels and "object outline" not in labels
    assert kind == "force" or "recorded points" in labels
    figure.savefig(tmp_path / f"{kind}.png", dpi=30)
    with pytest.raises(UsageError, match="no true outline"):
        trace_figure("error", circle_contour(12), None, PROBE_M)


def test_force_band_follows_arguments(figures):
    data = ForceData.from_contour(circle_contour(5), f_contact_min_oz=4.0, f_jam_oz=20.0)
    figures.append(figure := plot_force(data))
    assert horizontal_levels(figure.axes[0]) == {4.0, 12.0, 20.0}
    assert data.band_low_oz == 12.0


def test_error_components_show_a_shrunk_outline(figures):
    """Points 0.5 mm inside the true path: normal error -0.5 mm; at angle 0, e_x -0.5, e_y 0."""
    angle = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    r = RADIUS_M + PROBE_M - 5e-4
    contour = Contour([ContourPoint(np.zeros(5), np.array([ORIGIN_M[0] + r * np.cos(a),
                       ORIGIN_M[1] + r * np.sin(a), 0.02]), np.zeros(3), 0.0) for a in angle])
    data = OutlineData.from_contour(contour, OUTLINE_BASE, PROBE_M)
    figures.append(figure := plot_error(data))
    lines = {line.get_label(): line.get_ydata() for line in figure.axes[0].get_lines()}
    assert np.allclose(lines["normal (− inside)"], -0.5, atol=POLYGON_TOL_MM)
    assert np.isclose(lines["e_x"][0], -0.5, atol=POLYGON_TOL_MM) and abs(lines["e_y"][0]) < POLYGON_TOL_MM
    assert np.isclose(lines["e_y"][10], -0.5, atol=POLYGON_TOL_MM)  # at 90 degrees: along y
    assert np.isclose(data.rms_error_mm, 0.5, atol=POLYGON_TOL_MM)


def test_all_in_one_figure_saves_png(tmp_path, figures):
    contour = circle_contour(30)
    outline = OutlineData.from_contour(contour, OUTLINE_BASE, PROBE_M)
    figures.append(figure := plot_all(outline, ForceData.from_contour(contour), title="trace 1"))
    titles = [axes.get_ylabel() for axes in figure.axes]
    assert titles == ["y [mm]", "error [mm]", "|F_xy| [oz]", "error [mm]"]  # outline, colourbar, force, error
    figure.savefig(tmp_path / "all.png", dpi=50)
    assert (tmp_path / "all.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kind", ["outline", "force", "error", "all"])
def test_every_kind_plots_an_empty_contour(kind, figures, tmp_path):
    figures.append(figure := trace_figure(kind, Contour(), OUTLINE_BASE, PROBE_M))
    figure.savefig(tmp_path / f"{kind}.png", dpi=30)


def test_unknown_kind_and_no_pyplot_state():
    import matplotlib.pyplot as plt

    with pytest.raises(UsageError, match="kinds are outline, force, error, all"):
        trace_figure("pie", circle_contour(3), OUTLINE_BASE, PROBE_M)
    trace_figure("all", circle_contour(3), OUTLINE_BASE, PROBE_M).clear()
    assert plt.get_fignums() == []  # figures are plain Figure objects: nothing leaks into pyplot


def test_plot_of_a_trace_without_outline_draws_the_contour_alone(tmp_path, capsys):
    """An imported trace has no true outline: `plot` draws the points, no 'true' anything."""
    from forcetrace.cli import main
    from forcetrace.contour import TraceStatus
    from forcetrace.store import Library

    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = library.begin_trace(shape="imported", outline_table_m=[], table_origin_m=ORIGIN_M,
                                       probe_radius_m=PROBE_M, profile="ideal", algorithm="paper",
                                       parameters={}, seed=0)
        for point in circle_contour(20).points:
            library.add_point(trace_id, point)
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
    out = tmp_path / "p.png"
    assert main(["plot", str(trace_id), "--db", str(db), "-o", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG" and f"wrote {out}" in capsys.readouterr().err
