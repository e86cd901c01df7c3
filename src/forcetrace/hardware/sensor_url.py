"""Which force sensor driver a ``--sensor`` value names: one table from URL scheme to driver, the
way pyserial's ``serial_for_url`` picks a handler.

* ``serial:PORT``: the force controller of docs/protocol.md on a serial port (a device path or
  a pyserial URL), `forcetrace.hardware.serial_sensor.SerialForceSensor`;
* ``netft://HOST[:PORT][?...]``: an ATI Net F/T over RDT, `forcetrace.hardware.netft.NetFTSensor`.

A new sensor is one module with a driver class (``from_url(address, *, clock)`` returning an
unopened context manager that yields a `ForceSensor`; optionally ``check_url(address)``, which
raises on a malformed address before anything opens) and one line: an entry in SENSOR_SCHEMES,
or from another package an entry point in the group ``forcetrace.sensors`` named for the scheme,
``myscheme = "mypackage.mysensor:MySensor"``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from dataclasses import dataclass
from typing import Any

from forcetrace.errors import UsageError
from forcetrace.hardware.interfaces import Clock


@dataclass(frozen=True)
class SensorScheme:
    """One scheme's driver.

    Attributes:
        driver: "module:Class" of the driver, imported when the scheme is used.
        whole_url: The driver takes the whole value ("netft://host"), else what follows
            "scheme:" (the PORT of "serial:PORT").
        form: How the value is written, for the error listing the valid ones.
    """

    driver: str
    whole_url: bool
    form: str


SENSOR_SCHEMES: dict[str, SensorScheme] = {
    "serial": SensorScheme("forcetrace.hardware.serial_sensor:SerialForceSensor", whole_url=False,
                           form="serial:PORT (e.g. serial:/dev/ttyUSB0)"),
    "netft": SensorScheme("forcetrace.hardware.netft:NetFTSensor", whole_url=True,
                          form="netft://HOST[:PORT] (an ATI Net F/T, default port 49152)"),
}
"""The sensors forcetrace drives, by the scheme of their ``--sensor`` value."""

ENTRY_POINT_GROUP = "forcetrace.sensors"


def sensor_schemes() -> dict[str, SensorScheme]:
    """SENSOR_SCHEMES and the installed plug-ins' (group ``forcetrace.sensors``; a built-in
    scheme cannot be replaced)."""
    schemes = dict(SENSOR_SCHEMES)
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        schemes.setdefault(entry.name, SensorScheme(entry.value, whole_url=True, form=f"{entry.name}://..."))
    return schemes


def _scheme(spec: str, option: str) -> tuple[SensorScheme, str]:
    """The scheme of `spec` and what its driver takes (the whole value or the part after ':').

    Raises:
        UsageError: no known scheme, or nothing after it.
    """
    name, colon, rest = spec.partition(":")
    schemes = sensor_schemes()
    scheme = schemes.get(name) if colon else None
    address = spec if scheme is not None and scheme.whole_url else rest
    if scheme is None or not address or (scheme.whole_url and not rest.startswith("//")):
        forms = ", ".join(s.form for s in schemes.values())
        raise UsageError(f"{option} {spec!r}: give sim or {forms}")
    return scheme, address


def _driver_class(scheme: SensorScheme) -> Any:
    """The driver class of `scheme`, imported.

    Raises:
        UsageError: its module cannot be imported (e.g. the serial drivers without pyserial).
    """
    module_name, _, attribute = scheme.driver.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as error:
        raise UsageError(f"sensor driver {scheme.driver} not available ({error})") from None


def sensor_address(spec: str, option: str = "--sensor") -> str:
    """What the driver of a ``--sensor`` value takes (the serial PORT, the whole netft URL),
    checked as far as it can be before anything opens.

    Raises:
        UsageError: no known scheme, or an address the driver refuses.
    """
    scheme, address = _scheme(spec, option)
    check = getattr(_driver_class(scheme), "check_url", None)
    if check is not None:
        check(address)
    return address


def sensor_from_url(spec: str, *, clock: Clock | None = None) -> Any:
    """An unopened sensor driver (a context manager yielding a `ForceSensor`) for a ``--sensor``
    value (``serial:PORT``, ``netft://HOST``, a plug-in's scheme).

    Args:
        spec: The --sensor value.
        clock: Stamps the readings.

    Raises:
        UsageError: an unknown scheme or a malformed address, or the driver is not installed.
    """
    scheme, address = _scheme(spec, "--sensor")
    return _driver_class(scheme).from_url(address, clock=clock)
