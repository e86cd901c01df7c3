"""The paper algorithm's contours, bit for bit: `forcetrace trace` (table search, then the trace)
on three parts and two profiles, every stored point (joint angles, point, force, time as float64)
hashed. The hashes were measured on commit 36d9327, before arms were data; a change that moves
any recorded point by one unit in the last place fails here."""

import hashlib
import sqlite3
import struct

import pytest

from forcetrace.cli import main

pytestmark = pytest.mark.slow

GOLDEN = {
    ("square", "ideal", "0"): (541, "1db22b110ca18840"),
    ("l-notch", "paper", "3"): (533, "d1b4e679df153bf2"),
    ("circle", "paper", "0"): (428, "8149b03f3cab01b5"),
}


def _contour_hash(db: str, trace_id: int) -> tuple[int, str]:
    with sqlite3.connect(db) as connection:
        rows = connection.execute(
            "SELECT q1_rad, q2_rad, q3_rad, q4_rad, q5_rad, x_m, y_m, z_m, fx_n, fy_n, fz_n, t_s "
            "FROM points WHERE trace_id = ? ORDER BY idx", (trace_id,)).fetchall()
    digest = hashlib.sha256()
    for row in rows:
        digest.update(struct.pack("<12d", *row))
    return len(rows), digest.hexdigest()[:16]


@pytest.mark.parametrize("shape, profile, seed", list(GOLDEN), ids=["-".join(k) for k in GOLDEN])
def test_the_paper_algorithm_records_the_same_points_to_the_last_bit(tmp_path, capsys, shape, profile, seed):
    db = str(tmp_path / "golden.db")
    assert main(["trace", "--shape", shape, "--profile", profile, "--seed", seed, "--db", db,
                 "--json", "--quiet"]) == 0
    capsys.readouterr()
    assert _contour_hash(db, 1) == GOLDEN[(shape, profile, seed)]
