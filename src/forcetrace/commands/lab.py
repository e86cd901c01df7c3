"""`forcetrace lab new|check|run`: the paper's laboratory experiment as a course.

    forcetrace lab new DIR [--with-solutions] [--arm NAME|FILE]
    forcetrace lab check DIR [--exercise NAME] [--json] [--gradescope FILE] [--parts DIR]
                             [--robot URL --sensor URL]
    forcetrace lab run DIR [--part NAME|FILE] [--probe compliant|stiff] [--param KEY=VALUE ...]
                           [--json]

`check` exits 0 when every exercise has full marks, 1 otherwise, 2 on bad input; with
``--json`` its last stdout line is one JSON object (`forcetrace.lab.report`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forcetrace.commands.common import output_file, wrote
from forcetrace.errors import UsageError
from forcetrace.strictjson import dumps


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `lab` subcommand and its verbs."""
    from forcetrace.lab import EXERCISES

    parser = subparsers.add_parser("lab", help="the laboratory experiment: student workspaces and their grader")
    verbs = parser.add_subparsers(dest="lab_verb", required=True, metavar="VERB")
    new = verbs.add_parser("new", help="write a student workspace (kinematics, interfaces, tracer, analysis)")
    new.add_argument("directory", metavar="DIR", help="a new (or empty) directory")
    new.add_argument("--with-solutions", action="store_true",
                     help="fill the bodies with the reference implementations (instructors)")
    new.add_argument("--arm", default=None, metavar="NAME|FILE",
                     help="the arm the workspace is for (a registry name or an arm TOML file), recorded "
                     "in DIR/lab.toml")
    new.set_defaults(run=run_new)
    check = verbs.add_parser("check", help="grade a workspace: a table (or --json), exit 0 on full marks")
    check.add_argument("directory", metavar="DIR", help="the workspace")
    check.add_argument("--exercise", choices=EXERCISES, default=None, help="only this exercise")
    check.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    check.add_argument("--gradescope", default=None, metavar="FILE", type=output_file(".json"),
                       help="write Gradescope's results.json here")
    check.add_argument("--parts", default=None, metavar="DIR",
                       help="lab parts for the tracer exercise (default: the built-in hidden set)")
    check.add_argument("--robot", default=None, metavar="URL",
                       help="drive a real arm (serial:PORT) for the tracer checks; needs --sensor")
    check.add_argument("--sensor", default=None, metavar="URL", help="the force sensor with --robot")
    check.set_defaults(run=run_check)
    trace = verbs.add_parser("run", help="trace a lab part with the workspace's tracer, save the run in DIR/runs")
    trace.add_argument("directory", metavar="DIR", help="the workspace")
    trace.add_argument("--part", default="square", metavar="NAME|FILE",
                       help="a lab part by name (square) or a lab part file (.json) (default square)")
    trace.add_argument("--probe", choices=("compliant", "stiff"), default="compliant",
                       help="the probe (default compliant; stiff for the chatter exercise)")
    trace.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                       help="a tracer parameter (tracer.PARAMS), e.g. --param step_m=0.0005; repeatable")
    trace.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    trace.set_defaults(run=run_trace)


def run_new(args: argparse.Namespace) -> int:
    """Write the workspace."""
    from forcetrace.lab.scaffold import new_workspace

    written = new_workspace(Path(args.directory), with_solutions=args.with_solutions, arm=args.arm)
    kind = "with the reference solutions" if args.with_solutions else "for a student"
    wrote(args.directory, f"lab workspace {kind}: {', '.join(p.name for p in written)}")
    if args.with_solutions:
        from forcetrace.lab.analysis import fill_reference_analysis

        fill_reference_analysis(Path(args.directory))
        wrote(Path(args.directory) / "analysis.toml", "the figures of the reference runs (runs/*.json)")
    return 0


def run_check(args: argparse.Namespace) -> int:
    """Grade, print, write the Gradescope file; exit 0 on full marks, else 1."""
    from forcetrace.lab import EXERCISES
    from forcetrace.lab.grader import GradeOptions, grade

    workspace = Path(args.directory)
    if (args.robot is None) != (args.sensor is None):
        raise UsageError("--robot and --sensor go together (a real arm and its force sensor)")
    parts = None if args.parts is None else Path(args.parts)
    if parts is not None and not parts.is_dir():
        raise UsageError(f"--parts {args.parts!r}: not a directory of lab parts (*.json)")
    if args.gradescope and _inside_existing(Path(args.gradescope), workspace):
        raise UsageError(f"--gradescope {args.gradescope!r} would overwrite a file of the workspace (an input: "
                         "e.g. a saved run); give a new file")
    exercises = (args.exercise,) if args.exercise else EXERCISES
    result = grade(workspace, GradeOptions(exercises=exercises, parts=parts, robot=args.robot, sensor=args.sensor))
    if args.gradescope:
        Path(args.gradescope).write_text(dumps(result.gradescope()) + "\n", encoding="utf-8")
    if args.json:
        sys.stdout.write(dumps(result.as_dict()) + "\n")
    else:
        print(result.table())
        if args.gradescope:
            wrote(args.gradescope, "Gradescope results")
    return 0 if result.full_marks else 1


def _inside_existing(path: Path, workspace: Path) -> bool:
    """Whether `path` is an existing file inside the workspace."""
    return workspace.is_dir() and path.exists() and path.resolve().is_relative_to(workspace.resolve())


def run_trace(args: argparse.Namespace) -> int:
    """Trace a lab part with the workspace's tracer, retrace it, save the run; exit 0 if it
    closed, else 1."""
    from forcetrace.lab.runs import trace_and_save

    summary = trace_and_save(Path(args.directory), part=args.part, probe=args.probe, params=args.param)
    if summary.get("saved") is None:
        print(f"forcetrace: {summary['message']}", file=sys.stderr)
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        for key in ("part", "probe", "closed", "message", "points", "peak_force_oz", "readings_in_band",
                    "x_shrink_mm", "y_shrink_mm", "edge_distortion_mm", "jaggedness_mm", "chatter_oz",
                    "retrace_time_ratio", "kinematics", "saved"):
            print(f"{key}: {summary.get(key)}")
    return 0 if summary.get("closed") else 1
