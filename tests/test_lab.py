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
