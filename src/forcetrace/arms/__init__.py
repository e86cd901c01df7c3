"""Arms as data: a checked TOML description per arm, the registry of shipped arms, the default.

    >>> from forcetrace.arms import load_arm
    >>> arm = load_arm("nnk")             # or load_arm("my_arm.toml")
    >>> arm.geometry                      # what the kinematics, envelope and simulator use
    >>> arm.key                           # "nnk@<digest>": its name in the part library

Adding an arm: docs/arms.md.
"""

from forcetrace.arms.description import KEYS, ArmDescription
from forcetrace.arms.registry import DEFAULT_ARM_NAME, arm_names, default_arm, load_arm, named_arm

__all__ = ["DEFAULT_ARM_NAME", "KEYS", "ArmDescription", "arm_names", "default_arm", "load_arm",
           "named_arm"]
