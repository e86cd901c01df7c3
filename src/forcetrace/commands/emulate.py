"""`forcetrace emulate --shape S [--place DX,DY,DEG] [--profile P] [--seed N] [--json]`: the simulated workstation
behind two pseudo-terminals, one per device, speaking the protocols of docs/protocol.md.

Serves until SIGTERM or SIGINT, then exits 0. With ``--json`` the first stdout line is
``{"arm_port": "/dev/pts/N", "sensor_port": "/dev/pts/M"}``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import threading

from forcetrace.commands.common import add_place_option, add_profile_options, load_placed_shape


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `emulate` subcommand."""
    parser = subparsers.add_parser(
        "emulate", help="serve the simulated robot and force controllers on two pseudo-terminals")
    parser.add_argument("--shape", required=True, help="object on the force table: a library name or a .json/.svg file")
    add_place_option(parser)
    add_profile_options(parser)
    parser.add_argument("--json", action="store_true", help='print {"arm_port": ..., "sensor_port": ...} first')
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Open the workstation, serve it on two ptys until a signal arrives."""
    from forcetrace.sim.emulator import ArmControllerServer, ForceControllerServer, PseudoTerminal
    from forcetrace.sim.workstation import Workstation

    shape = load_placed_shape(args.shape, args.place, profile=args.profile)
    stop = threading.Event()
    workstation = Workstation.from_profile(args.profile, shape=shape, seed=args.seed)
    with _stopping_on_signals(stop), workstation as ws, PseudoTerminal() as arm_pty, PseudoTerminal() as sensor_pty:
        device_lock = threading.Lock()  # one MuJoCo model: never stepped from two threads
        arm = ArmControllerServer(ws.arm, ws.nominal_geometry, clock=ws.clock, device_lock=device_lock)
        sensor = ForceControllerServer(ws.sensor, device_lock=device_lock)
        with arm.serving(arm_pty.master_fd), sensor.serving(sensor_pty.master_fd):
            _announce(arm_pty.port, sensor_pty.port, as_json=args.json)
            while not stop.wait(0.2):
                pass
    return 0


def _announce(arm_port: str, sensor_port: str, *, as_json: bool) -> None:
    if as_json:
        print(json.dumps({"arm_port": arm_port, "sensor_port": sensor_port}), flush=True)
    else:
        print(f"robot controller on {arm_port}\nforce controller on {sensor_port}\n"
              "serving until SIGTERM or Ctrl-C", flush=True)


@contextlib.contextmanager
def _stopping_on_signals(stop: threading.Event):
    """Inside the block SIGTERM and SIGINT set `stop` instead of ending the process."""
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
