"""`forcetrace calibrate`: identify the arm's parametric errors from a known artefact.

    forcetrace calibrate --shape REF [--place DX,DY,DEG] [--profile ideal|paper] [--seed N] [--db FILE] [--json]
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
from forcetrace.commands.common import (add_algorithm_option, chosen_algorithm, add_db_option, add_place_option, add_profile_options,
                                        add_workstation_options, open_workstation,
                                        print_summary)
from forcetrace.terminal.progress import TraceProgress, add_quiet_option


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `calibrate` subcommand."""
    parser = subparsers.add_parser("calibrate", help="calibrate the arm on a known reference shape")
    parser.add_argument("--shape", required=True, help="the reference: a named shape or a .json/.svg file")
    add_place_option(parser)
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
    """Trace the reference, fit, store, report."""
    from forcetrace.algorithms import arm_key_for
    from forcetrace.improved.calibration import CalibrationError
    from forcetrace.improved.compensation import CompensationError
    from forcetrace.improved.run import calibrate_geometry_on, calibrate_on
    from forcetrace.store import Library
    from forcetrace.tracing.strategies import AlgorithmSetup

    shape = load_placed_shape(args.shape, args.place, profile=args.profile, geometry=args.arm.geometry)
    with Library.open(args.db) as library:
        key = arm_key_for(args.robot, args.profile, args.seed, args.arm)
        with Interrupts() as interrupts, open_workstation(args, shape, profile=args.profile,
                                                          seed=args.seed) as ws:
            try:
                with TraceProgress(f"calibrate on {shape.name}", quiet=args.quiet) as progress:
                    if args.algorithm.spec == "improved":
                        fit, outcome = calibrate_on(ws, shape, on_point=progress.on_point,
                                                    should_abort=interrupts.should_abort)
                    else:
                        algorithm = chosen_algorithm(args).build(AlgorithmSetup(geometry=ws.nominal_geometry))
                        fit, outcome = calibrate_geometry_on(ws, shape, algorithm, on_point=progress.on_point,
                                                             should_abort=interrupts.should_abort)
            except (CalibrationError, CompensationError) as error:
                if interrupts.received is None:  # ran, but the reference gave no fit: exit 1
                    return _failed(args, key, shape.name, str(error), ws)
                return _aborted(args, ws, interrupts)
        calibration_id = library.save_calibration(arm_key=key, parameters=fit.parameters(),
                                                  residual_mm=fit.residual_mm)
    summary = {"calibration_id": calibration_id, "arm_key": key, "reference_shape": shape.name,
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
        print_summary(f"calibration {calibration_id} of {key} on {shape.name}", summary)
    return 0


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
