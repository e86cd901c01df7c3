"""Chatter: the contact force flipping across the band (paper section 4 (iii)).

A flip is one change between "contact lost" (|F| below the contact threshold F_contact_min)
and "pressed past the band" (|F| above F_jam) in the sequence of force readings, readings
inside the band in between ignored: lost -> pressed is one flip, pressed -> lost another.
Nothing here reads a true outline; the tracer may count its own flips with it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def force_states(force_n: ArrayLike, *, low_n: float, high_n: float) -> np.ndarray:
    """Each reading's state: -1 contact lost (|F| < low_n), +1 past the band (|F| > high_n), else 0.

    Args:
        force_n: Force magnitudes, shape (n,), in [N].
        low_n: Contact threshold F_contact_min [N].
        high_n: Upper band limit F_jam [N].

    Returns:
        States, shape (n,), ints in {-1, 0, 1}.
    """
    f = np.asarray(force_n, dtype=float).reshape(-1)
    return np.where(f < low_n, -1, np.where(f > high_n, 1, 0))


def count_flips(force_n: ArrayLike, *, low_n: float, high_n: float) -> int:
    """Number of flips between contact lost and pressed past the band (module doc).

    Args:
        force_n: Force magnitudes in reading order, shape (n,), in [N].
        low_n: Contact threshold F_contact_min [N].
        high_n: Upper band limit F_jam [N].
    """
    states = force_states(force_n, low_n=low_n, high_n=high_n)
    outside = states[states != 0]
    return int(np.count_nonzero(np.diff(outside) != 0)) if len(outside) > 1 else 0


def flip_indices(force_n: ArrayLike, *, low_n: float, high_n: float) -> np.ndarray:
    """Indices of the readings that complete a flip, shape (count_flips,), ints."""
    states = force_states(force_n, low_n=low_n, high_n=high_n)
    where = np.flatnonzero(states != 0)
    return where[1:][np.diff(states[where]) != 0] if len(where) > 1 else np.zeros(0, dtype=int)
