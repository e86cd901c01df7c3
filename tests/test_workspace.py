"""`forcetrace workspace`: the reachable region above the table, the table and the part drawn."""

from __future__ import annotations

import pytest
from shapely.geometry import box

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.cli import main
from forcetrace.plot.reach_map import TableView, height_range_m, plot_workspace, reachable_grid


@pytest.mark.parametrize("z", ["5", "-0.05", "nan"])
def test_heights_outside_the_arms_range_are_one_line_errors(z, tmp_path, capsys):
    assert main(["workspace", "-o", str(tmp_path / "w.png"), "--z", z]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "outside the arm's range" in err and "give a height from" in err
    assert not (tmp_path / "w.png").exists()


def test_reachable_heights_start_at_the_table_top_and_end_below_full_stretch():
    low, high = height_range_m(DEFAULT_GEOMETRY)
    stretch = DEFAULT_GEOMETRY.l1 + DEFAULT_GEOMETRY.l2 + DEFAULT_GEOMETRY.l3 - DEFAULT_GEOMETRY.l5
    assert low == 0.0 and 0.4 < high <= stretch + 1e-9


def test_plot_draws_table_part_and_legend_and_nothing_below_the_table():
    grid = reachable_grid(DEFAULT_GEOMETRY, z_m=0.02, n=15)
    assert grid.h_m.min() >= 0.0 and grid.x_m.min() < -0.3  # the whole circle, no cut at -0.1
    table = TableView((0.3, 0.0), (0.1, 0.1, 0.005), part_base=box(0.28, -0.02, 0.32, 0.02),
                      part_height_m=0.04, part_name="square")
    figure = plot_workspace(grid, table)
    top = figure.axes[0]
    labels = [text.get_text() for legend in figure.legends for text in legend.get_texts()]
    assert "force table" in labels and "part: square" in labels
    assert any(label.startswith("reachable at z = 0.020 m") for label in labels)
    (plate,) = [p for p in top.patches if p.get_label() == "force table"]
    assert plate.get_xy() == pytest.approx((0.2, -0.1)) and plate.get_width() == pytest.approx(0.2)
