"""The one guard every command that writes a file calls: nothing it writes may land on the part
library, a file SQLite keeps beside it, an input, or another output.

Paths are compared as the files they name: symlinks resolved (a dangling one by where it points),
hard links by device and inode. And an existing SQLite database or write-ahead log is never an
output, whatever its name: ``plot 1 -o elsewhere.png`` where elsewhere.png is a hard link to a
library in another folder is refused too.
"""

from __future__ import annotations

import os
from pathlib import Path

from forcetrace.errors import UsageError

DEFAULT_DB = "forcetrace.db"
"""The part library of a command without --db (`forcetrace trace`'s default)."""

_SQLITE_MAGICS = {b"SQLite format 3\x00": "a SQLite database (a part library?)",
                  b"\x37\x7f\x06\x82": "a SQLite write-ahead log",
                  b"\x37\x7f\x06\x83": "a SQLite write-ahead log",
                  b"\xd9\xd5\x05\xf9\x20\xa1\x63\xd7": "a SQLite rollback journal"}


def library_files(db: str | os.PathLike) -> list[Path]:
    """The part library and the files SQLite keeps beside it (-wal, -shm, -journal)."""
    path = Path(db)
    return [path] + [path.with_name(path.name + suffix) for suffix in ("-wal", "-shm", "-journal")]


def refuse_overwrites(outputs: dict[str, str | None], *, db: str | os.PathLike | None = None,
                      inputs: dict[str, str | None] | None = None) -> None:
    """Raise UsageError, before anything moves or is written, if an output path is the part
    library (or its -wal/-shm/-journal file), an input file, another output, or an existing
    SQLite file (except the output named ``--db``: the library itself, which a command fills).

    Args:
        outputs: Option name -> path to be written (None: not given).
        db: The part library path, or None if the command has none (a command without --db
            passes DEFAULT_DB: the library a `trace` here would write).
        inputs: Option name -> path read by the command (None or a name that is no file: not
            checked).

    Raises:
        UsageError: One line naming the option, the path and what it would overwrite.
    """
    taken: list[tuple[str, Path]] = [] if db is None else [
        ("--db" if p == Path(db) else f"the library's {p.name[len(Path(db).name):]} file", p)
        for p in library_files(db)]
    for option, path in (inputs or {}).items():
        if path and Path(path).is_file():
            taken.append((option, Path(path)))
    for option, path in outputs.items():
        if not path:
            continue
        for owner, other in taken:
            if same_file(Path(path), other):
                raise UsageError(f"{option} {path!r} would overwrite {owner} ({other}); give "
                                 "another file name")
        kind = None if option == "--db" else _sqlite_kind(Path(path))
        if kind is not None:
            raise UsageError(f"{option} {path!r} is {kind}; give another file name")
        taken.append((option, Path(path)))


def same_file(a: Path, b: Path) -> bool:
    """True if the two paths name one file (symlinks resolved; hard links by inode)."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):  # a symlink loop: it names no file we could overwrite
        return False


def _sqlite_kind(path: Path) -> str | None:
    """What SQLite file `path` is (following symlinks), or None if it is none or is not there."""
    try:
        if not path.is_file():
            return None
        with open(path, "rb") as handle:
            head = handle.read(16)
    except OSError:
        return None
    for magic, kind in _SQLITE_MAGICS.items():
        if head.startswith(magic):
            return kind
    return None
