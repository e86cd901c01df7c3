#!/usr/bin/env python3
"""Set up forcetrace from nothing and run its main job or its tests.

Needs only python3 (>= 3.11): creates ``.venv`` beside this file, installs the package
with its test, sweep and docs extras into it (once, and again when pyproject.toml changes), then runs

    python3 dev.py demo   # a TRACE on the simulated workstation, writes out/trace.png
    python3 dev.py test   # the whole test suite
    python3 dev.py typecheck   # mypy over src/forcetrace (configured in pyproject.toml)
    python3 dev.py docs   # the documentation site: mkdocs build --strict into out/site
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if sys.platform == "win32" else "bin")
STAMP = VENV / "forcetrace-installed"


def _pyproject_digest() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def ensure_venv() -> None:
    """Create .venv and install forcetrace[test,sweep,docs] into it unless already current."""
    if STAMP.exists() and STAMP.read_text() == _pyproject_digest():
        return
    if not (BIN / "python").exists():
        print(f"dev.py: creating {VENV}", flush=True)
        venv.create(VENV, with_pip=True)
    pip = [str(BIN / "python"), "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(pip + ["install", "--upgrade", "pip"], check=True)
    print("dev.py: installing forcetrace[test,sweep,docs] (first run takes a minute)", flush=True)
    subprocess.run(pip + ["install", "-e", f"{ROOT}[test,sweep,docs]"], check=True)
    STAMP.write_text(_pyproject_digest())


def run(argv: list[str]) -> int:
    """Dispatch ``demo``, ``test``, ``typecheck`` or ``docs``; extra arguments go to the command."""
    if not argv or argv[0] not in ("demo", "test", "typecheck", "docs"):
        print("usage: python3 dev.py demo|test|typecheck|docs [args...]", file=sys.stderr)
        return 2
    ensure_venv()
    (ROOT / "out").mkdir(exist_ok=True)
    if argv[0] == "demo":
        cmd = [str(BIN / "forcetrace"), "trace", "--shape", "l-notch", "--profile", "paper",
               "--db", str(ROOT / "out" / "forcetrace.db"), "--plot", str(ROOT / "out" / "trace.png")]
    elif argv[0] == "typecheck":
        cmd = [str(BIN / "python"), "-m", "mypy"]
    elif argv[0] == "docs":
        cmd = [str(BIN / "python"), "-m", "mkdocs", "build", "--strict", "--config-file",
               str(ROOT / "mkdocs.yml")]
    else:
        cmd = [str(BIN / "python"), "-m", "pytest", "-n", "2", "-q", str(ROOT / "tests")]
    return subprocess.run(cmd + argv[1:], cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
