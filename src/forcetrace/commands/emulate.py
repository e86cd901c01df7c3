"""`forcetrace emulate --shape S [--place DX,DY,DEG] [--profile P] [--seed N]
[--sensor-protocol serial|netft] [--netft-port PORT] [--lock-mode silent|report] [--json]`: the
simulated workstation behind the protocols of docs/protocol.md.

The robot controller is always on a pseudo-terminal. The force table's sensor is the serial force
controller on a second pseudo-terminal (``--sensor-protocol serial``, the default) or an ATI Net
F/T (``netft``): RDT on a free UDP port of 127.0.0.1 (or ``--netft-port``, e.g. 49152, the real
sensor's) and netftapi2.xml over HTTP on the same port number over TCP when it is free.

Serves until SIGTERM or SIGINT, then exits 0. With ``--json`` the first stdout line is
``{"arm_port": "/dev/pts/N", "sensor_port": "/dev/pts/M"}`` (serial) or
``{"arm_port": "/dev/pts/N", "sensor_url": "netft://127.0.0.1:PORT", "http_url":
"http://127.0.0.1:PORT"}`` (netft).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator

from forcetrace.commands.common import add_arm_option, add_place_option, add_profile_options
from forcetrace.hardware.interfaces import ForceSensor
from forcetrace.sim.part import load_placed_shape
from forcetrace.strictjson import dumps


def _port_number(text: str) -> int:
    from forcetrace.inputs.numeric import Range, number_option

    return int(number_option(Range(1, 65535, unit="(a TCP port)", integer=True))(text))


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `emulate` subcommand."""
    parser = subparsers.add_parser(
        "emulate", help="serve the simulated robot controller and force sensor (serial or Net F/T)")
    parser.add_argument("--shape", required=True, help="object on the force table: a library name or a .json/.svg file")
    add_place_option(parser)
    add_profile_options(parser)
    add_arm_option(parser)
    parser.add_argument("--sensor-protocol", choices=("serial", "netft"), default="serial",
                        help="the force sensor: the serial force controller (default) or an ATI Net F/T "
                        "(RDT over UDP)")
    parser.add_argument("--netft-port", type=_port_number, default=None, metavar="PORT",
                        help="UDP port of the Net F/T's RDT (default: a free one; 49152 is the real sensor's)")
    parser.add_argument("--lock-mode", choices=("silent", "report"), default="silent",
                        help="a jammed controller answers nothing but RS and TM (silent, the paper's, "
                        "default) or S LOCKED / E 5 (report)")
    parser.add_argument("--json", action="store_true", help="print the ports (and URLs) as one JSON line first")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Open the workstation, serve it until a signal arrives."""
    from forcetrace.errors import UsageError
    from forcetrace.sim.emulator import ArmControllerServer, PseudoTerminal
    from forcetrace.sim.mujoco_workstation import Workstation

    if args.netft_port is not None and args.sensor_protocol != "netft":
        raise UsageError("--netft-port needs --sensor-protocol netft")
    shape = load_placed_shape(args.shape, args.place, profile=args.profile, geometry=args.arm.geometry)
    stop = threading.Event()
    workstation = Workstation.from_profile(args.profile, shape=shape, seed=args.seed, arm=args.arm)
    with _stopping_on_signals(stop), workstation as ws, PseudoTerminal() as arm_pty, contextlib.ExitStack() as stack:
        if ws.arm is None or ws.sensor is None or arm_pty.port is None:
            raise RuntimeError("the workstation or the pseudo-terminal did not open")
        device_lock = threading.Lock()  # one MuJoCo model: never stepped from two threads
        arm = ArmControllerServer(ws.arm, ws.nominal_geometry, clock=ws.clock, lock_mode=args.lock_mode,
                                  device_lock=device_lock)
        stack.enter_context(arm.serving(arm_pty.master_fd))
        sensor = stack.enter_context(_sensor_server(args, ws.sensor, device_lock))
        _announce({"arm_port": arm_pty.port, **sensor}, as_json=args.json)
        while not stop.wait(0.2):
            pass
    return 0


@contextlib.contextmanager
def _sensor_server(args: argparse.Namespace, sensor: ForceSensor,
                   device_lock: threading.Lock) -> Iterator[dict[str, str]]:
    """Serve the sensor as --sensor-protocol says; yield what the announcement lists for it."""
    if args.sensor_protocol == "netft":
        from forcetrace.sim.netft_server import NetFTServer

        with NetFTServer(sensor, device_lock=device_lock).serving(rdt_port=args.netft_port or 0) as server:
            yield {"sensor_url": server.sensor_url, "http_url": server.http_url}
        return
    from forcetrace.sim.emulator import ForceControllerServer, PseudoTerminal

    with PseudoTerminal() as sensor_pty, \
            ForceControllerServer(sensor, device_lock=device_lock).serving(sensor_pty.master_fd):
        yield {"sensor_port": str(sensor_pty.port)}


def _announce(addresses: dict[str, str], *, as_json: bool) -> None:
    if as_json:
        print(dumps(addresses), flush=True)
        return
    names = {"arm_port": "robot controller on", "sensor_port": "force controller on",
             "sensor_url": "Net F/T (RDT over UDP) at", "http_url": "its netftapi2.xml at"}
    lines = [f"{names[key]} {value}" + ("/netftapi2.xml" if key == "http_url" else "")
             for key, value in addresses.items()]
    print("\n".join(lines) + "\nserving until SIGTERM or Ctrl-C", flush=True)


@contextlib.contextmanager
def _stopping_on_signals(stop: threading.Event):
    """Inside the block SIGTERM and SIGINT set `stop` instead of ending the process."""
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
