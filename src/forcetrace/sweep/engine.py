"""Run a sweep's runs on a Dask cluster and yield their rows as they finish.

Fault tolerance comes from Dask, not from code here: a worker that dies mid-run (killed, out of
memory, a crash in MuJoCo) loses its running and queued tasks, and the scheduler runs them again
on another worker; only a run whose worker still dies after ``distributed.scheduler.allowed-failures``
(3 by default) retries comes back as ``KilledWorker``, which becomes a row with that error.
`run_one` itself never raises (a run's exception is a row with its error), and every run has a
unique key, so each yields exactly one row. Calibrations are tasks of their own, one per arm,
that the arm's runs with a calibrating algorithm (a ``reference`` set) depend on.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from forcetrace.errors import UsageError
from forcetrace.sweep.plan import RunSpec
from forcetrace.sweep.runone import COLUMNS, calibrate_arm, run_one


@contextmanager
def embedded_cluster(*, workers: int) -> Iterator[Any]:
    """A Client on a LocalCluster of `workers` single-threaded worker processes on this machine.

    Each worker is its own process (MuJoCo and the tracer hold the GIL), all on 127.0.0.1, with
    no dashboard (the scheduler's health endpoint takes any free port, never a fixed one). The
    cluster's own log lines are silenced below CRITICAL: what goes wrong in a run reaches the
    user as its row, and a worker's heartbeat racing the scheduler's shutdown otherwise prints
    a traceback at the end of a finished sweep (dask/distributed#7105).
    """
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, worker_dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        yield client


@contextmanager
def connected(scheduler: str, *, timeout_s: float = 10.0) -> Iterator[Any]:
    """A Client of an existing cluster at `scheduler` ("tcp://HOST:PORT").

    Raises:
        UsageError: the scheduler cannot be reached within timeout_s.
    """
    from distributed import Client

    try:
        client = Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as error:
        raise UsageError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                         f"({' '.join(str(error).split()) or type(error).__name__})") from None
    with client:
        yield client


def check_workers_read(client: Any, files: Mapping[str, str]) -> None:
    """Refuse, before anything runs, a sweep whose files some worker cannot read there.

    Args:
        client: The cluster's client.
        files: {path as the runs give it: the option that named it} (`plan.files_of`).

    Raises:
        UsageError: a worker cannot read one (it names the worker, its directory and the file).
    """
    if not files:
        return
    answers = client.run(_unreadable, list(files))
    for worker, (directory, missing) in sorted(answers.items()):
        if missing:
            path = missing[0]
            raise UsageError(f"{files[path]} {path}: the Dask worker {worker} (in {directory}) "
                             "cannot read it; give a path every worker can read (an absolute "
                             "path on a shared file system)")


def _unreadable(paths: list[str]) -> tuple[str, list[str]]:
    """On a worker: its directory, and which of `paths` it cannot open."""
    import os

    missing = []
    for path in paths:
        try:
            with open(path, "rb"):
                pass
        except OSError:
            missing.append(path)
    return os.getcwd(), missing


def sweep(client: Any, runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
    """Submit every run and yield one row per run, in the order they finish.

    Closing the generator early (Ctrl-C) cancels what has not finished.
    """
    from distributed import as_completed

    calibrations = {arm: client.submit(calibrate_arm, *arm, key=_calibration_key(arm), pure=False)
                    for arm in dict.fromkeys(s.arm for s in runs if s.reference is not None)}
    futures = {client.submit(run_one, spec, calibrations.get(spec.arm), key=spec.key,
                             pure=False): spec for spec in runs}
    try:
        for future in as_completed(futures):
            spec = futures[future]
            try:
                row = future.result()
            except Exception as error:  # noqa: BLE001 - KilledWorker, a lost connection: a row
                row = lost_row(spec, error)
            future.release()
            yield row
    finally:
        pending = [f for f in [*futures, *calibrations.values()] if not f.done()]
        if pending:
            client.cancel(pending)


def lost_row(spec: RunSpec, error: BaseException) -> dict[str, Any]:
    """The row of a run whose task failed in Dask itself (for example ``KilledWorker``)."""
    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update(run=spec.key, shape=spec.shape, place=spec.place, seed=spec.seed,
               profile=spec.profile, algorithm=spec.algorithm, reference=spec.reference,
               faults=spec.faults, exit=1, status="error", closed=False,
               error=f"{type(error).__name__}: {' '.join(str(error).split())}"[:500])
    return row


def _calibration_key(arm: tuple[str, int, str | None, str]) -> str:
    digest = hashlib.sha256("|".join(map(str, arm)).encode()).hexdigest()[:12]
    return f"calibrate-{arm[0]}-{arm[1]}-{digest}"
