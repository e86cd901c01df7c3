"""`TraceRecorder`: a trace's points and events committed by a thread of their own.

Durability is the part library's (`Library.add_point`, `Library.add_event`): every point and
every event is its own committed transaction (WAL, ``synchronous=FULL``), written the moment
it is recorded and in the order recorded. What the recorder changes is who waits for the disk:
the write runs on a writer thread with its own connection to the file, so the fsync of one
point overlaps the arm's next motion instead of holding it up.

At most one point is in flight: a point first waits until everything recorded before it is
committed, so a process killed at any moment (SIGKILL, power) has lost at most the newest
point and the events recorded after it (a force peak, a band correction: they queue behind
the point instead of waiting for its fsync), where a synchronous write loses the one being
committed at that moment. A point's ``then`` callback (e.g. the ``--progress`` line) runs on
the caller's thread once that point is committed. A write that fails raises its `StoreError`
at the next point (or the next event after it failed) or when the recorder closes, and
closing waits for every write, so a trace is never finished with a point still in flight.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from types import TracebackType
from typing import Self

import numpy as np

from forcetrace.contour import ContourPoint
from forcetrace.errors import StoreError
from forcetrace.store.library import Library, require_event_kind

PointCallback = Callable[[ContourPoint], None]
"""Called with a point once it is committed."""


class TraceRecorder:
    """Commits points and events of traces in `library`'s file from a writer thread.

    A context manager: nothing runs before ``with`` and the thread ends with it. Use only from
    the thread that entered it.

    Args:
        library: The open, writable part library (its file is opened a second time, by the
            writer thread; the library itself is not used by the recorder).
    """

    def __init__(self, library: Library) -> None:
        if library.readonly:
            raise StoreError(f"{library.path}: opened read-only; cannot record a trace")
        self._path, self._timeout_s = library.path, library.timeout_s
        self._pool: ThreadPoolExecutor | None = None
        self._writer: Library | None = None  # opened and used on the writer thread only
        self._in_flight: list[Future[None]] = []  # the last point and the events after it
        self._then: tuple[PointCallback, ContourPoint] | None = None
        self.committed_points = 0
        """Points committed so far (counted on the writer thread as each commit returns)."""

    def __enter__(self) -> Self:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="forcetrace-recorder")
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        try:
            if exc is None:
                self.wait()
            else:  # the first error is the one to report; still wait for the write in flight
                self._settle(report=False)
        finally:
            pool, self._pool = self._pool, None
            if pool is not None:
                try:
                    pool.submit(self._close_writer).result()
                finally:  # joined even if that wait is interrupted (Ctrl-C) or the close fails
                    pool.shutdown(wait=True)

    def add_point(self, trace_id: int, point: ContourPoint, *, then: PointCallback | None = None) -> None:
        """Commit one point of a trace once everything before it is; `then(point)` once it is.

        The point is stored with its values at this call (its arrays are copied: the caller may
        reuse them for the next point before the writer thread gets to this one).

        Raises:
            StoreError: an earlier write failed (the trace is not running, the disk is full,
                the file is locked for longer than the library's timeout, ...).
        """
        self._settle(report=True)
        as_recorded = replace(point, q_rad=np.array(point.q_rad), p_base_m=np.array(point.p_base_m),
                              f_base_n=np.array(point.f_base_n))  # the caller may reuse its arrays
        self._submit(lambda writer: self._write_point(writer, trace_id, as_recorded))
        self._then = None if then is None else (then, point)

    def _write_point(self, writer: Library, trace_id: int, point: ContourPoint) -> None:
        writer.add_point(trace_id, point)
        self.committed_points += 1

    def add_event(self, trace_id: int, kind: str, *, t_s: float, detail: str = "") -> None:
        """Commit one event of a trace after the writes before it (queued: returns at once);
        see `Library.add_event`.

        Raises:
            StoreError: an earlier write has failed already.
        """
        require_event_kind(kind)  # at once, not when the writer gets to it
        for done in (f for f in self._in_flight if f.done()):
            done.result()  # a failure so far is reported now
        self._submit(lambda writer: writer.add_event(trace_id, kind, t_s=t_s, detail=detail))

    def wait(self) -> None:
        """Return once every write so far is committed (and the last point's callback has run).

        Raises:
            StoreError: a write failed.
        """
        self._settle(report=True)

    def _submit(self, write: Callable[[Library], object]) -> None:
        if self._pool is None:
            raise StoreError("the trace recorder is not open (use it in a with block)")
        self._in_flight.append(self._pool.submit(self._write, write))

    def _settle(self, *, report: bool) -> None:
        """Wait for the writes in flight; then run the last point's callback or raise the first
        error (neither when not `report`: an error is already on its way out)."""
        in_flight, then = self._in_flight, self._then
        self._in_flight, self._then = [], None
        errors = []
        for future in in_flight:
            try:
                future.result()
            except StoreError as error:
                errors.append(error)
        if not report:
            return
        if errors:
            raise errors[0]
        if then is not None:
            then[0](then[1])

    def _write(self, write: Callable[[Library], object]) -> None:
        """On the writer thread: one committed write through the thread's own connection."""
        if self._writer is None:
            self._writer = Library.open(self._path, timeout_s=self._timeout_s)
        write(self._writer)

    def _close_writer(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
