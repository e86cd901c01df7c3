"""Sensors by URL scheme: one table from scheme to driver; a new sensor is one module and one line."""

import sys

import pytest

from forcetrace.errors import UsageError
from forcetrace.hardware import sensor_url
from forcetrace.hardware.sensor_url import SENSOR_SCHEMES, SensorScheme, sensor_address, sensor_from_url


def test_the_documented_forms_go_to_their_drivers():
    assert sensor_address("serial:/dev/ttyUSB1") == "/dev/ttyUSB1"
    assert sensor_address("serial:loop://") == "loop://"
    assert sensor_address("netft://192.168.1.1:49152") == "netft://192.168.1.1:49152"
    assert type(sensor_from_url("netft://192.168.1.1")).__name__ == "NetFTSensor"
    assert type(sensor_from_url("serial:loop://")).__name__ == "SerialForceSensor"


@pytest.mark.parametrize("bad", ["", "serial:", "netft:", "netft:host", "usb:/dev/x", "/dev/ttyUSB0", "sim:x"])
def test_an_unknown_or_empty_sensor_value_lists_every_valid_form(bad):
    with pytest.raises(UsageError) as raised:
        sensor_address(bad)
    for scheme in SENSOR_SCHEMES.values():
        assert scheme.form in str(raised.value)


def test_a_new_sensor_is_one_module_and_one_line(tmp_path, monkeypatch):
    (tmp_path / "my_sensor.py").write_text(
        "class MySensor:\n"
        "    @classmethod\n"
        "    def from_url(cls, address, *, clock=None):\n"
        "        sensor = cls(); sensor.address = address; return sensor\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(SENSOR_SCHEMES, "mine", SensorScheme("my_sensor:MySensor", whole_url=True, form="mine://X"))
    assert sensor_from_url("mine://bench-3").address == "mine://bench-3"
    with pytest.raises(UsageError, match="mine://X"):
        sensor_address("other://x")
    sys.modules.pop("my_sensor", None)


def test_a_driver_that_cannot_be_imported_is_one_line(monkeypatch):
    monkeypatch.setitem(SENSOR_SCHEMES, "gone", SensorScheme("no_such_module_xyz:Driver", whole_url=True, form="gone://X"))
    with pytest.raises(UsageError, match="sensor driver no_such_module_xyz:Driver not available"):
        sensor_url.sensor_from_url("gone://x")
