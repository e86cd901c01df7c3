"""A workstation made of devices: the robot controller on a serial port and a force sensor named
by its URL (the serial force controller, an ATI Net F/T, `forcetrace.hardware.sensor_url`).

It offers what the shell uses of the MuJoCo workstation (``arm``, ``sensor``, ``clock``,
``table_origin_m``, ``probe_radius_m``, ``nominal_geometry``), so the shell drives either the
same way. Where the force table and the probe are cannot be read from the devices; they are
the simulated workstation's, which the emulator fronts.
"""

from __future__ import annotations

from contextlib import ExitStack

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.errors import UsageError
from forcetrace.hardware.interfaces import Arm, Clock, ForceSensor


def serial_port(spec: str, option: str) -> str:
    """The PORT of "serial:PORT" (a device path or a pyserial URL).

    Raises:
        UsageError: not of that form.
    """
    kind, _, port = spec.partition(":")
    if kind != "serial" or not port:
        raise UsageError(f"{option} {spec!r}: give sim or serial:PORT (e.g. serial:/dev/ttyUSB0)")
    return port


class HardwareWorkstation:
    """A robot controller over a serial port and a force sensor; a context manager that opens both.

    Args:
        arm_port: Robot controller's port (device path or pyserial URL).
        sensor_url: The --sensor value: ``serial:PORT`` (the force controller), ``netft://HOST``
            (an ATI Net F/T) or a plug-in's scheme (`forcetrace.hardware.sensor_url`).
        table_origin_m: Force-table origin in the base frame, shape (2,), in [m].
        probe_radius_m: Probe tip radius [m].
        geometry: Nominal geometry (maps angles to controller units).
    """

    def __init__(self, arm_port: str, sensor_url: str, *, table_origin_m, probe_radius_m: float,
                 geometry: ArmGeometry) -> None:
        from forcetrace.hardware.sensor_url import sensor_address

        self.arm_port, self.sensor_url = arm_port, sensor_url
        self.sensor_port = sensor_address(sensor_url)  # what the driver opens, for the messages
        self.table_origin_m = np.asarray(table_origin_m, dtype=float)
        self.probe_radius_m = float(probe_radius_m)
        self.nominal_geometry = geometry
        self.scene: None = None  # no MuJoCo scene: real (or emulated) devices
        self._stack: ExitStack | None = None
        self._devices: tuple[Arm, ForceSensor, Clock] | None = None

    @property
    def arm(self) -> Arm:
        """The robot controller's driver (once open)."""
        return self._open_devices()[0]

    @property
    def sensor(self) -> ForceSensor:
        """The force controller's driver (once open)."""
        return self._open_devices()[1]

    @property
    def clock(self) -> Clock:
        """The emulator's workstation clock if the controller has one, else wall-clock time."""
        return self._open_devices()[2]

    def _open_devices(self) -> tuple[Arm, ForceSensor, Clock]:
        if self._devices is None:
            raise UsageError("the hardware workstation is not open: use it in a `with` block")
        return self._devices

    def __enter__(self) -> HardwareWorkstation:
        """Open both ports.

        Raises:
            UsageError: a port cannot be opened (the message names it), or no serial drivers.
        """
        import serial

        try:
            self._open()
        except serial.SerialException as error:
            raise UsageError(f"cannot open the serial port ({error}): check the port names "
                             f"--robot {self.arm_port} and --sensor {self.sensor_port}") from None
        return self

    def _open(self) -> None:
        from forcetrace.hardware.sensor_url import sensor_from_url

        arm_class = _drivers()
        with ExitStack() as stack:
            arm = stack.enter_context(arm_class.from_url(self.arm_port, geometry=self.nominal_geometry))
            clock = _clock(arm)
            sensor = stack.enter_context(sensor_from_url(self.sensor_url, clock=clock))
            self._devices = (arm, sensor, clock)
            try:
                self._hello()
            except BaseException:
                self._devices = None  # the stack closes both ports
                raise
            self._stack = stack.pop_all()

    def _hello(self) -> None:
        """Both controllers answer as what they are, before a trace is begun or anything moves;
        a swapped pair is named as such.

        Raises:
            UsageError: naming the port, what answered, and what to check.
        """
        from forcetrace.errors import ForcetraceError

        try:
            self.arm.hello()  # type: ignore[attr-defined]
        except ForcetraceError as error:
            if "unknown command" in str(error):
                raise UsageError(f"--robot {self.arm_port} answers like the force controller "
                                 f"({error}); --robot and --sensor look swapped: give --robot "
                                 f"serial:{self.sensor_port} --sensor serial:{self.arm_port}") from None
            raise UsageError(f"no robot controller on {self.arm_port}: {error}; check its power, the "
                             "cable, the baud rate and that --robot names its port") from None
        hello = getattr(self.sensor, "hello", None)
        if hello is None:
            return
        try:
            hello()
        except ForcetraceError as error:
            if "unknown command" in str(error) or "did not answer OP" in str(error):
                raise UsageError(f"no force controller on {self.sensor_port} ({error}); if it is the "
                                 f"robot controller's port, --robot and --sensor are swapped: give "
                                 f"--sensor serial:{self.arm_port}") from None
            raise UsageError(f"no force controller on {self.sensor_port}: {error}") from None

    def __exit__(self, *exc_info: object) -> None:
        if self._stack is not None:
            self._stack.close()
            self._stack = None
        self._devices = None


def _clock(arm):
    """The emulator's workstation clock (TM) if the controller has one, else wall-clock time."""
    from forcetrace.errors import ProtocolError, SerialTimeout
    from forcetrace.hardware.serial_sensor import WallClock

    try:
        arm.workstation_time()
    except (ProtocolError, SerialTimeout):
        return WallClock()
    return arm.clock()


def _drivers():
    """SerialArm, or a one-line UsageError if the serial drivers are not installed."""
    try:
        from forcetrace.hardware.serial_arm import SerialArm
    except ImportError as error:
        raise UsageError(f"serial drivers not available ({error})") from None
    return SerialArm
