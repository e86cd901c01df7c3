"""`forcetrace lab new|check`: student workspaces and their grader (what a student and an
instructor see: scores, hints, exit codes, the JSON object, Gradescope's file)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from forcetrace.lab.grader import GradeOptions, grade
from forcetrace.lab.scaffold import new_workspace, render, solution_blocks, template_text


def forcetrace(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def replace_body(path: Path, function: str, body: str) -> None:
    """Replace the body of `function` in a workspace file with `body` (indented 4)."""
    text = path.read_text()
    start = text.index(f"def {function}(")
    doc_end = text.index('"""', text.index('"""', start) + 3) + 3
    end = text.find("\ndef ", doc_end)
    end = len(text) if end < 0 else end
    indented = "".join(f"    {line}\n" for line in body.strip().splitlines())
    path.write_text(text[:doc_end] + "\n" + indented + "\n" + text[end:])


def test_skeleton_imports_nothing_of_forcetrace(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False)
    for name in ("kinematics.py", "interfaces.py", "tracer.py"):
        text = (tmp_path / "ws" / name).read_text()
        assert not re.search(r"^\s*(from|import)\s+forcetrace", text, re.MULTILINE), name
        assert "BEGIN SOLUTION" not in text and "NotImplementedError" in text


def test_every_template_body_is_marked_and_stubbed() -> None:
    text = template_text("kinematics.py.tmpl")
    blocks = solution_blocks(text)
    assert [b.what.split(":")[0] for b in blocks] == ["mul", "div", "sin_fixed", "cos_fixed", "atan2_fixed",
                                                      "isqrt", "forward", "inverse"]
    student = render(text, with_solutions=False)
    assert student.count("raise NotImplementedError(\"TODO") == len(blocks)
    compile(student, "kinematics.py", "exec")
    compile(render(text, with_solutions=True), "kinematics.py", "exec")


def test_new_refuses_a_directory_that_is_not_empty(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    done = forcetrace("lab", "new", str(tmp_path))
    assert done.returncode == 2
    assert "not an empty directory" in done.stderr and "Traceback" not in done.stderr
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_new_records_the_arm(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False, arm="arms/my-arm.toml")
    assert 'arm = "arms/my-arm.toml"' in (tmp_path / "ws" / "lab.toml").read_text()


def test_solutions_pass_kinematics_and_gradescope_file_is_valid(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=True)
    out = tmp_path / "results.json"
    done = forcetrace("lab", "check", str(tmp_path / "ws"), "--exercise", "kinematics", "--json",
                      "--gradescope", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["score"] == result["max_score"] == 10
    gradescope = json.loads(out.read_text())
    assert gradescope["score"] == 10
    assert all({"name", "score", "max_score", "output"} <= set(t) for t in gradescope["tests"])
    assert sum(t["max_score"] for t in gradescope["tests"]) == 10


def test_skeleton_fails_kinematics_with_a_hint(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False)
    done = forcetrace("lab", "check", str(tmp_path / "ws"), "--exercise", "kinematics", "--json")
    assert done.returncode == 1
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["score"] < result["max_score"]
    kinematics = result["exercises"][0]
    assert kinematics["name"] == "kinematics"
    assert all(not c["passed"] and "not written yet" in c["hint"] for c in kinematics["checks"])


def test_elbow_down_inverse_gets_the_elbow_hint(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    elbow_down = "\n_inverse = inverse\n\n\ndef inverse(p):\n    q = _inverse(p)\n    return (q[0], q[1], -q[2], q[3], q[4])\n"
    (ws / "kinematics.py").write_text((ws / "kinematics.py").read_text() + elbow_down)
    result = grade(ws, GradeOptions(exercises=("kinematics",)))
    inverse = next(c for c in result.exercises[0].checks if c.name == "inverse")
    assert not inverse.passed
    assert re.search(r"your theta\d is [+-]\d+\.\d deg, the (elbow-up )?solution is [+-]\d+\.\d deg", inverse.hint)


def test_float_arithmetic_is_refused(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    replace_body(ws / "kinematics.py", "mul", "return single(int(y * z / SCALE), 'mul')")
    result = grade(ws, GradeOptions(exercises=("kinematics",)))
    integer = next(c for c in result.exercises[0].checks if c.name == "integer-only arithmetic")
    assert not integer.passed and "true division" in integer.hint


def test_endless_loop_and_exit_are_failed_checks_not_a_crash(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    replace_body(ws / "kinematics.py", "isqrt", "while True:\n    pass")
    replace_body(ws / "kinematics.py", "atan2_fixed", "import sys\nsys.exit(3)")
    result = grade(ws, GradeOptions(exercises=("kinematics",), extra={"time_limit_s": 2}))
    checks = {c.name: c for c in result.exercises[0].checks}
    assert not checks["isqrt"].passed and "did not finish within 2 s" in checks["isqrt"].hint
    assert not checks["atan2"].passed and "SystemExit" in checks["atan2"].hint
    assert checks["mul and div"].passed


def test_syntax_error_fails_every_check_with_its_line(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    (ws / "kinematics.py").write_text((ws / "kinematics.py").read_text() + "\ndef broken(:\n")
    result = grade(ws, GradeOptions(exercises=("kinematics",)))
    assert result.exercises[0].score == 0
    assert "SyntaxError" in result.exercises[0].checks[0].hint and "line" in result.exercises[0].checks[0].hint


def test_bad_input_is_exit_2(tmp_path: Path) -> None:
    assert forcetrace("lab", "check", str(tmp_path / "missing")).returncode == 2
    done = forcetrace("lab", "check", str(tmp_path), "--exercise", "nosuch")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    new_workspace(tmp_path / "ws", with_solutions=False)
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "p.json").write_text('{"shape": {"circle": {"radius": 0.02}}, "start": [0.3, -0.05]}')
    runs_file = tmp_path / "ws" / "runs" / "square-compliant.json"
    runs_file.write_text("{}")
    for args, said in ((["--robot", "serial:/dev/null"], "--robot and --sensor go together"),
                       (["--parts", str(tmp_path / "nothing")], "not a directory"),
                       (["--parts", str(parts)], "missing key toward"),
                       (["--gradescope", str(tmp_path / "ws" / "tracer.py")], "ending in .json"),
                       (["--gradescope", str(runs_file)], "would overwrite a file of the workspace")):
        done = forcetrace("lab", "check", str(tmp_path / "ws"), *args)
        assert done.returncode == 2 and said in done.stderr and "Traceback" not in done.stderr, (args, done.stderr)


# -- interfaces, tracer, analysis, the student API --------------------------------------------


def test_reference_drivers_pass_and_an_unscaled_force_fails(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    assert grade(ws, GradeOptions(exercises=("interfaces",))).full_marks
    text = (ws / "interfaces.py").read_text()
    (ws / "interfaces.py").write_text(text.replace("return (fx * OZF_PER_COUNT, fy * OZF_PER_COUNT, fz * OZF_PER_COUNT)",
                                                   "return (fx, fy, fz)"))
    checks = {c.name: c for c in grade(ws, GradeOptions(exercises=("interfaces",))).exercises[0].checks}
    assert not checks["force: OP/FT, bias, read"].passed
    assert "1 count = 0.01 ozf" in checks["force: OP/FT, bias, read"].hint
    assert checks["move and home"].passed


def _one_part(tmp_path: Path) -> Path:
    from importlib import resources

    parts = tmp_path / "parts"
    parts.mkdir()
    cam = resources.files("forcetrace.lab").joinpath("parts", "cam.json").read_text()
    (parts / "cam.json").write_text(cam)
    return parts


@pytest.mark.slow
def test_a_tracer_pushing_into_the_part_is_stopped_parked_and_scores_0(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    new_workspace(ws, with_solutions=True)
    replace_body(ws / "tracer.py", "right_angle_step", "size = magnitude(f)\nreturn (dr * f[0] / size, dr * f[1] / size)")
    result = grade(ws, GradeOptions(exercises=("tracer",), parts=_one_part(tmp_path)))
    checks = {c.name: c for c in result.exercises[0].checks}
    closed = checks["cam: closed"]
    assert not closed.passed and closed.points == 0
    # stopped by the watchdog, or (on the paper's 8 N/mm probe a 0.4 mm push stays under it)
    # chattering until the step budget ends it: either way parked, with the reason
    assert ("force watchdog" in closed.hint or "step budget used up" in closed.hint), closed.hint
    assert "backed off and lifted" in closed.hint
    assert "not left parked" not in closed.hint
    assert not checks["cam: peak force"].passed


@pytest.mark.slow
def test_step_budget_ends_a_student_trace_failed_and_parked() -> None:
    from forcetrace.lab.lab_parts import load_parts
    from forcetrace.lab.runs import trace_part
    from forcetrace.lab.sandbox import load_student_module
    from forcetrace.lab.student_api import parse_params, student_algorithm
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp) / "ws"
        new_workspace(ws, with_solutions=True)
        tracer = load_student_module(ws / "tracer.py", "tracer")
        params = parse_params(["max_moves=150", "f_band_low_oz=9"], tracer.PARAMS)
        run = trace_part(load_parts(None)[1], student_algorithm(tracer, params))
    assert run["status"] == "failed" and "step budget used up" in run["message"]
    assert run["parked"] and run["moves"] <= 151


def test_parameters_from_the_command_line() -> None:
    from forcetrace.errors import UsageError
    from forcetrace.lab.student_api import config_from_params, parse_params

    defaults = {"step_m": 0.0004, "max_moves": 6000, "f_band_low_oz": None}
    assert parse_params(["step_m=0.0005", "max_moves=100", "f_band_low_oz=none"], defaults) == {
        "step_m": 0.0005, "max_moves": 100, "f_band_low_oz": None}
    for bad in ("step_m", "nosuch=1", "step_m=fast", "step_m=-1", "step_m=nan"):
        with pytest.raises(UsageError):
            parse_params([bad], defaults)
    params = {"f_contact_min_oz": 5.0, "f_jam_oz": 15.0, "f_band_low_oz": 8.0, "f_reapproach_oz": 3.0,
              "approach_step_m": 0.0003, "max_approach_m": 0.04, "step_m": 0.0005, "band_step_m": 0.0001,
              "max_band_corrections": 10, "stop_radius_m": 0.002, "max_halvings": 5, "max_moves": 900}
    config = config_from_params(params)
    oz = 0.278013851
    assert config.f_band_low_n == pytest.approx(8 * oz) and config.reapproach_contact_n == pytest.approx(3 * oz)
    assert config.f_contact_min_n == pytest.approx(5 * oz) and config.park_contact_n == pytest.approx(5 * oz)
    assert config.max_moves == 900 and config.approach_step_m == 0.0003


def test_lab_run_bad_parameter_is_exit_2(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False)
    done = forcetrace("lab", "run", str(tmp_path / "ws"), "--param", "speed=3")
    assert done.returncode == 2 and "KEY=VALUE" in done.stderr and "Traceback" not in done.stderr


def test_mutants_change_one_token_of_a_solution_body() -> None:
    from forcetrace.lab.mutants import mutants_of

    reference = render(template_text("tracer.py.tmpl"), with_solutions=True)
    found = mutants_of("tracer")
    assert len(found) > 30
    for mutant in found[:10]:
        source = mutant.source()
        compile(source, "tracer.py", "exec")
        assert source != reference and len(source) - len(reference) in (-1, 0, 1)


@pytest.mark.slow
def test_full_solutions_full_marks_then_a_wrong_figure_is_caught(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    done = forcetrace("lab", "new", str(ws), "--with-solutions")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "results.json"
    done = forcetrace("lab", "check", str(ws), "--json", "--gradescope", str(out))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["score"] == result["max_score"] > 30
    assert [e["name"] for e in result["exercises"]] == ["kinematics", "interfaces", "tracer", "analysis"]
    assert json.loads(out.read_text())["score"] == result["score"]
    text = (ws / "analysis.toml").read_text()
    (ws / "analysis.toml").write_text(re.sub(r"x_shrink_mm = [0-9.e+-]+", "x_shrink_mm = 3.5", text))
    analysis = grade(ws, GradeOptions(exercises=("analysis",))).exercises[0]
    shrink = next(c for c in analysis.checks if c.name == "x and y shrink")
    assert not shrink.passed and "x_shrink_mm = 3.5, but your run measures" in shrink.hint


@pytest.mark.slow
def test_skeleton_lists_every_exercise_with_a_hint(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False)
    done = forcetrace("lab", "check", str(tmp_path / "ws"), "--json")
    assert done.returncode == 1
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["score"] < result["max_score"]
    assert [e["name"] for e in result["exercises"]] == ["kinematics", "interfaces", "tracer", "analysis"]
    for exercise in result["exercises"]:
        assert exercise["score"] < exercise["max_score"]
        assert any(not c["passed"] and c["hint"] for c in exercise["checks"])


def test_lab_run_of_an_unwritten_tracer_fails_cleanly(tmp_path: Path) -> None:
    new_workspace(tmp_path / "ws", with_solutions=False)
    done = forcetrace("lab", "run", str(tmp_path / "ws"), "--json")
    assert done.returncode == 1 and "Traceback" not in done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["closed"] is False and "not written yet" in summary["message"]
    assert "backed off and lifted" in summary["message"] and summary["saved"] is None
    assert not any((tmp_path / "ws" / "runs").iterdir())


def test_table_search_steps_with_the_plugin_config(monkeypatch: pytest.MonkeyPatch) -> None:
    """A plug-in's approach step and contact threshold shape the table search (not 0.6 mm / 5 oz)."""
    from dataclasses import replace
    from types import SimpleNamespace

    import forcetrace.tracing.runner as runner
    from forcetrace.tracing.config import PAPER_CONFIG
    from forcetrace.tracing.paper import paper_algorithm
    from forcetrace.tracing.search import SearchResult

    seen = {}

    def fake_search(*args, config, **kwargs):
        seen["config"] = config
        return SearchResult(None, None, lanes=0, moves=0, sim_time_s=0.0, max_force_n=0.0, message="nothing")

    monkeypatch.setattr(runner, "search_start", fake_search)
    own = replace(PAPER_CONFIG, approach_step_m=0.0002, f_contact_min_n=0.5)
    ws = SimpleNamespace(arm=None, sensor=None, clock=None, table_origin_m=(0.3, 0.0), probe_radius_m=0.003,
                         nominal_geometry=None)
    outcome, start = runner.locate_and_run(ws, paper_algorithm(geometry=ws.nominal_geometry, config=own), None, config=PAPER_CONFIG)
    assert seen["config"].approach_step_m == 0.0002 and seen["config"].f_contact_min_n == 0.5
    assert start["from"] == "search" and not outcome.metrics["closed"]


def test_step_budget_ends_the_trace_failed() -> None:
    """The plug-in API's step budget (TraceConfig.max_moves): past it the loop ends the trace as
    failed (the loop then backs off and lifts, as after any failure)."""
    from dataclasses import replace

    from forcetrace.tracing.config import PAPER_CONFIG
    from forcetrace.tracing.loop import check_budget
    from forcetrace.tracing.result import TraceStopped

    class Io:
        def __init__(self, moves: int, budget: int | None) -> None:
            self.config = replace(PAPER_CONFIG, max_moves=budget)
            self.result = type("R", (), {"moves": moves})()

    check_budget(Io(10, None))  # no budget: nothing happens
    check_budget(Io(10, 10))
    with pytest.raises(TraceStopped, match="step budget used up: 11 moves of 10"):
        check_budget(Io(11, 10))
