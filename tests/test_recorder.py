"""`TraceRecorder`: points and events committed from a writer thread, in order, each its own
transaction; a point's callback only once it is on disk; a failed write is reported, not lost."""

from __future__ import annotations

import sqlite3
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from forcetrace.contour import ContourPoint, TraceStatus
from forcetrace.errors import StoreError
from forcetrace.store import Library
from forcetrace.store.recorder import TraceRecorder


def point(i: int) -> ContourPoint:
    v = np.random.default_rng(i).normal(size=12)
    return ContourPoint(v[0:5], v[5:8], v[8:11], float(v[11]))


def begin(library: Library) -> int:
    return library.begin_trace(shape="circle", outline_table_m=None, table_origin_m=(0.3, 0.0),
                               probe_radius_m=0.003, profile="ideal", algorithm="paper", parameters={})


def committed_points(db: Path) -> int:
    """Points another connection sees (what a process killed now would leave on disk)."""
    with sqlite3.connect(db) as reader:
        return int(reader.execute("SELECT count(*) FROM points").fetchone()[0])


def test_points_and_events_are_committed_in_order_bit_for_bit(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = begin(library)
        with TraceRecorder(library) as recorder:
            for i in range(30):
                recorder.add_point(trace_id, point(i))
                if i % 10 == 0:
                    recorder.add_event(trace_id, "band_correction", t_s=float(i), detail=f"after {i}")
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})
        contour = library.contour(trace_id)
        events = library.events(trace_id)
    expected = np.array([np.random.default_rng(i).normal(size=12) for i in range(30)])
    got = np.column_stack([contour.q_rad, contour.p_base_m, contour.f_base_n, contour.t_s])
    assert np.array_equal(got, expected)
    assert [(e.kind, e.t_s, e.detail) for e in events] == [
        ("band_correction", float(i), f"after {i}") for i in (0, 10, 20)]


def test_a_point_is_on_disk_before_its_callback_and_at_most_one_point_is_in_flight(tmp_path):
    db = tmp_path / "lib.db"
    seen_at_callback: list[tuple[int, int]] = []
    seen_after_add: list[int] = []
    callback_threads: set[int] = set()

    def then(p: ContourPoint) -> None:
        callback_threads.add(threading.get_ident())
        seen_at_callback.append((int(round(p.t_s * 1000)), committed_points(db)))

    with Library.open(db) as library:
        trace_id = begin(library)
        with TraceRecorder(library) as recorder:
            for i in range(20):
                recorder.add_point(trace_id, ContourPoint(np.zeros(5), np.zeros(3), np.zeros(3), i / 1000),
                                   then=then)
                seen_after_add.append(committed_points(db))
    # point k's callback (k = 0, 1, ...) runs when k + 1 points are committed, never before
    assert [n >= k + 1 for k, n in seen_at_callback] == [True] * 20
    assert [k for k, _ in seen_at_callback] == list(range(20))  # every callback, in order
    # after add_point(k) returns, every point before k is on disk: only point k may be in flight
    assert all(n >= k for k, n in enumerate(seen_after_add)), seen_after_add
    assert callback_threads == {threading.get_ident()}  # callbacks on the caller's thread


def test_a_failed_write_is_raised_at_the_next_write_with_its_reason(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = begin(library)
        library.finish_trace(trace_id, TraceStatus.COMPLETE, {})  # no more points may come
        with pytest.raises(StoreError, match=f"trace {trace_id}"):
            with TraceRecorder(library) as recorder:
                recorder.add_point(trace_id, point(0))  # fails on the writer thread ...
                recorder.add_point(trace_id, point(1))  # ... and is raised here


def test_a_failed_event_is_raised_at_the_next_point(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = begin(library)
        with pytest.raises(StoreError, match="trace 999"):
            with TraceRecorder(library) as recorder:
                recorder.add_event(999, "band_correction", t_s=0.0)  # queued; fails on the thread
                recorder.add_point(trace_id, point(0))
        assert len(library.contour(trace_id)) == 0  # the point after the failure is not written


def test_a_failed_last_write_is_raised_when_the_recorder_closes(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        with pytest.raises(StoreError, match="trace 999"):
            with TraceRecorder(library) as recorder:
                recorder.add_point(999, point(0))


def test_the_first_error_wins_and_the_write_in_flight_is_still_awaited(tmp_path):
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = begin(library)
        with pytest.raises(KeyboardInterrupt):
            with TraceRecorder(library) as recorder:
                recorder.add_point(trace_id, point(0))
                raise KeyboardInterrupt
        assert len(library.contour(trace_id)) == 1  # committed although the block was left early


def test_read_only_libraries_and_unopened_recorders_are_refused(tmp_path):
    db = tmp_path / "lib.db"
    Library.open(db).close()
    with Library.open(db, readonly=True) as library:
        with pytest.raises(StoreError, match="read-only"):
            TraceRecorder(library)
    with Library.open(db) as library:
        with pytest.raises(StoreError, match="with block"):
            TraceRecorder(library).add_point(1, point(0))


def test_a_write_failing_mid_trace_ends_with_the_arm_lifted_and_the_error_raised(tmp_path):
    """Another process finishes the trace under a running one: the recorder's StoreError ends
    the trace, but not with the probe left pressing on the part (fake workstation, square)."""
    from fakes import FakeWorkstation, operator_start
    from forcetrace.channel import MotionChannel
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.shapes import load_shape
    from forcetrace.tracing.config import PAPER_CONFIG

    outline = load_shape("square").placed((0.3, 0))
    ws = FakeWorkstation(outline)
    db = tmp_path / "lib.db"
    seen = []

    def finish_it_elsewhere(p: ContourPoint) -> None:
        seen.append(p)
        if len(seen) == 3:
            with Library.open(db) as other:
                other.finish_trace(1, TraceStatus.ABORTED, {})

    with Library.open(db) as library:
        with pytest.raises(StoreError, match="trace 1 is aborted"):
            trace_and_store(ws, library, approach=operator_start(outline), profile="ideal",
                            probe=None, seed=0, on_point=finish_it_elsewhere)
    assert 3 <= len(seen) < 10
    assert MotionChannel.of(ws).is_parked(lift_z_m=PAPER_CONFIG.safe_p_base_m[2])
    assert not np.any(ws.force_base())  # nothing presses on the probe
    assert not [t for t in threading.enumerate() if t.name.startswith("forcetrace-recorder")]


def test_a_library_locked_mid_trace_is_reported_as_the_point_it_could_not_record(tmp_path):
    """Another process holds the file's write lock from the 3rd point on: the trace ends parked,
    and the error says which write failed and why (not that closing the trace failed too)."""
    from fakes import FakeWorkstation, operator_start
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.shapes import load_shape

    outline = load_shape("square").placed((0.3, 0))
    ws = FakeWorkstation(outline)
    db = tmp_path / "lib.db"
    blocker = sqlite3.connect(db, isolation_level=None)
    seen = []

    def lock_it_elsewhere(p: ContourPoint) -> None:
        seen.append(p)
        if len(seen) == 3:
            blocker.execute("BEGIN IMMEDIATE")

    try:
        with Library.open(db, timeout_s=0.2) as library:
            with pytest.raises(StoreError, match="cannot record a point of trace 1: database is locked"):
                trace_and_store(ws, library, approach=operator_start(outline), profile="ideal",
                                probe=None, seed=0, on_point=lock_it_elsewhere)
    finally:
        blocker.close()
    assert not np.any(ws.force_base())  # parked: nothing presses on the probe
    with Library.open(db, readonly=True) as library:
        (record,) = library.traces()
        assert record.status is TraceStatus.RUNNING and len(library.contour(1)) == len(seen)


def test_live_views_see_the_arm_at_each_point_and_progress_comes_after_the_commit(tmp_path):
    """A video frame or live view of point k is drawn with the arm at point k (the last one
    too, not after the park), while the progress hook still waits for the commit."""
    from fakes import FakeWorkstation, operator_start
    from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward
    from forcetrace.jobs.session import trace_and_store
    from forcetrace.shapes import load_shape
    from forcetrace.tracing.config import PAPER_CONFIG

    outline = load_shape("square").placed((0.3, 0))
    ws = FakeWorkstation(outline)
    db = tmp_path / "lib.db"
    arm_off_point_m: list[float] = []
    committed_at_progress: list[tuple[int, int]] = []

    def view(p: ContourPoint) -> None:
        arm_off_point_m.append(float(np.linalg.norm(forward(ws.q, DEFAULT_GEOMETRY) - p.p_base_m)))

    def progress(p: ContourPoint) -> None:
        committed_at_progress.append((len(committed_at_progress) + 1, committed_points(db)))

    with Library.open(db) as library:  # 20 points, then the park (not closed: failed)
        outcome = trace_and_store(ws, library, approach=operator_start(outline), profile="ideal",
                                  config=replace(PAPER_CONFIG, max_points=20), probe=None, seed=0,
                                  on_point=progress, on_recorded=view)
    assert len(arm_off_point_m) == len(committed_at_progress) == len(outcome.result.contour) == 20
    assert max(arm_off_point_m) < 1e-9  # [m]; the last point's view came 70 mm late, after the park
    assert all(n >= k for k, n in committed_at_progress)


def test_the_writer_thread_is_joined_even_when_closing_its_connection_fails(tmp_path, monkeypatch):
    """(as when Ctrl-C interrupts the wait for the close: the thread must not outlive the block)"""
    db = tmp_path / "lib.db"
    with Library.open(db) as library:
        trace_id = begin(library)
        closing = Library.close

        def failing_on_the_writer_thread(self: Library) -> None:
            closing(self)
            if threading.current_thread().name.startswith("forcetrace-recorder"):
                raise KeyboardInterrupt

        monkeypatch.setattr(Library, "close", failing_on_the_writer_thread)
        with pytest.raises(KeyboardInterrupt):
            with TraceRecorder(library) as recorder:
                recorder.add_point(trace_id, point(0))
        assert not [t for t in threading.enumerate() if t.name.startswith("forcetrace-recorder")]
        assert len(library.contour(trace_id)) == 1


def test_a_point_is_stored_as_it_was_recorded_even_if_its_arrays_change_before_the_write(tmp_path):
    """The writer thread commits later than add_point returns (here: another connection holds
    the write lock for 0.3 s); a caller (a plug-in) reusing its arrays meanwhile must not change
    what is stored."""
    db = tmp_path / "lib.db"
    original = point(7)
    recorded = ContourPoint(original.q_rad.copy(), original.p_base_m.copy(), original.f_base_n.copy(),
                            original.t_s)
    with Library.open(db) as library:
        trace_id = begin(library)
        blocker = sqlite3.connect(db, isolation_level=None, check_same_thread=False)
        blocker.execute("BEGIN IMMEDIATE")
        release = threading.Timer(0.3, blocker.rollback)
        release.start()
        with TraceRecorder(library) as recorder:
            recorder.add_point(trace_id, recorded)
            for array in (recorded.q_rad, recorded.p_base_m, recorded.f_base_n):
                array[:] = 99.0  # the caller's next point, written into the same buffers
        release.join()
        blocker.close()
        contour = library.contour(trace_id)
    stored = np.concatenate([contour.q_rad[0], contour.p_base_m[0], contour.f_base_n[0]])
    assert np.array_equal(stored, np.concatenate([original.q_rad, original.p_base_m, original.f_base_n]))
