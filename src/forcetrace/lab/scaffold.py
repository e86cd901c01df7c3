"""`forcetrace lab new`: a student workspace written from the templates (package data).

A template holds the reference solution of each function between marker lines

    # BEGIN SOLUTION name: what to write
    ...reference body...
    # END SOLUTION

For students the block becomes ``raise NotImplementedError("TODO name: what to write")`` (the
signature, docstring and units stay); with ``--with-solutions`` the markers are dropped and the
reference body kept. The skeleton therefore imports nothing of forcetrace's answers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY
from forcetrace.errors import UsageError
from forcetrace.fixedpoint.fixed_kinematics import FixedGeometry

WORKSPACE_FILES = {"kinematics.py": "kinematics.py.tmpl", "interfaces.py": "interfaces.py.tmpl",
                   "tracer.py": "tracer.py.tmpl", "analysis.toml": "analysis.toml.tmpl",
                   "README.md": "README.md.tmpl"}
"""Workspace file -> template in forcetrace/lab/templates."""

MANIFEST = "lab.toml"
"""The workspace's own record: which arm, whether it holds the solutions."""

_BLOCK = re.compile(r"^(?P<indent>[ \t]*)# BEGIN SOLUTION (?P<what>[^\n]*)\n(?P<body>.*?)^[ \t]*# END SOLUTION\n",
                    re.MULTILINE | re.DOTALL)


@dataclass(frozen=True)
class SolutionBlock:
    """One marked reference body in a template.

    Attributes:
        what: The marker's text ("mul: X = (Y * Z) / SCALE ...").
        start, end: Character offsets of the whole block (markers included) in the template.
        body_start: Offset of the first body line.
    """

    what: str
    start: int
    end: int
    body_start: int


def template_text(name: str) -> str:
    """The text of template `name` (e.g. "kinematics.py.tmpl"), geometry filled in."""
    text = resources.files("forcetrace.lab").joinpath("templates", name).read_text(encoding="utf-8")
    return text.replace("@GEOMETRY@", geometry_lines(FixedGeometry.from_geometry(DEFAULT_GEOMETRY)))


def geometry_lines(g: FixedGeometry) -> str:
    """The arm's constants as Python lines: L1..L5 [0.1 mm], LOWER/UPPER [1/SCALE rad]."""
    lengths = "\n".join(f"L{i} = {getattr(g, f'l{i}')}" for i in range(1, 6))
    return f"{lengths}\nLOWER = {tuple(g.lower)}\nUPPER = {tuple(g.upper)}"


def solution_blocks(text: str) -> list[SolutionBlock]:
    """The marked reference bodies of a template, in order."""
    return [SolutionBlock(m["what"].strip(), m.start(), m.end(), m.start("body")) for m in _BLOCK.finditer(text)]


def render(text: str, *, with_solutions: bool) -> str:
    """A template as the student gets it (TODO stubs) or as the instructor does (solutions)."""
    def replace(match: re.Match[str]) -> str:
        if with_solutions:
            return match["body"]
        what = match["what"].strip().replace('"', "'")
        return f'{match["indent"]}raise NotImplementedError("TODO {what}")\n'
    return _BLOCK.sub(replace, text)


def new_workspace(directory: Path, *, with_solutions: bool, arm: str | None = None) -> list[Path]:
    """Write a student workspace into `directory` (created; must be empty or absent).

    Args:
        directory: Where the workspace goes.
        with_solutions: Fill the bodies with the reference implementations (instructors).
        arm: The ``--arm`` given (a registry name or a TOML file), recorded in lab.toml; None
            for the default arm.

    Returns:
        The files written.

    Raises:
        UsageError: the directory exists and is not empty, or is a file (nothing overwritten).
    """
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise UsageError(f"{directory}: exists and is not an empty directory; give a new one "
                         "(a workspace is never written over)")
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for target, name in WORKSPACE_FILES.items():
        path = directory / target
        text = template_text(name)
        path.write_text(render(text, with_solutions=with_solutions) if name.endswith(".py.tmpl") else text,
                        encoding="utf-8")
        written.append(path)
    (directory / "runs").mkdir()
    manifest = directory / MANIFEST
    arm_line = f"arm = {_toml_string(arm)}\n" if arm is not None else "# arm = \"default\"\n"
    manifest.write_text(f"# forcetrace lab workspace\nwith_solutions = {str(with_solutions).lower()}\n{arm_line}",
                        encoding="utf-8")
    written.append(manifest)
    return written


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
