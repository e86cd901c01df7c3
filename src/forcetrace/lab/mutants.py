"""Single-operator mutants of the reference solutions, to measure how strong the grader is.

A mutant changes one token inside one solution body of a template (`scaffold.solution_blocks`):
an arithmetic operator (+ and -, * and // or /), a comparison (< and >, <= and >=) or an
integer constant (off by one). `benchmarks/lab_mutants.py` grades each one and reports the
share the checks catch.
"""

from __future__ import annotations

import io
import tokenize
from dataclasses import dataclass

from forcetrace.lab.scaffold import render, solution_blocks, template_text

SWAPS = {"+": "-", "-": "+", "*": "//", "//": "*", "/": "*", "<": ">", ">": "<", "<=": ">=", ">=": "<="}
"""Operator -> its mutant."""

TEMPLATES = {"kinematics": "kinematics.py.tmpl", "interfaces": "interfaces.py.tmpl", "tracer": "tracer.py.tmpl"}
"""Exercise -> the template whose solutions are mutated."""


@dataclass(frozen=True)
class Mutant:
    """One token of one solution body changed.

    Attributes:
        exercise: The exercise whose file it is.
        block: The solution block's marker text ("inverse: eqs 16-20, ...").
        line: Line of the token in the template (1-based).
        old, new: The token and its replacement.
        offset: Character offset of the token in the template.
    """

    exercise: str
    block: str
    line: int
    old: str
    new: str
    offset: int

    def label(self) -> str:
        """One line naming the mutant."""
        return f"{self.exercise}.{self.block.split(':')[0]} line {self.line}: {self.old} -> {self.new}"

    def source(self) -> str:
        """The workspace file with the reference solutions and this one change."""
        text = template_text(TEMPLATES[self.exercise])
        if text[self.offset:self.offset + len(self.old)] != self.old:
            raise ValueError(f"mutant {self.label()} does not match its template")
        return render(text[:self.offset] + self.new + text[self.offset + len(self.old):], with_solutions=True)


def mutants_of(exercise: str) -> list[Mutant]:
    """Every single-operator mutant of the exercise's solution bodies, in template order."""
    text = template_text(TEMPLATES[exercise])
    starts = _line_starts(text)
    found: list[Mutant] = []
    for block in solution_blocks(text):
        body = text[block.body_start:block.end]
        first_line = text.count("\n", 0, block.body_start) + 1
        for token in tokenize.generate_tokens(io.StringIO(body).readline):
            line = first_line + token.start[0] - 1
            offset = starts[line - 1] + token.start[1]
            if token.type == tokenize.OP and token.string in SWAPS:
                found.append(Mutant(exercise, block.what, line, token.string, SWAPS[token.string], offset))
            elif token.type == tokenize.NUMBER and token.string.isdigit():
                found.append(Mutant(exercise, block.what, line, token.string, str(int(token.string) + 1), offset))
    return found


def _line_starts(text: str) -> list[int]:
    starts, position = [0], 0
    for line in text.splitlines(keepends=True):
        position += len(line)
        starts.append(position)
    return starts
