"""The lab's parts: a part on the force table and where the operator starts the approach.

A part file (JSON) is

    {"name": "cam", "shape": {...a shape JSON object (forcetrace.shapes.jsonfile)...},
     "place": [dx_m, dy_m, deg], "start": [x_m, y_m], "toward": [dx, dy],
     "profile": "paper", "probe": "compliant", "seed": 3}

``start`` and ``toward`` are the operator's (the lab sheet says where to start, in the base
frame, as the paper's operator did); the outline is the part's drawing, which only measures
(`forcetrace.evaluation.metrics`): the tracer never sees it. The grader's built-in set
(`forcetrace/lab/parts/*.json`) is not copied into a workspace; an instructor keeps other
parts hidden with ``lab check --parts DIR``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from forcetrace.errors import UsageError

PART_KEYS = ("name", "shape", "place", "start", "toward", "profile", "probe", "seed")
"""Every key a part file may have."""

REPORT_PARTS = {"square": {"name": "square", "shape": "square", "place": [0.0, 0.0, 0.0], "start": [0.3, -0.06],
                           "toward": [0.0, 1.0], "profile": "paper", "probe": "compliant", "seed": 0}}
"""The parts students trace themselves (`lab run --part NAME`) for the analysis exercise."""


@dataclass(frozen=True)
class LabPart:
    """A part on the table and the operator's start.

    Attributes:
        name: The part's name.
        shape: The placed `forcetrace.shapes.Shape` (table frame).
        start_xy_m: Start of the approach, (2,) [m] in the base frame.
        toward_xy: Approach direction, (2,), unit, base frame.
        profile: The simulated workstation's profile.
        probe: "compliant" or "stiff".
        seed: The workstation's seed.
    """

    name: str
    shape: Any
    start_xy_m: tuple[float, float]
    toward_xy: tuple[float, float]
    profile: str
    probe: str
    seed: int

    def with_probe(self, probe: str) -> LabPart:
        """The same part traced with another probe."""
        return LabPart(self.name, self.shape, self.start_xy_m, self.toward_xy, self.profile, probe, self.seed)


def part_from_dict(data: Any, *, where: str) -> LabPart:
    """A part from its JSON object.

    Raises:
        UsageError: a missing or unknown key, a bad shape, or a start that is not two numbers.
    """
    from forcetrace.errors import ForcetraceError
    from forcetrace.shapes import Placement, load_shape, place
    from forcetrace.shapes.jsonfile import shape_from_json_dict

    if not isinstance(data, dict):
        raise UsageError(f"{where}: a lab part is a JSON object with keys {', '.join(PART_KEYS)}")
    unknown = sorted(set(data) - set(PART_KEYS))
    missing = [k for k in ("shape", "start", "toward") if k not in data]
    if unknown or missing:
        raise UsageError(f"{where}: {'unknown key ' + unknown[0] if unknown else 'missing key ' + missing[0]}; "
                         f"valid keys: {', '.join(PART_KEYS)}")
    try:
        name = str(data.get("name") or Path(where).stem)
        shape = data["shape"]
        shape = load_shape(shape) if isinstance(shape, str) else shape_from_json_dict(shape, default_name=name)
        dx, dy, deg = (float(v) for v in data.get("place", (0.0, 0.0, 0.0)))
        start = _pair(data["start"], "start")
        toward = _pair(data["toward"], "toward")
    except (ForcetraceError, TypeError, ValueError) as error:
        raise UsageError(f"{where}: {error}") from None
    norm = float(np.hypot(*toward))
    if not norm > 0:
        raise UsageError(f"{where}: toward must be a non-zero direction")
    probe = str(data.get("probe", "compliant"))
    if probe not in ("compliant", "stiff"):
        raise UsageError(f"{where}: probe {probe!r}: give compliant or stiff")
    return LabPart(name=name, shape=place(shape, Placement(dx, dy, deg)), start_xy_m=start,
                   toward_xy=(toward[0] / norm, toward[1] / norm), profile=str(data.get("profile", "paper")),
                   probe=probe, seed=int(data.get("seed", 0)))


def _pair(value: Any, what: str) -> tuple[float, float]:
    x, y = (float(v) for v in value)
    if not (np.isfinite(x) and np.isfinite(y)):
        raise ValueError(f"{what} must be two finite numbers")
    return (x, y)


def load_parts(directory: Path | None) -> list[LabPart]:
    """The parts of a directory (*.json, by name), or the built-in hidden set for None.

    Raises:
        UsageError: no part files there, or one is not a part.
    """
    if directory is None:
        folder = resources.files("forcetrace.lab").joinpath("parts")
        texts = sorted((item.name, item.read_text(encoding="utf-8")) for item in folder.iterdir()
                       if item.name.endswith(".json"))
    else:
        texts = [(p.name, p.read_text(encoding="utf-8")) for p in sorted(directory.glob("*.json"))]
    if not texts:
        raise UsageError(f"--parts {directory}: no lab part files (*.json) there")
    parts = []
    for name, text in texts:
        try:
            data = json.loads(text)
        except ValueError as error:
            raise UsageError(f"{name}: not JSON: {error}") from None
        parts.append(part_from_dict(data, where=name))
    return parts


def report_part(spec: str) -> LabPart:
    """A part for `lab run`: a name from REPORT_PARTS or a part file.

    Raises:
        UsageError: neither.
    """
    if spec in REPORT_PARTS:
        return part_from_dict(REPORT_PARTS[spec], where=spec)
    path = Path(spec)
    if not path.is_file():
        raise UsageError(f"--part {spec!r}: give {', '.join(REPORT_PARTS)} or a lab part file (.json)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as error:
        raise UsageError(f"--part {spec!r}: not JSON: {error}") from None
    return part_from_dict(data, where=spec)
