"""forcetrace commands run in processes of their own, as a person runs them (emulators,
traces over serial lines), for the tests that need more than one process."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

SRC = str(Path(__file__).resolve().parents[1] / "src")


@contextlib.contextmanager
def running(*args: str, env: dict, stdin=None) -> Iterator[subprocess.Popen]:
    """`python -m forcetrace.cli ARGS` with stdout and stderr piped (text), stdin as given
    (None: inherited); killed and reaped on the way out if it is still running then."""
    process = subprocess.Popen([sys.executable, "-m", "forcetrace.cli", *args], stdin=stdin,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def cli_json(*args: str, env: dict) -> dict:
    """Run `forcetrace ARGS --json` to the end (exit 0 required) and return its last stdout line."""
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", *args, "--json"], env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def assert_like_the_in_process_trace(served: dict, served_db: Path, *, shape: str, common: list[str],
                                     tmp_path: Path, env: dict) -> None:
    """The trace `served` (stored in served_db) equals an in-process `forcetrace trace --shape
    SHAPE COMMON` of the same part and arm: both closed without jams, as many points, and
    within 0.1 mm rms point by point."""
    from forcetrace.store import Library

    direct = cli_json("trace", "--shape", shape, *common, "--db", str(tmp_path / "direct.db"), env=env)
    assert served["closed"] and direct["closed"] and served["jams"] == direct["jams"] == 0
    with Library.open(served_db, readonly=True) as a, \
            Library.open(tmp_path / "direct.db", readonly=True) as b:
        p_served, p_direct = a.contour(served["trace_id"]).p_base_m, b.contour(direct["trace_id"]).p_base_m
    assert len(p_served) == len(p_direct)
    assert np.sqrt(np.mean(np.sum((p_served - p_direct) ** 2, axis=1))) < 1e-4  # within 0.1 mm rms


def gl_problem() -> str | None:
    """None when an offscreen OpenGL context can be made here, else why not."""
    from forcetrace.errors import RenderError
    from forcetrace.render import gl

    try:
        gl.open_context(16, 16).free()
    except RenderError as error:
        return str(error)
    return None


def dask(*args: str, env: dict, cwd: Path | None = None) -> subprocess.Popen:
    """`dask ARGS` (scheduler, worker) in a session of its own, output discarded: stop it with
    os.killpg(process.pid, ...)."""
    executable = Path(sys.executable).with_name("dask")
    command = [str(executable)] if executable.exists() else [sys.executable, "-m", "dask"]
    return subprocess.Popen([*command, *args], env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


@contextlib.contextmanager
def dask_scheduler(address_file: Path, *, env: dict, cwd: Path | None = None) -> Iterator[tuple[str, list]]:
    """A `dask scheduler` on 127.0.0.1: yields its address and the list of processes to stop
    (append workers to it); every one is killed and reaped on the way out."""
    import os
    import signal
    import time

    processes = [dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                      "--scheduler-file", str(address_file), env=env, cwd=cwd)]
    try:
        deadline = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        yield json.loads(address_file.read_text())["address"], processes
    finally:
        for process in processes:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()
