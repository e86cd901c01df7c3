"""The force table's 6-axis sensor and its controller: 16-bit counts, noise, bias.

Counts: force 1 count = 0.01 ozf (full scale +-327.67 ozf), torque 1 count = 0.01 ozf in
(+-327.67 ozf in), signed 16-bit, clipped at full scale (Profile.force_lsb_n, torque_lsb_nm).
The load is the probe's (and the table's own weight's) force on the table, in the sensor frame
(x along base y, y along base x, z down: ForceSensor.R_base_sensor); `bias` removes what is on
the table when it is called.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.errors import SensorNotInitialised
from forcetrace.hardware.interfaces import ForceReading, ForceSensor
from forcetrace.sim.clock import SimClock
from forcetrace.sim.profile import Profile

_COUNT_MIN, _COUNT_MAX = int(np.iinfo(np.int16).min), int(np.iinfo(np.int16).max)
"""Full scale of a channel [counts] (signed 16-bit)."""


class SimForceSensor(ForceSensor):
    """A ForceSensor over a function that returns the true load on the table.

    Args:
        load: Returns the load on the table, Fx, Fy, Fz [N], Tx, Ty, Tz [N m], shape (6,), in
            the sensor frame (the probe's force on the table plus the table's weight).
        profile: Noise, LSB sizes, bias sample count, read time.
        rng: The sensor's own random generator (noise).
        clock: Workstation time; each read takes profile.sensor_read_s.
    """

    def __init__(self, load: Callable[[], np.ndarray], profile: Profile, rng: np.random.Generator,
                 clock: SimClock) -> None:
        self._load, self._rng, self._clock = load, rng, clock
        self._lsb = np.array([profile.force_lsb_n] * 3 + [profile.torque_lsb_nm] * 3)
        self._sigma = np.array([profile.force_noise_n] * 3 + [profile.torque_noise_nm] * 3)
        self._samples, self._read_s = profile.bias_samples, profile.sensor_read_s
        self._bias_counts = np.zeros(6)
        self._ready = False

    def initialise(self) -> None:
        """Start the force controller ("OP", "FT"); readings are allowed from now on."""
        self._ready = True

    def bias(self) -> None:
        """Average profile.bias_samples raw readings and subtract them from later ones.

        Raises:
            SensorNotInitialised: called before `initialise`.
        """
        self._check_ready()
        self._bias_counts = np.mean([self._raw_counts() for _ in range(self._samples)], axis=0)

    def clear_bias(self) -> None:
        """Forget the bias (the force controller was re-initialised): readings carry the table's
        weight again until the next `bias`."""
        self._bias_counts = np.zeros(6)

    def read(self) -> ForceReading:
        """One sample, bias removed: wrench [N, N m] = counts x LSB in the sensor frame.

        Raises:
            SensorNotInitialised: called before `initialise`.
        """
        self._check_ready()
        counts = np.rint(self._raw_counts() - self._bias_counts)
        np.maximum(counts, _COUNT_MIN, out=counts)  # np.clip's values, without its overhead
        np.minimum(counts, _COUNT_MAX, out=counts)
        counts = counts.astype(np.int16)
        return ForceReading(wrench=counts * self._lsb, counts=counts, t_s=self._clock.now())

    def _raw_counts(self) -> np.ndarray:
        """One noisy reading in counts (float, before bias and rounding); takes read time."""
        self._clock.advance(self._read_s)
        noise = self._rng.normal(0.0, 1.0, 6) * self._sigma
        return (np.asarray(self._load(), dtype=float) + noise) / self._lsb

    def _check_ready(self) -> None:
        if not self._ready:
            raise SensorNotInitialised(
                "the force controller is not initialised: call initialise() (the paper's OP, FT) "
                "before bias() or read()")
