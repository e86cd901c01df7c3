#!/usr/bin/env python3
"""Regenerate every picture and video in docs/ with the command line itself.

    PYTHONPATH=src python docs/make_pictures.py [--out docs] [--shape l-notch] [--profile paper]

One trace of the shape under the profile (seed 0) with a close-up video (docs/trace.gif), then
the pictures of that stored trace: the plots of every kind (plot_all, plot_outline, plot_force,
plot_error), the workstation after the trace (workstation.png, overview; workstation_top.png,
the top view) and the workspace with the part on the table (workspace.png). Each file is made by
the `forcetrace` command a user would type, so the pictures in the README are what the commands
draw. Takes a few minutes (the video is rendered in software when there is no GPU).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def forcetrace(*args: str) -> str:
    """Run one forcetrace command (this interpreter, this source tree); returns its stdout."""
    done = subprocess.run([sys.executable, "-m", "forcetrace.cli", *args], capture_output=True,
                          text=True, check=False)
    sys.stderr.write(done.stderr)
    if done.returncode != 0:
        raise SystemExit(f"forcetrace {' '.join(args)} failed with exit code {done.returncode}")
    return done.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    parser.add_argument("--shape", default="l-notch")
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--video-every", default="6")
    args = parser.parse_args(argv)
    out = args.out
    with tempfile.TemporaryDirectory() as scratch:
        db = str(Path(scratch) / "docs.db")
        line = forcetrace("trace", "--shape", args.shape, "--profile", args.profile, "--db", db,
                          "--video", str(out / "trace.gif"), "--video-every", args.video_every,
                          "--json", "--quiet")
        trace_id = str(json.loads(line.splitlines()[-1])["trace_id"])
        for kind in ("all", "outline", "force", "error"):
            forcetrace("plot", trace_id, "--db", db, "--kind", kind, "-o", str(out / f"plot_{kind}.png"))
        forcetrace("render", "--trace", trace_id, "--db", db, "-o", str(out / "workstation.png"))
        forcetrace("render", "--trace", trace_id, "--db", db, "--camera", "top", "--size", "480x360",
                   "-o", str(out / "workstation_top.png"))
    forcetrace("workspace", "--shape", args.shape, "-o", str(out / "workspace.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
