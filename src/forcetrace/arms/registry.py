"""The arms forcetrace knows: one TOML file per arm shipped in this package, and the default one.

``--arm NAME`` names a shipped arm (`arm_names`), ``--arm FILE.toml`` reads a user's file
(`load_arm`). The default arm is `DEFAULT_ARM_NAME`, the one place the default is kept.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

from forcetrace.arms.description import ArmDescription
from forcetrace.errors import ArmError

DEFAULT_ARM_NAME = "nnk"
"""The arm every command uses without ``--arm``: the paper's Naka-Nihon table-top arm."""


def arm_names() -> list[str]:
    """The names of the shipped arms, sorted (each is ``forcetrace/arms/NAME.toml``)."""
    folder = resources.files("forcetrace.arms")
    return sorted(entry.name.removesuffix(".toml") for entry in folder.iterdir()
                  if entry.name.endswith(".toml"))


@functools.lru_cache(maxsize=None)
def named_arm(name: str) -> ArmDescription:
    """The shipped arm called `name`.

    Raises:
        ArmError: no such arm (naming the valid ones), or its file is not a valid description
            (a defect of the package, named as such).
    """
    if name not in arm_names():
        raise ArmError(f"no arm named {name!r}: valid: {', '.join(arm_names())} or a .toml file")
    text = resources.files("forcetrace.arms").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    arm = _described(text, f"the shipped arm file {name}.toml")
    if arm.name != name:
        raise ArmError(f"the shipped arm file {name}.toml is named {arm.name!r}: valid: name = {name!r}")
    return arm


def default_arm() -> ArmDescription:
    """The default arm (`DEFAULT_ARM_NAME`)."""
    return named_arm(DEFAULT_ARM_NAME)


def load_arm(spec: str) -> ArmDescription:
    """The arm ``--arm`` names: a shipped arm's name, or a path to an arm file (ending in .toml).

    Raises:
        ArmError: an unknown name, a file that cannot be read, or a bad description (one line:
            the file, the key and what is valid).
    """
    if not spec.lower().endswith(".toml"):
        return named_arm(spec)
    path = Path(spec)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
        raise ArmError(f"{spec}: cannot read the arm file ({reason})") from None
    return _described(text, spec)


def _described(text: str, where: str) -> ArmDescription:
    """The description in `text`, its errors prefixed with `where` (the file)."""
    try:
        return ArmDescription.from_toml(text)
    except ArmError as error:
        raise ArmError(f"{where}: {error}") from None
