"""Strict JSON for stdout and the part library: no NaN or infinity, ever (RFC 8259).

Every JSON line forcetrace prints and every JSON column it stores goes through `dumps`, so
what has no value is ``null`` and any strict parser reads it. numpy scalars and arrays become
plain numbers and lists, enums their value.

    >>> dumps({"rms_error_mm": float("nan"), "n": 3})
    '{"rms_error_mm": null, "n": 3}'
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(value: Any) -> Any:
    """A JSON-ready copy of `value` with NaN and infinities replaced by None.

    Dicts, lists and tuples are walked; numpy scalars and arrays become Python numbers and
    lists; enums (with a str/int/float ``value``) become that value.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(key) if not isinstance(key, str) else key: finite(item)
                for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(item) for item in value]
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if hasattr(value, "tolist"):  # numpy scalar or array
        return finite(value.tolist())
    if hasattr(value, "value") and isinstance(value.value, (str, int, float)):
        return finite(value.value)
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as JSON")


def dumps(value: Any, **options: Any) -> str:
    """JSON text of `value` after `finite` (``allow_nan=False``: a NaN can never slip out)."""
    return json.dumps(finite(value), allow_nan=False, **options)
