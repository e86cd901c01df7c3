"""The simulated force table's sensor and the workstation clock."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrace.errors import SensorNotInitialised
from forcetrace.shapes import load_shape
from forcetrace.sim import Workstation
from forcetrace.sim.wallpush import find_contact, go_near, point_q

SQUARE = load_shape("square")
GRAVITY = 9.81


@pytest.fixture(scope="module")
def paper():
    with Workstation.from_profile("paper", shape=SQUARE, seed=9) as ws:
        yield ws


def _readings(seed, n=5):
    with Workstation.from_profile("paper", shape=SQUARE, seed=seed) as ws:
        ws.sensor.initialise()
        ws.sensor.bias()
        return np.array([ws.sensor.read().counts for _ in range(n)])


def test_reading_or_biasing_before_initialise_raises():
    with Workstation.from_profile("ideal", shape=SQUARE) as ws:
        with pytest.raises(SensorNotInitialised, match="initialise"):
            ws.sensor.read()
        with pytest.raises(SensorNotInitialised):
            ws.sensor.bias()


def test_unbiased_reading_carries_the_table_weight_down_the_sensor_z(paper):
    paper.sensor.initialise()
    mass = paper.profile.plate_mass_kg + SQUARE.area_m2 * SQUARE.height_m * paper.profile.object_density_kg_m3
    f = np.mean([paper.sensor.read().force for _ in range(16)], axis=0)
    sigma = paper.profile.force_noise_n
    assert f[2] == pytest.approx(mass * GRAVITY, abs=3 * sigma)  # sensor z points down
    assert np.all(np.abs(f[:2]) < 3 * sigma)
    assert (paper.sensor.R_base_sensor @ f)[2] < -5.0  # several newtons, down in the base frame


def test_bias_removes_the_weight_and_leaves_noise_of_the_profiles_size(paper):
    paper.sensor.initialise()
    paper.sensor.bias()
    forces = np.array([paper.sensor.read().force for _ in range(200)])
    sigma = paper.profile.force_noise_n
    assert np.all(np.abs(forces.mean(axis=0)) < 3 * sigma / np.sqrt(16) + 3 * sigma / np.sqrt(200))
    assert np.std(forces, axis=0) == pytest.approx([sigma] * 3, rel=0.2)


def test_ideal_sensor_reads_exactly_zero_after_bias():
    with Workstation.from_profile("ideal", shape=SQUARE) as ws:
        ws.sensor.initialise()
        ws.sensor.bias()
        reading = ws.sensor.read()
        assert reading.counts.dtype == np.int16 and not reading.counts.any()


def test_counts_are_int16_and_the_wrench_is_counts_times_the_lsb(paper):
    paper.sensor.initialise()
    reading = paper.sensor.read()
    assert reading.counts.dtype == np.int16
    lsb = [paper.profile.force_lsb_n] * 3 + [paper.profile.torque_lsb_nm] * 3
    np.testing.assert_allclose(reading.wrench, reading.counts * np.array(lsb))
    assert paper.profile.force_lsb_n == pytest.approx(0.01 * 0.278013851)


def test_same_seed_same_readings_other_seed_other_readings():
    a, b, c = _readings(4), _readings(4), _readings(5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_pushing_into_an_x_wall_reads_a_force_into_the_object_along_base_x():
    with Workstation.from_profile("ideal", shape=SQUARE) as ws:
        ws.sensor.initialise()
        ws.sensor.bias()
        go_near(ws, [0.270, 0.0, 0.02], [-1, 0, 0])
        contact = find_contact(ws, [0.270, 0.0, 0.02], [1, 0, 0])
        ws.arm.move(point_q(ws, contact + [3e-4, 0, 0]))  # about 2.2 N at the ideal 7.3 N/mm
        reading = ws.sensor.read()
        f_base = ws.sensor.R_base_sensor @ reading.force
        assert reading.force[1] > 1.5  # sensor y is base x
        assert f_base[0] > 1.5 and abs(f_base[1]) < 0.3 * f_base[0]


def test_workstation_time_adds_serial_latency_motion_and_read_time():
    with Workstation.from_profile("ideal", shape=SQUARE) as ws:
        p = ws.profile
        t0 = ws.clock.now()
        ws.sensor.initialise()
        ws.sensor.read()
        assert ws.clock.now() - t0 == pytest.approx(p.sensor_read_s)
        t1 = ws.clock.now()
        ws.arm.joints()
        assert ws.clock.now() - t1 == pytest.approx(sum(p.joints_bytes) / p.serial_bytes_per_s)
        t2, physics = ws.clock.now(), ws.data.time
        ws.arm.move(point_q(ws, [0.25, 0.0, 0.09]))
        latency = sum(p.move_bytes) / p.serial_bytes_per_s
        assert ws.clock.now() - t2 == pytest.approx(latency + ws.data.time - physics)
        assert ws.data.time - physics > 0.3  # a long move takes real motion time
