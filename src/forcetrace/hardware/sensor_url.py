"""Which force sensor driver a ``--sensor`` value names: the one place sensors are chosen by URL.

* ``serial:PORT``: the force controller of docs/protocol.md on a serial port (a device path or
  a pyserial URL), `forcetrace.hardware.serial_sensor.SerialForceSensor`;
* ``netft://HOST[:PORT][?...]``: an ATI Net F/T over RDT, `forcetrace.hardware.netft.NetFTSensor`.
"""

from __future__ import annotations

from typing import Any

from forcetrace.errors import UsageError
from forcetrace.hardware.interfaces import Clock

NETFT_SCHEME = "netft://"


def sensor_address(spec: str, option: str = "--sensor") -> str:
    """What `sensor_from_url` takes for a ``--sensor`` value: the serial PORT or the netft URL.

    Raises:
        UsageError: neither ``serial:PORT`` nor a valid ``netft://`` URL.
    """
    if spec.startswith(NETFT_SCHEME):
        from forcetrace.hardware.netft import parse_url

        parse_url(spec)
        return spec
    kind, _, port = spec.partition(":")
    if kind != "serial" or not port:
        raise UsageError(f"{option} {spec!r}: give sim, serial:PORT (e.g. serial:/dev/ttyUSB0) or "
                         "netft://HOST[:PORT] (an ATI Net F/T, default port 49152)")
    return port


def sensor_from_url(address: str, *, clock: Clock | None = None) -> Any:
    """An unopened sensor driver (a context manager yielding a `ForceSensor`) for `address`.

    Args:
        address: A ``netft://`` URL, else a serial port (device path or pyserial URL).
        clock: Stamps the readings.

    Raises:
        UsageError: a malformed netft URL, or the serial drivers are not installed.
    """
    if address.startswith(NETFT_SCHEME):
        from forcetrace.hardware.netft import NetFTSensor

        return NetFTSensor.from_url(address, clock=clock)
    try:
        from forcetrace.hardware.serial_sensor import SerialForceSensor
    except ImportError as error:
        raise UsageError(f"serial drivers not available ({error})") from None
    return SerialForceSensor.from_url(address, clock=clock)
