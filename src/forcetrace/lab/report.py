"""The grade of a workspace: checks, exercises, the table, the JSON object and Gradescope's file.

    {"score", "max_score", "exercises": [{"name", "score", "max_score",
                                          "checks": [{"name", "passed", "hint"}]}]}

Gradescope's autograder reads ``results.json`` with a top-level ``score`` and a ``tests`` list,
each test with ``name``, ``score``, ``max_score`` and ``output``
(https://gradescope-autograders.readthedocs.io/en/latest/specs/): one test per check here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Check:
    """One check of an exercise.

    Attributes:
        name: What it checks ("forward", "closed on part-3", ...).
        passed: Whether the student's code passed it.
        hint: For a failed check, what went wrong and what to look at (one line); "" if passed.
        points: Points earned (0 or max_points, or in between for a share of parts).
        max_points: Points available.
    """

    name: str
    passed: bool
    hint: str
    points: float
    max_points: float

    @classmethod
    def of(cls, name: str, passed: bool, hint: str = "", *, weight: float = 1.0) -> Check:
        """A pass/fail check worth `weight` points; the hint is kept only when it failed."""
        return cls(name, bool(passed), "" if passed else hint, weight if passed else 0.0, weight)

    def as_dict(self) -> dict[str, Any]:
        """{"name", "passed", "hint"} plus the points."""
        return {"name": self.name, "passed": self.passed, "hint": self.hint,
                "score": self.points, "max_score": self.max_points}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Check:
        """The inverse of `as_dict` (the sandbox's lines)."""
        return cls(str(data["name"]), bool(data["passed"]), str(data["hint"]), float(data["score"]),
                   float(data["max_score"]))


@dataclass
class Exercise:
    """The checks of one exercise, in order."""

    name: str
    checks: list[Check] = field(default_factory=list)

    @property
    def score(self) -> float:
        """Points earned."""
        return round(sum(c.points for c in self.checks), 6)

    @property
    def max_score(self) -> float:
        """Points available."""
        return round(sum(c.max_points for c in self.checks), 6)

    @property
    def first_failure(self) -> Check | None:
        """The first failed check, or None."""
        return next((c for c in self.checks if not c.passed), None)

    def as_dict(self) -> dict[str, Any]:
        """{"name", "score", "max_score", "checks"}."""
        return {"name": self.name, "score": self.score, "max_score": self.max_score,
                "checks": [c.as_dict() for c in self.checks]}


@dataclass
class Grade:
    """The grade of a workspace: its exercises."""

    exercises: list[Exercise]

    @property
    def score(self) -> float:
        """Points earned."""
        return round(sum(e.score for e in self.exercises), 6)

    @property
    def max_score(self) -> float:
        """Points available."""
        return round(sum(e.max_score for e in self.exercises), 6)

    @property
    def full_marks(self) -> bool:
        """Every exercise has all its points (and there is at least one check)."""
        return self.max_score > 0 and all(e.score == e.max_score for e in self.exercises)

    def as_dict(self) -> dict[str, Any]:
        """The `--json` object (see module doc)."""
        return {"score": self.score, "max_score": self.max_score,
                "exercises": [e.as_dict() for e in self.exercises]}

    def gradescope(self) -> dict[str, Any]:
        """Gradescope's results.json: ``score`` and one test per check."""
        tests = [{"name": f"{e.name}: {c.name}", "score": c.points, "max_score": c.max_points,
                  "output": c.hint or "passed", "visibility": "visible"}
                 for e in self.exercises for c in e.checks]
        return {"score": self.score, "tests": tests, "visibility": "visible",
                "stdout_visibility": "visible"}

    def table(self) -> str:
        """The table a person reads: exercise, score, max, the first failing check's hint."""
        rows = [("exercise", "score", "max", "first failing check")]
        for e in self.exercises:
            failure = e.first_failure
            rows.append((e.name, _points(e.score), _points(e.max_score),
                         "all checks passed" if failure is None else f"{failure.name}: {failure.hint}"))
        rows.append(("total", _points(self.score), _points(self.max_score), ""))
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        lines = [f"{r[0]:<{widths[0]}}  {r[1]:>{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]}".rstrip() for r in rows]
        lines.insert(1, "-" * max(len(line) for line in lines))
        return "\n".join(lines)


def _points(value: float) -> str:
    return f"{value:g}"
