"""The simulated workstation (MuJoCo): arm with drive trains, probe, force table, sensor, clock.

`Workstation.from_profile(...)` is the entry point; `Profile` holds every number of it.
"""

from forcetrace.sim.profile import PROBE_KINDS, PROFILE_NAMES, Profile
from forcetrace.sim.workstation import DEFAULT_TABLE_ORIGIN_M, Workstation

__all__ = ["DEFAULT_TABLE_ORIGIN_M", "PROBE_KINDS", "PROFILE_NAMES", "Profile", "Workstation"]
