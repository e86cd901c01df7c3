"""`forcetrace inspect` as a metrologist runs it: fixtured and datum alignments, what the ball
cannot reach, the uncertainty and the decision, partial traces, CAD out and back in.

One simulated improved trace (module-scoped: a trace takes seconds) and synthetic library
traces for the rest."""

from __future__ import annotations

import json
import math

import ezdxf
import numpy as np
import pytest
from test_inspection import BRACKET_M, BRACKET_MM, ORIGIN_M, PLACED, PROBE_M, exit_code, on_path, run, write_dxf

from forcetrace.cli import main
from forcetrace.contour import ContourPoint, TraceStatus
from forcetrace.store import Library


def inspect_json(capsys, *argv) -> tuple[int, dict]:
    code, out, _ = run(capsys, "inspect", *argv, "--json")
    return code, json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def square_off_fixture(tmp_path_factory):
    """An improved trace (paper workstation, calibrated on the square as an inspection would
    be) of the library square, placed 0.5 mm off its fixture in x: (library, trace id)."""
    folder = tmp_path_factory.mktemp("square")
    db = folder / "lib.db"
    assert main(["calibrate", "--shape", "square", "--profile", "paper", "--seed", "3", "--db", str(db),
                 "--json", "--quiet"]) == 0
    code = main(["trace", "--shape", "square", "--place", "0.0005,0,0", "--profile", "paper",
                 "--algorithm", "improved", "--seed", "3", "--db", str(db), "--json", "--quiet"])
    assert code == 0
    with Library.open(db, readonly=True) as library:
        (record,) = library.traces()
    return db, record.trace_id


def test_fixtured_inspection_sees_the_part_off_its_fixture_the_best_fit_does_not(square_off_fixture, capsys):
    db, trace_id = square_off_fixture
    code, best = inspect_json(capsys, trace_id, "--nominal", "square", "--db", db)
    assert code == 0 and best["decision"] == "conforms" and best["verdict"] == "within tolerance"
    assert abs(best["dx_mm"] - 0.5) < 0.35  # the best fit finds the part where it is
    code, fixtured = inspect_json(capsys, trace_id, "--nominal", "square", "--db", db, "--fit", "none",
                                  "--nominal-place", "0,0,0")
    assert code == 1 and fixtured["profile_mm"] >= 1.0 and fixtured["decision"] == "does not conform"
    assert fixtured["dx_mm"] == 0.0 and fixtured["rotation_deg"] == 0.0 and fixtured["fit"] == "none"
    assert fixtured["uncertainty_terms_mm"]["fit"] == 0.0


def test_uncertainty_of_an_improved_trace(square_off_fixture, capsys):
    db, trace_id = square_off_fixture
    _, report = inspect_json(capsys, trace_id, "--nominal", "square", "--db", db)
    assert 0.005 <= report["uncertainty_mm"] <= 0.1
    terms = report["uncertainty_terms_mm"]
    assert terms["force_noise"] > 0 and terms["encoder"] > 0 and terms["fit"] > 0
    assert report["uncertainty_mm"] == pytest.approx(
        2 * math.sqrt(sum(v**2 for v in terms.values() if v is not None)))
    assert report["not_inspected_mm"] == 0.0 and report["not_inspected"] == []  # a convex part
    assert report["profile_two_value_mm"] == pytest.approx([max(0, report["max_deviation_mm"]),
                                                            max(0, -report["min_deviation_mm"])])
    code, text, _ = run(capsys, "inspect", trace_id, "--nominal", "square", "--db", db)
    assert code == 0 and f"U = {report['uncertainty_mm']:.3f} mm, k = 2" in " ".join(text.split())


def test_fit_lines_arcs_of_an_improved_polygon_trace_is_one_line_per_edge_and_reads_back(
        square_off_fixture, tmp_path, capsys):
    db, trace_id = square_off_fixture
    drawing = tmp_path / "traced.dxf"
    code, out, _ = run(capsys, "parts", "export", trace_id, "--db", db, "--dxf", drawing, "--fit-lines-arcs", "0.1")
    # 0.1 mm: the trace's own expanded uncertainty is 0.065 mm (a corner's spike passes 0.05)
    assert code == 0 and "OUTLINE as 4 lines and 0 arcs within 0.1 mm" in out
    (outline,) = [e for e in ezdxf.readfile(drawing).modelspace() if e.dxf.layer == "OUTLINE"]
    assert [b for *_, b in outline.get_points("xyseb")] == [0.0] * 4
    # forcetrace's own export is a nominal: the estimated outline against the library square
    code, back = inspect_json(capsys, trace_id, "--nominal", drawing, "--layer", "OUTLINE", "--db", db)
    assert back["profile_mm"] < 0.5 and back["points"] > 100


def synthetic(db, *, status: TraceStatus = TraceStatus.COMPLETE, keep: int = 240) -> int:
    """A trace of the placed bracket (test_inspection's), its first `keep` points, finished as `status`."""
    table = PLACED.apply(on_path(BRACKET_M, 240))[:keep] + np.random.default_rng(3).normal(0.0, 1e-5, (keep, 2))
    with Library.open(db) as library:
        trace_id = library.begin_trace(shape="bracket", outline_table_m=PLACED.apply(BRACKET_M).tolist(),
                                       table_origin_m=ORIGIN_M, probe_radius_m=PROBE_M, profile="ideal",
                                       algorithm="paper", parameters={})
        for i, xy in enumerate(table):
            library.add_point(trace_id, ContourPoint(np.zeros(5), np.array([xy[0] + ORIGIN_M[0], xy[1] + ORIGIN_M[1],
                                                                            0.02]), np.array([1.0, 0, 0]), 0.1 * i))
        library.finish_trace(trace_id, status, {})
    return trace_id


def test_a_concave_corner_is_not_inspected_and_full_coverage_can_be_required(tmp_path, capsys):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = synthetic(db)
    code, report = inspect_json(capsys, trace_id, "--nominal", drawing, "--db", db)
    assert code == 0 and report["verdict"] == "within tolerance where inspected"
    (stretch,) = report["not_inspected"]  # the bracket's one concave corner, at (14, 8) mm
    assert report["not_inspected_mm"] == pytest.approx(2 * PROBE_M * 1e3, abs=0.12)
    assert np.allclose(sorted([stretch["start_mm"], stretch["end_mm"]]), [[14.0, 9.45], [15.45, 8.0]], atol=0.01)
    code, _ = inspect_json(capsys, trace_id, "--nominal", drawing, "--db", db, "--require-full-coverage")
    assert code == 1
    code, out, _ = run(capsys, "inspect", trace_id, "--nominal", drawing, "--db", db, "-o", tmp_path / "map.png")
    assert code == 0 and "where inspected" in out and (tmp_path / "map.png").stat().st_size > 10_000


def test_an_aborted_trace_is_not_judged_unless_partial_is_allowed(tmp_path, capsys):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    aborted = synthetic(db, status=TraceStatus.ABORTED, keep=100)
    code, out, err = run(capsys, "inspect", aborted, "--nominal", drawing, "--db", db, "--json")
    report = json.loads(out)
    assert code == 1 and report["trace_status"] == "aborted" and "not judged" in report["verdict"]
    assert 0.3 < report["nominal_covered"] < 0.5 and "--allow-partial" in err
    code, report = inspect_json(capsys, aborted, "--nominal", drawing, "--db", db, "--allow-partial")
    assert code == 0 and report["verdict"] == "within tolerance where inspected"
    code, _ = inspect_json(capsys, aborted, "--nominal", drawing, "--db", db, "--allow-partial",
                           "--require-full-coverage")
    assert code == 1


def test_export_and_import_keep_an_aborted_trace_aborted(tmp_path, capsys):
    db = tmp_path / "lib.db"
    aborted = synthetic(db, status=TraceStatus.ABORTED, keep=100)
    complete = synthetic(db)
    for trace_id, status in ((aborted, "aborted"), (complete, "complete")):
        csv_file = tmp_path / f"t{trace_id}.csv"
        assert run(capsys, "parts", "export", trace_id, "--db", db, "--csv", csv_file)[0] == 0
        header = csv_file.read_text().splitlines()[0]
        assert header.endswith(",status") == (status != "complete")
        code, out, _ = run(capsys, "parts", "import", csv_file, "--db", tmp_path / "back.db", "--json")
        new_id = json.loads(out)["trace_id"]
        code, out, _ = run(capsys, "parts", "show", new_id, "--db", tmp_path / "back.db", "--json")
        assert json.loads(out)["status"] == status


@pytest.mark.parametrize("case", ["place without none", "datum without datums", "datums without datum",
                                  "unknown edge", "parallel datums", "bad place", "bad plus"])
def test_bad_alignment_options_are_one_line_exit_2(tmp_path, capsys, case):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = synthetic(db)
    extra = {"place without none": ["--nominal-place", "0,0,0"],
             "datum without datums": ["--fit", "datum"],
             "datums without datum": ["--datums", "E1,E2"],
             "unknown edge": ["--fit", "datum", "--datums", "E1,E99"],
             "parallel datums": ["--fit", "datum", "--datums", "E1,E3"],
             "bad place": ["--fit", "none", "--nominal-place", "0,0"],
             "bad plus": ["--tolerance-plus", "-0.1"]}[case]
    code = exit_code(["inspect", str(trace_id), "--nominal", drawing, "--db", str(db), *extra])
    _, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_datum_inspection_on_the_command_line(tmp_path, capsys):
    db, drawing = tmp_path / "lib.db", write_dxf(tmp_path / "bracket.dxf", BRACKET_MM)
    trace_id = synthetic(db)
    code, report = inspect_json(capsys, trace_id, "--nominal", drawing, "--db", db, "--fit", "datum",
                                "--datums", "E1,E7")
    assert code == 0 and report["datums"] == ["E1", "E7"] and report["fit_name"].startswith("datum")
    assert report["rotation_deg"] == pytest.approx(math.degrees(PLACED.rotation_rad), abs=0.01)


def test_the_fit_choices_agree_with_the_inspection():
    from forcetrace.commands.inspect import FIT_CHOICES
    from forcetrace.evaluation.inspection import FITS

    assert FIT_CHOICES == FITS
