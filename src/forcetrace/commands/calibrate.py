"""`forcetrace calibrate`: identify the arm's parametric errors from a known artefact.

    forcetrace calibrate --shape REF [--place DX,DY,DEG ...] [--profile ideal|paper] [--seed N] [--db FILE] [--json]
                         [--robot sim|serial:PORT] [--sensor sim|serial:PORT|netft://HOST[:PORT]]
                         [--algorithm improved|NAME|PATH.py:FACTORY|MODULE:FACTORY]

Finds the reference shape REF by the table search (the known outline, placed by --place, only
scores the fit) and traces it with the improved tracer at two contact forces, fits link lengths,
zero offsets, gear ratios and the tip compliance with their 1-sigma uncertainties
(`forcetrace.improved.calibration`) and
stores the calibration in the part library --db under the arm's key, PLACE:NAME@DIGEST (PLACE
in the simulator "sim:PROFILE:SEED": the same seed gives the same arm; over serial the --robot
value; NAME@DIGEST the --arm's name and a digest of its numbers, `forcetrace.arms`). A later
`trace --algorithm improved` with the same --db, profile, seed and arm uses the newest one. Prints the fitted parameters and residual;
with --json one JSON object on the last stdout line, every key with its unit: the fitted changes
``l2_change_m``, ``l3_change_m``, ``zero1_change_counts`` .. ``zero3_change_counts``,
``gear2_change_rel``, ``gear3_change_rel``; ``uncertainty`` (their 1-sigma, the same keys, and
the compliance's ``c_rr_mm_per_n`` ...); ``compliance`` (mm/N, N/mm); ``sigma`` keeps the
internal names (l2 [m], zero1 [counts], c_rr [m/N], ...) as documented before.

--place may be repeated: the reference is traced at each place (on the simulator the object is
set there; on hardware the operator is asked to move it and press Enter) and the places are
fitted together, which pins the arm's radial error over the radii they span
(`forcetrace.improved.run.REFERENCE_PLACES`: the square at the centre, then turned 45 degrees
25 mm toward and away from the base). ``reference_places`` in the JSON lists them.

--algorithm (default improved) chooses the reference trace's algorithm. Another one (the paper's,
a plug-in) traces the reference once and the fit is the geometry only, from its joint angles and
whatever deflection its finisher removed (none for the paper's: the fit then absorbs the
compliance shrink into the geometry).
"""

from __future__ import annotations

import argparse
import sys

from forcetrace.sim.part import load_placed_shape
from forcetrace.strictjson import dumps
from forcetrace.terminal.interrupts import Interrupts
from forcetrace.commands.common import (add_algorithm_option, chosen_algorithm, add_db_option, add_profile_options,
                                        add_workstation_options, open_workstation, placement,
                                        print_summary)
from forcetrace.terminal.progress import TraceProgress, add_quiet_option


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `calibrate` subcommand."""
    parser = subparsers.add_parser("calibrate", help="calibrate the arm on a known reference shape")
    parser.add_argument("--shape", required=True, help="the reference: a named shape or a .json/.svg file")
    parser.add_argument("--place", type=placement, action="append", metavar="DX,DY,DEG",
                        help="where the reference stands on the table: rotate DEG degrees CCW about "
                        "the table origin, then shift DX, DY metres (table frame; default 0,0,0); "
                        "repeat to trace it at several places and fit them together (on hardware "
                        "the operator is asked to move it between places)")
    add_profile_options(parser)
    add_db_option(parser)
    add_workstation_options(parser)
    add_algorithm_option(parser, default="improved")
    parser.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    add_quiet_option(parser)
    parser.set_defaults(run=run)


def _aborted(args: argparse.Namespace, ws, interrupts: Interrupts) -> int:
    """A calibration stopped by SIGINT/SIGTERM/SIGHUP: nothing stored, the JSON line, exit 1."""
    from forcetrace.channel import MotionChannel
    from forcetrace.tracing.config import PAPER_CONFIG

    parked = MotionChannel.of(ws).is_parked(lift_z_m=PAPER_CONFIG.safe_p_base_m[2])
    summary = {"calibration_id": None, "status": "aborted", "interrupted_by": interrupts.name,
               "parked": parked, "stopped_safely": parked}  # ended early: stopped safely = parked
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary("calibration aborted", summary)
    return 1


def run(args: argparse.Namespace) -> int:
    """Trace the reference at each --place, fit, store, report."""
    from forcetrace.algorithms import arm_key_for
    from forcetrace.errors import UsageError
    from forcetrace.store import Library

    places = args.place or [placement("0,0,0")]
    if len(places) > 1 and args.algorithm.spec != "improved":
        raise UsageError("several --place need --algorithm improved (the joint fit of the reference "
                         "at two forces per place); give one --place")
    shapes = [load_placed_shape(args.shape, where, profile=args.profile, geometry=args.arm.geometry)
              for where in places]
    with Library.open(args.db) as library:
        key = arm_key_for(args.robot, args.profile, args.seed, args.arm)
        with Interrupts() as interrupts:
            done = _calibrated(args, key, shapes, [where.text() for where in places], interrupts)
            if isinstance(done, int):
                return done
        fit, outcome = done
        calibration_id = library.save_calibration(arm_key=key, parameters=fit.parameters(),
                                                  residual_mm=fit.residual_mm)
    summary = {"calibration_id": calibration_id, "arm_key": key, "reference_shape": shapes[0].name,
               "reference_places": fit.extra.get("reference_places", [places[0].text()]),
               "residual_mm": fit.residual_mm, "residual_before_mm": fit.residual_before_mm,
               "points": fit.points, "iterations": fit.iterations,
               "sim_time_s": outcome.result.sim_time_s, **with_units(fit.parameters()["fitted"]),
               "eccentricity": fit.eccentricity.as_dict(),
               **{k: v for k, v in fit.extra.items() if k.endswith("_factor")}}
    if fit.compliance is not None:
        summary.update(compliance=fit.compliance.as_dict(), sigma=fit.sigma,
                       uncertainty=with_units(fit.sigma),
                       reference_sim_time_s=fit.extra.get("reference_sim_time_s"))
    if args.json:
        sys.stdout.write(dumps(summary) + "\n")
    else:
        print_summary(f"calibration {calibration_id} of {key} on {shapes[0].name}", summary)
    return 0


def _calibrated(args: argparse.Namespace, key: str, shapes: list, places: list[str],
                interrupts: Interrupts):
    """Trace the reference at each place and fit: (Calibration, first reference trace), or the
    exit code of a calibration that failed or was stopped (its line already written)."""
    from forcetrace.improved.calibration import CalibrationError
    from forcetrace.improved.compensation import CompensationError
    from forcetrace.improved.run import calibrate_geometry_on, fit_references, trace_reference
    from forcetrace.tracing.strategies import AlgorithmSetup

    references = []
    for number, (shape, where) in enumerate(zip(shapes, places)):
        last = number == len(shapes) - 1
        with open_workstation(args, shape, profile=args.profile, seed=args.seed) as ws:
            try:
                with TraceProgress(f"calibrate on {shape.name} at {where}", quiet=args.quiet) as progress:
                    if args.algorithm.spec != "improved":
                        algorithm = chosen_algorithm(args).build(AlgorithmSetup(geometry=ws.nominal_geometry))
                        return calibrate_geometry_on(ws, shape, algorithm, on_point=progress.on_point,
                                                     should_abort=interrupts.should_abort)
                    references.append(trace_reference(ws, shape, on_point=progress.on_point,
                                                      should_abort=interrupts.should_abort))
                if last:
                    fit = fit_references(references, nominal=ws.nominal_geometry,
                                         probe_radius_m=ws.probe_radius_m)
            except (CalibrationError, CompensationError) as error:
                if interrupts.received is None:  # ran, but the reference gave no fit: exit 1
                    return _failed(args, key, shape.name, str(error), ws)
                return _aborted(args, ws, interrupts)
            if not last and not _placed_by_operator(args, shapes[number + 1].name, places[number + 1], interrupts):
                if interrupts.received is not None:
                    return _aborted(args, ws, interrupts)
                return _failed(args, key, shape.name, f"the reference was not set at {places[number + 1]}", ws)
    fit.extra.update(reference_places=places)
    return fit, references[0].outcomes[0]


def _placed_by_operator(args: argparse.Namespace, name: str, where: str, interrupts: Interrupts) -> bool:
    """Before the reference's next place: the simulator sets it there itself; on hardware ask
    the operator to move it and wait for Enter (False: stdin closed, or a signal came first)."""
    import select

    if args.robot == "sim":
        return True
    print(f"forcetrace: set the reference {name} at {where} (DX,DY,DEG on the table), then press "
          "Enter", file=sys.stderr, flush=True)
    while interrupts.received is None:
        ready, _, _ = select.select([sys.stdin], [], [], 0.2)
        if ready:
            return bool(sys.stdin.readline())
    return False


FITTED_UNITS = {"l2": ("l2_change_m", 1.0), "l3": ("l3_change_m", 1.0),
                "zero1": ("zero1_change_counts", 1.0), "zero2": ("zero2_change_counts", 1.0),
                "zero3": ("zero3_change_counts", 1.0), "gear2": ("gear2_change_rel", 1.0),
                "gear3": ("gear3_change_rel", 1.0), "c_rr": ("c_rr_mm_per_n", 1e3),
                "c_rt": ("c_rt_mm_per_n", 1e3), "c_tt": ("c_tt_mm_per_n", 1e3),
                "backlash": ("backlash_mm", 1e3), "c_rr_per_m": ("c_rr_mm_per_n_per_m", 1e3),
                "c_tt_per_m": ("c_tt_mm_per_n_per_m", 1e3),
                **{f"ecc{j}_{part}": (f"eccentricity{j}_{part}_counts", 1.0) for j in (1, 2, 3, 4)
                   for part in ("cos", "sin")}}
"""The calibrate JSON's key [and scale] of each fitted parameter (`forcetrace.improved.calibration`
names them l2, zero1, ..., ecc1_cos, ..., in m, controller counts, relative gear error and m/N):
every key carries its unit. ``sigma`` keeps the internal names and units, as documented."""


def with_units(values: dict) -> dict:
    """Fitted parameters (or their 1-sigma uncertainties) by internal name, as {key with unit:
    value in that unit} (`FITTED_UNITS`; an unknown name is kept as it is)."""
    out = {}
    for name, value in values.items():
        key, scale = FITTED_UNITS.get(name, (name, 1.0))
        out[key] = float(value) * scale
    return out


def _failed(args: argparse.Namespace, key: str, shape: str, message: str, ws) -> int:
    """No calibration stored: the JSON line (calibration_id null, whether the arm is parked) or
    one line on stderr; exit 1."""
    from forcetrace.channel import MotionChannel
    from forcetrace.tracing.config import PAPER_CONFIG

    parked = MotionChannel.of(ws).is_parked(lift_z_m=PAPER_CONFIG.safe_p_base_m[2])
    if args.json:
        sys.stdout.write(dumps({"calibration_id": None, "arm_key": key, "reference_shape": shape,
                                "message": message, "parked": parked}) + "\n")
    else:
        said = "the arm is parked (backed off and lifted)" if parked else "the arm is NOT parked"
        print(f"forcetrace: calibration failed: {message}; {said}", file=sys.stderr)
    return 1
