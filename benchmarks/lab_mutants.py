"""How strong is the lab's grader? Single-operator mutants of the reference solutions.

Each mutant (`forcetrace.lab.mutants`: + and -, * and // or /, < and >, <= and >=, an integer
constant off by one, one token inside one solution body) is written into a copy of a workspace
made with the reference solutions and graded (`forcetrace lab check --exercise` of its file);
it is *caught* when that exercise scores below full marks (the checks after its first failed
one are skipped: they cannot un-catch it). Prints one line per mutant and the
share caught, per exercise and overall; also counts mutants that crashed the grader (an
exception out of `grade`, never expected) and traces that did not end parked (the tracer's
"closed" check says "not left parked"). Exit 1 if the share is below 80 %, a mutant crashed
the grader or left the arm loaded.

    PYTHONPATH=src python benchmarks/lab_mutants.py [--per-exercise N] [--seed S] [--all]

By default N = 8 mutants of each of kinematics.py, interfaces.py and tracer.py, drawn with a
seeded numpy Generator (a few minutes on two cores); --all grades every mutant (about 210).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from forcetrace.lab.grader import GradeOptions, grade
from forcetrace.lab.mutants import TEMPLATES, Mutant, mutants_of
from forcetrace.lab.scaffold import new_workspace

TARGET = 0.8
"""Share of mutants the checks must catch."""

TIME_LIMIT_S = 60.0
"""Cap on each check's time limit for a mutant (a mutated loop may never end) [s]."""


def sample(per_exercise: int | None, seed: int) -> list[Mutant]:
    """`per_exercise` mutants of each exercise drawn with Generator(seed), or all (None)."""
    rng = np.random.default_rng(seed)
    chosen: list[Mutant] = []
    for exercise in TEMPLATES:
        every = mutants_of(exercise)
        if per_exercise is None or per_exercise >= len(every):
            chosen += every
        else:
            chosen += [every[i] for i in sorted(rng.choice(len(every), per_exercise, replace=False))]
    return chosen


def grade_mutant(base: Path, mutant: Mutant, scratch: Path) -> tuple[bool, str, bool]:
    """(caught, what the grader said, whether a trace was left unparked) for one mutant."""
    workspace = scratch / f"m{mutant.offset}-{mutant.exercise}"
    shutil.copytree(base, workspace)
    (workspace / f"{mutant.exercise}.py").write_text(mutant.source(), encoding="utf-8")
    options = GradeOptions(exercises=(mutant.exercise,), extra={"time_limit_s": TIME_LIMIT_S, "first_failure": True})
    result = grade(workspace, options)
    exercise = result.exercises[0]
    failure = exercise.first_failure
    loaded = any("not left parked" in c.hint for c in exercise.checks)
    said = "full marks" if failure is None else f"{exercise.score:g}/{exercise.max_score:g} {failure.name}: {failure.hint}"
    shutil.rmtree(workspace, ignore_errors=True)
    return failure is not None, said, loaded


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-exercise", type=int, default=8, help="mutants per exercise (default 8)")
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed (default 0)")
    parser.add_argument("--all", action="store_true", help="every mutant")
    args = parser.parse_args()
    chosen = sample(None if args.all else args.per_exercise, args.seed)
    caught: dict[str, list[bool]] = {e: [] for e in TEMPLATES}
    crashed = loaded = 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="lab-mutants-") as tmp:
        base = Path(tmp) / "reference"
        new_workspace(base, with_solutions=True)
        for mutant in chosen:
            t = time.perf_counter()
            try:
                hit, said, unparked = grade_mutant(base, mutant, Path(tmp))
            except Exception as error:  # the grader itself failed: never expected
                crashed += 1
                hit, said, unparked = True, f"GRADER CRASHED: {type(error).__name__}: {error}", False
            loaded += unparked
            caught[mutant.exercise].append(hit)
            print(f"{'caught  ' if hit else 'SURVIVED'} {time.perf_counter() - t:5.1f} s  {mutant.label()}  "
                  f"[{said[:150]}]", flush=True)
    total = [hit for hits in caught.values() for hit in hits]
    for exercise, hits in caught.items():
        print(f"{exercise:<11} {sum(hits)}/{len(hits)} caught")
    share = sum(total) / len(total) if total else 0.0
    print(f"overall     {sum(total)}/{len(total)} caught = {share:.0%} (target {TARGET:.0%}); grader crashes: "
          f"{crashed}; traces not ended parked: {loaded}; {time.perf_counter() - t0:.0f} s")
    return 0 if share >= TARGET and crashed == 0 and loaded == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
