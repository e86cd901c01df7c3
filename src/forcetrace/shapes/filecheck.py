"""Shape files checked before a byte is parsed: a regular file (not a FIFO, a device or a
folder: those have no size to check and can block or never end), no larger than its budget."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from forcetrace.errors import ShapeError


def check_shape_file(path: str | Path, *, max_bytes: int, kind: str = "shape") -> int:
    """The size of the shape file at `path` [bytes], after checking it can be read whole.

    Args:
        path: The file (a symlink is followed: its target is checked).
        max_bytes: Largest size accepted [bytes].
        kind: What the file is, for the message ("shape", "DXF").

    Raises:
        ShapeError: Missing, not a regular file (a FIFO, /dev/urandom, a folder, a socket), or
            larger than `max_bytes`; one line saying what is valid.
    """
    where = str(path)
    try:
        info = os.stat(where)
    except FileNotFoundError:
        raise ShapeError(f"{kind} file {where!r} does not exist; valid: a path to a .json, .svg "
                         "or .dxf file") from None
    except OSError as error:
        raise ShapeError(f"{kind} file {where!r} cannot be read ({error.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        raise ShapeError(f"{kind} file {where!r} is {_kind_of(info.st_mode)}, not a regular file; "
                         "valid: a .json, .svg or .dxf file on disk")
    if info.st_size > max_bytes:
        raise ShapeError(f"{kind} file {where!r} is {info.st_size} bytes; valid: at most "
                         f"{max_bytes >> 20} MB")
    return info.st_size


def _kind_of(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"
