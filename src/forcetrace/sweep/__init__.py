"""Tolerance sweeps: many arms x parts x algorithms, each run a pure function of its inputs.

``plan`` turns the command line into runs (`RunSpec`), ``runone`` traces one of them (the same
workstation, faults, algorithm and metrics as `forcetrace trace`, without the part library),
``engine`` runs them on a Dask cluster (an embedded ``LocalCluster`` or ``--scheduler``),
``table`` writes the rows (CSV or Parquet) and summarises them, ``figure`` plots them.

Dask (``dask``, ``distributed``) and ``pyarrow`` are the optional extra ``forcetrace[sweep]``:
`require_sweep_extra` turns their absence into one line saying how to install it.
"""

from __future__ import annotations

import importlib.util

from forcetrace.errors import UsageError

SWEEP_EXTRA = ("dask", "distributed", "pyarrow")
"""Modules the sweep needs beyond forcetrace's own dependencies."""


def require_sweep_extra(*modules: str) -> None:
    """Raise UsageError (one line, exit 2) if a module of the ``sweep`` extra is missing.

    Args:
        modules: The modules needed (default: all of SWEEP_EXTRA).
    """
    missing = [m for m in (modules or SWEEP_EXTRA) if importlib.util.find_spec(m) is None]
    if missing:
        raise UsageError(f"the sweep needs {', '.join(missing)}, which is not installed; "
                         "install the extra: pip install 'forcetrace[sweep]'")
