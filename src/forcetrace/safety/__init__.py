"""Safety: the envelope every set point is checked against, the guarded arm that enforces it,
and the force monitor (sensor faults, watchdog limit) the tracer reads through.

    >>> arm = GuardedArm(ws.arm, Envelope.for_probe(ws.probe_radius_m, geometry=ws.nominal_geometry), geometry=ws.nominal_geometry)  # doctest: +SKIP
"""

from forcetrace.safety.envelope import DEFAULT_ENVELOPE, Envelope, check_set_point
from forcetrace.safety.guard import GuardedArm, GuardedWorkstation, check_path, find_guard, guarded
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N, ForceMonitor

__all__ = ["DEFAULT_ENVELOPE", "DEFAULT_WATCHDOG_N", "Envelope", "ForceMonitor", "GuardedArm",
           "GuardedWorkstation", "check_path", "check_set_point", "find_guard", "guarded"]
