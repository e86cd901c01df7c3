"""The simulated workstation (MuJoCo): arm with drive trains, probe, force table, sensor, clock.

`Workstation.from_profile(...)` is the entry point; `Profile` holds every number of it.
`Workstation` and `DEFAULT_TABLE_ORIGIN_M` load MuJoCo on first use, so reading the profile
names (a command line's ``--profile`` choices) does not.
"""

from typing import TYPE_CHECKING, Any

from forcetrace.sim.profile import PROBE_KINDS, PROFILE_NAMES, Profile

if TYPE_CHECKING:
    from forcetrace.sim.mujoco_workstation import DEFAULT_TABLE_ORIGIN_M, Workstation

__all__ = ["DEFAULT_TABLE_ORIGIN_M", "PROBE_KINDS", "PROFILE_NAMES", "Profile", "Workstation"]

_LAZY = {"Workstation": "forcetrace.sim.mujoco_workstation", "DEFAULT_TABLE_ORIGIN_M": "forcetrace.sim.mujoco_workstation"}


def __getattr__(name: str) -> Any:
    """`Workstation` and `DEFAULT_TABLE_ORIGIN_M`, imported (with MuJoCo) when first asked for."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'forcetrace.sim' has no attribute {name!r}")
