"""The adversarial suite: every hostile input found so far, through the real command line.

Numbers that overflow or are no numbers, comma lists with a leading '-', DXF bombs, shapes at
the vertex budget, names MjSpec cannot take, FIFOs and devices as shape files, outputs onto
the library through symlinks and hard links. Each case: exit 2, one line on stderr, never a
traceback, within the time stated (a generous multiple of what it takes: the machine is shared).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcetrace.errors import UsageError
from forcetrace.inputs.numeric import Range, looks_like_number_list, parse_number, parse_numbers

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}


def forcetrace(*args: object, cwd: Path | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "forcetrace.cli", *map(str, args)], env=ENV,
                          capture_output=True, text=True, timeout=timeout, cwd=cwd)


def refused(result: subprocess.CompletedProcess, mentions: str = "") -> None:
    """Exit 2, one line on stderr naming `mentions`, no traceback."""
    assert "Traceback" not in result.stderr + result.stdout, result.stderr
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert mentions.lower() in lines[0].lower(), lines[0]


# --- numbers -------------------------------------------------------------------------------------

BAD_NUMBERS = {
    "start overflows": (["trace", "--shape", "square", "--start=1e308,0"], "out of range"),
    "seed is --": (["trace", "--shape", "square", "--seed", "--"], "expected one argument"),
    "seed= is --": (["trace", "--shape", "square", "--seed=--"], "expected one argument"),
    "toward overflows": (["trace", "--shape", "square", "--start", "0.26,0",
                          "--toward=1e308,1.7e308"], "out of range"),
    "toward nan": (["trace", "--shape", "square", "--start", "0.26,0", "--toward", "nan,1"], "finite"),
    "dpi huge": (["plot", "1", "-o", "x.png", "--dpi", "100000"], "out of range"),
    "dpi not a number": (["plot", "1", "-o", "x.png", "--dpi", "1e3"], "whole number"),
    "size huge": (["render", "-o", "x.png", "--size", "100000x100000"], "out of range"),
    "size 5000 digits": (["render", "-o", "x.png", "--size", "9" * 5000 + "x10"], "not valid"),
    "size superscript": (["render", "-o", "x.png", "--size", "1x\u00b2"], "whole number"),
    "place degrees overflow": (["trace", "--shape", "square", "--place=0,0,1e308"], "out of range"),
    "place inf": (["model", "--mjcf", "m.xml", "--place", "-inf,0,0"], "finite"),
    "z overflow": (["workspace", "-o", "w.png", "--z", "1e308"], "outside the arm's range"),
    "tolerance nan": (["inspect", "1", "--nominal", "square", "--tolerance", "nan"], "finite"),
    "port float": (["emulate", "--shape", "square", "--netft-port", "1e3"], "whole number"),
    "seed lone surrogate": (["trace", "--shape", "square", "--seed", "\udcff"], "whole number"),
    "seed 5000 digits": (["trace", "--shape", "square", "--seed", "9" * 5000], "not a number"),
}


@pytest.mark.parametrize("case", sorted(BAD_NUMBERS))
def test_a_bad_number_is_one_line_and_exit_2(tmp_path, case):
    args, mentions = BAD_NUMBERS[case]
    started = time.monotonic()
    refused(forcetrace(*args, cwd=tmp_path), mentions)
    assert time.monotonic() - started < 20  # a command line refused at parse time (about 1 s)


def test_a_comma_list_may_start_with_minus_after_a_space(tmp_path):
    result = forcetrace("model", "--mjcf", tmp_path / "m.xml", "--place", "-0.01,0.005,10")
    assert result.returncode == 0, result.stderr
    result = forcetrace("trace", "--shape", "square", "--place", "-0.01,0.005,10", "--start",
                        "-3,0", "--db", tmp_path / "lib.db")
    refused(result, "--start")  # parsed as the value of --start (then refused: out of reach)


def test_looks_like_number_list_only_for_values():
    assert looks_like_number_list("-0.01,0.005,10") and looks_like_number_list("-1,2")
    assert not looks_like_number_list("-o") and not looks_like_number_list("--place")
    assert not looks_like_number_list("-dropout,spike") and not looks_like_number_list("-1")


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=80))
def test_parse_number_returns_a_value_in_range_or_a_usage_error(text):
    allowed = Range(-2.0, 2.0, unit="m")
    try:
        value = parse_number(text, allowed=allowed, what="--x")
    except UsageError as error:
        assert "\n" not in str(error) and "valid:" in str(error)
    else:
        assert -2.0 <= value <= 2.0


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers()),
       st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers()))
def test_parse_numbers_of_any_two_numbers(x, y):
    allowed = (Range(-2.0, 2.0), Range(-2.0, 2.0))
    try:
        got = parse_numbers(f"{x},{y}", allowed=allowed, names=("X", "Y"))
    except UsageError:
        assert not all(abs(v) <= 2.0 for v in (x, y))  # NaN compares False: refused too
    else:
        assert got == (float(x), float(y))


def test_whole_numbers_refuse_points_and_exponents():
    whole = Range(0, 10, integer=True)
    assert parse_number(" 7 ", allowed=whole) == 7
    for text in ("7.0", "1e1", "0x7", "7_0", "", "--", None):
        with pytest.raises(UsageError):
            parse_number(text, allowed=whole)


# --- the corpus of benchmarks/hostile_inputs.py: files, outputs, libraries -----------------------

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import hostile_inputs  # noqa: E402  (the benchmark's corpus: the suite replays the same cases)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    hostile_inputs.build_corpus(folder)
    return folder


@pytest.mark.parametrize("case", hostile_inputs.CASES, ids=lambda case: case.label)
def test_hostile_corpus_case(corpus, case):
    outcome = hostile_inputs.run_case(case, corpus, limit_s=60)
    assert not outcome.hang and not outcome.traceback and not outcome.wrong, (outcome, case)
    assert outcome.seconds < 30  # the goal is under 10 s on a loaded machine (the benchmark)


def test_the_corpus_builds_what_it_names(corpus):
    import ezdxf

    assert len(json.loads((corpus / "dense.json").read_text())["outline"]) == 19_500
    nested = ezdxf.readfile(corpus / "bomb.dxf")
    assert [len(nested.blocks.get(f"B{i}")) for i in (1, 2, 3)] == [60, 60, 60]
    assert (corpus / "link.png").resolve() == (corpus / "lib.db").resolve()
    assert os.path.samefile(corpus / "hard.png", corpus / "lib.db")
    assert (corpus / "fifo.json").is_fifo()


def test_a_version_1_library_with_nan_upgrades_says_so_and_traces(tmp_path):
    import sqlite3

    from forcetrace.store.schema import SCHEMA_V1

    path = tmp_path / "v1.db"
    raw = sqlite3.connect(path)
    raw.executescript(SCHEMA_V1)  # the file as the release before schema 2 wrote it
    for metrics, parameters in (('{"rms_error_mm": NaN, "closed": true}', "{}"), ("{}", "[1, 2")):
        raw.execute("INSERT INTO traces (shape, outline_table_m, table_origin_x_m, table_origin_y_m,"
                    " probe_radius_m, profile, algorithm, parameters, seed, status, started_utc,"
                    " metrics) VALUES ('square', '[]', 0.3, 0, 0.005, 'ideal', 'paper', ?, 0,"
                    " 'complete', '2026-01-01T00:00:00+00:00', ?)", (parameters, metrics))
    raw.commit()
    raw.close()
    listing = forcetrace("parts", "list", "--db", path, "--json")
    assert listing.returncode == 0, listing.stderr
    assert "upgraded part library" in listing.stderr and "NaN" in listing.stderr
    assert "trace(s) 2 is not JSON" in listing.stderr
    records = json.loads(listing.stdout.splitlines()[-1], parse_constant=lambda c: pytest.fail(c))
    assert records[0]["metrics"] == {"rms_error_mm": None, "closed": True} and not records[0]["damage"]
    assert records[1]["damage"]
    assert forcetrace("parts", "delete", "2", "--db", path, "--yes").returncode == 0
    again = forcetrace("parts", "list", "--db", path, "--json")
    assert "upgraded" not in again.stderr and len(json.loads(again.stdout.splitlines()[-1])) == 1
    traced = forcetrace("trace", "--shape", "square", "--db", path, "--json", timeout=300)
    assert traced.returncode == 0, traced.stderr
    assert json.loads(traced.stdout.splitlines()[-1])["trace_id"] == 3  # ids never given out twice


# --- a dying peer ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kill_after", [1, 2, 25])
def test_the_emulator_dying_mid_trace_is_exit_1_with_the_json_line_naming_the_trace(tmp_path, kill_after):
    """SIGKILL of `forcetrace emulate` after the trace's Nth committed point: exit 1, the strict
    JSON line with the aborted trace's id, one sentence naming it on stderr, never pyserial's
    own message with exit 2 (which the sensor's frame reads let through, 2 runs in 11)."""
    import signal

    emulator = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "emulate", "--shape", "square",
                                 "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        ports = json.loads(emulator.stdout.readline())
        trace = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", "trace", "--robot",
                                  f"serial:{ports['arm_port']}", "--sensor", f"serial:{ports['sensor_port']}",
                                  "--db", str(tmp_path / "lib.db"), "--json", "--progress", "--quiet"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        committed = 0
        for line in trace.stdout:
            committed += line.startswith('{"progress"')
            if committed == kill_after:
                emulator.send_signal(signal.SIGKILL)
                break
        out, err = trace.communicate(timeout=120)
    finally:
        emulator.kill()
        emulator.wait()
    assert trace.returncode == 1, err
    summary = json.loads(out.strip().splitlines()[-1], parse_constant=lambda c: pytest.fail(c))
    assert summary["status"] == "aborted" and summary["points"] >= kill_after
    assert f"trace {summary['trace_id']} stopped (aborted)" in err and "Traceback" not in err
    from forcetrace.store import Library

    with Library.open(tmp_path / "lib.db", readonly=True) as library:
        record = library.trace(summary["trace_id"])
    assert record.status == "aborted"
    assert record.profile is None  # over serial the simulator's profile means nothing: unknown


# --- the shell's Ctrl-X at the prompt ---------------------------------------------------------------

def test_ctrl_x_at_the_shell_prompt_does_not_eat_the_next_commands_first_letter(tmp_path):
    """Readline took Ctrl-X as a prefix: Ctrl-X, then "here" read as "ere"."""
    pexpect = pytest.importorskip("pexpect")
    script = tmp_path / "prompt.py"
    script.write_text("from forcetrace.shell.repl import _enable_line_editing\n"
                      "_enable_line_editing()\nprint(repr(input('> ')))\n")
    child = pexpect.spawn(sys.executable, [str(script)], env=ENV, encoding="utf-8", timeout=30)
    child.expect_exact("> ")
    child.send("\x18")
    time.sleep(0.3)
    child.send("here\r")
    child.expect(pexpect.EOF)
    assert child.before.strip().splitlines()[-1] == "'here'"


def test_an_abort_message_names_the_key_that_was_pressed(tmp_path):
    """Ctrl-C during TRACE printed "TRACE aborted (Ctrl-X)"."""
    import pty
    import signal

    from forcetrace.shell.abort import AbortKey

    script = tmp_path / "input.txt"
    script.write_text("")
    with open(script) as stream:
        key = AbortKey(stream)
        with key:
            os.kill(os.getpid(), signal.SIGINT)  # Interrupts takes it: the command stops
            time.sleep(0.05)
            assert key.pressed()
        assert key.key == "Ctrl-C"
    master, slave = pty.openpty()
    with os.fdopen(slave, "r") as terminal:
        key = AbortKey(terminal)
        with key:
            os.write(master, b"\x18")
            time.sleep(0.05)
            assert key.pressed()
        assert key.key == "Ctrl-X"
    os.close(master)


def test_a_trace_of_unknown_profile_is_stored_listed_and_plotted(tmp_path):
    """Schema 3: a serial trace's profile is null in the library, 'unknown' in the listing."""
    from forcetrace.contour import TraceStatus
    from forcetrace.store import Library

    path = tmp_path / "lib.db"
    with Library.open(path) as library:
        trace_id = library.begin_trace(shape="part", outline_table_m=None, table_origin_m=(0.3, 0.0),
                                       probe_radius_m=0.003, profile=None, algorithm="paper",
                                       parameters={})
        library.finish_trace(trace_id, TraceStatus.FAILED, {})
    listing = forcetrace("parts", "list", "--db", path, "--json")
    assert json.loads(listing.stdout.splitlines()[-1])[0]["profile"] is None
    assert "unknown" in forcetrace("parts", "list", "--db", path).stdout
    plotted = forcetrace("plot", trace_id, "--db", path, "-o", tmp_path / "p.png")
    assert plotted.returncode == 0, plotted.stderr


def test_a_version_2_library_upgrades_to_3_keeping_every_column(tmp_path):
    import sqlite3

    from forcetrace.store import Library
    from forcetrace.store.schema import TRACE_COLUMNS_V2

    path = tmp_path / "v2.db"
    with Library.open(path) as library:
        trace_id = library.begin_trace(shape="square", outline_table_m=None, table_origin_m=(0.3, 0.0),
                                       probe_radius_m=0.003, profile="paper", algorithm="paper",
                                       parameters={"a": 1}, seed=4, faults_injected={"spike": 2},
                                       calibration_id=7)
    raw = sqlite3.connect(path)  # back to version 2: the profile NOT NULL, as that release had it
    raw.executescript("PRAGMA foreign_keys = OFF; BEGIN; "
                      "CREATE TABLE t2 AS SELECT * FROM traces; DROP TABLE traces; "
                      "ALTER TABLE t2 RENAME TO traces; UPDATE schema_version SET version = 2; COMMIT;")
    before = raw.execute(f"SELECT {', '.join(TRACE_COLUMNS_V2)} FROM traces").fetchall()
    raw.close()
    result = forcetrace("parts", "list", "--db", path)
    assert result.returncode == 0 and "from schema version 2 to 3" in result.stderr
    raw = sqlite3.connect(path)
    assert raw.execute(f"SELECT {', '.join(TRACE_COLUMNS_V2)} FROM traces").fetchall() == before
    assert raw.execute("SELECT version FROM schema_version").fetchone() == (3,)
    raw.close()
    assert before[0][0] == trace_id
