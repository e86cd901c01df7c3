"""What a sweep runs: one `RunSpec` per shape x placement x seed x algorithm.

A run is a pure function of its spec: the same spec gives the same row on any worker, and the
same row as `forcetrace trace` with the same arguments (`RunSpec.trace_args`). Specs carry only
plain text and numbers, so they travel to any Dask worker; the shape itself is loaded, placed
and checked, and each --algorithm spec resolved and built, on the client (`SweepPlan.build`)
before anything runs, so a bad shape, placement or algorithm is a one-line error (exit 2) and
not a sweep of error rows. A worker resolves the spec's text again (a PATH.py plug-in must be
readable there at that path).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.arms import ArmDescription, default_arm
from forcetrace.errors import ForcetraceError, UsageError

RANDOM_SHIFT_M = 0.02
"""--random-place draws DX, DY uniformly in +-this [m] (table frame)."""

RANDOM_PLACE_TRIES = 200
"""Draws per random placement before giving up on a shape that fits almost nowhere."""

MAX_RUNS = 100_000
"""Most runs one sweep may plan (shapes x placements x seeds x algorithms), checked before any
placement is drawn or any run is made: at a few seconds a run, a day of a 16-core cluster."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: everything that decides its result.

    Attributes:
        shape: Shape name or file, as given to --shape.
        place: Placement "DX,DY,DEG" [m, m, deg], exact decimal text (as --place takes it).
        seed: Which simulated arm (parametric errors and noise).
        profile: Workstation profile name.
        algorithm: The --algorithm spec: a registered name, PATH.py:FACTORY or MODULE:FACTORY
            (`forcetrace.algorithms`), as given.
        reference: Calibration shape, for an algorithm that uses the arm's calibration
            (`forcetrace.algorithms.uses_calibration`); None for one that does not.
        faults: Fault kinds injected, comma-separated ("" for none).
        arm_toml: The arm's description as its TOML file (`forcetrace.arms`), carried to the
            workers; "" for the default arm.
    """

    shape: str
    place: str
    seed: int
    profile: str
    algorithm: str
    reference: str | None = None
    faults: str = ""
    arm_toml: str = ""

    @property
    def key(self) -> str:
        """A stable, unique name of this run (also its Dask task key and its row's ``run``); the
        default arm's runs keep the names they had before arms were data (``--resume``)."""
        values = asdict(self)
        if not values["arm_toml"]:
            del values["arm_toml"]
        text = "|".join(str(v) for v in values.values())
        digest = hashlib.sha256(text.encode()).hexdigest()[:12]
        return f"run-{self.shape}-{self.seed}-{self.algorithm}-{digest}"

    @property
    def arm(self) -> tuple[str, int, str | None, str]:
        """(profile, seed, reference, arm_toml): the calibration this run needs (shared by an
        arm's runs)."""
        return (self.profile, self.seed, self.reference, self.arm_toml)

    @property
    def arm_description(self) -> ArmDescription:
        """The arm of this run (`arm_toml`, or the default arm)."""
        return described_arm(self.arm_toml)

    def trace_args(self) -> list[str]:
        """The `forcetrace trace` arguments of the same run (before --db and --json); another arm
        than the default is ``--arm NAME.toml``, a file holding `arm_toml`."""
        args = ["trace", "--shape", self.shape, "--place", self.place, "--profile", self.profile,
                "--seed", str(self.seed), "--algorithm", self.algorithm]
        args += ["--arm", f"{self.arm_description.name}.toml"] if self.arm_toml else []  # arm_toml saved
        return args + (["--faults", self.faults] if self.faults else [])


@dataclass
class SweepPlan:
    """The runs of a sweep, in submission order, and the arms that need a calibration."""

    runs: list[RunSpec] = field(default_factory=list)

    @classmethod
    def build(cls, *, shapes: Sequence[str], seeds: Iterable[int], profile: str,
              algorithms: Sequence[str], places: Sequence[str] = ("0,0,0",),
              random_places: int = 0, place_seed: int = 0, reference: str = "square",
              faults: Sequence[str] = (), arm: ArmDescription) -> SweepPlan:
        """Every combination, shapes outermost, algorithms innermost.

        Args:
            shapes: --shape values (names or files).
            seeds: Arms.
            profile: Workstation profile.
            algorithms: --algorithm specs (names or plug-ins).
            places: --place values ("DX,DY,DEG"); ignored with random_places.
            random_places: --random-place N: N random placements per shape instead.
            place_seed: Seed of the random placements.
            reference: Calibration shape of the algorithms that use a calibration.
            faults: Fault kinds to inject.
            arm: The arm every run uses (`forcetrace.arms`).

        Raises:
            ShapeError / UsageError: more than MAX_RUNS runs, an unknown shape or reference, a
                placement off the table or out of reach, an algorithm spec that does not
                resolve or whose factory fails.
        """
        seeds = seeds if isinstance(seeds, range) else list(seeds)
        planned = (len(dict.fromkeys(shapes)) * (random_places or len(dict.fromkeys(places)))
                   * len(seeds) * len(dict.fromkeys(algorithms)))
        if planned > MAX_RUNS:
            raise UsageError(f"the sweep would make {planned} runs (shapes x placements x seeds x "
                             f"algorithms); valid: at most {MAX_RUNS}: split it into sweeps")
        check_reference(reference, profile=profile, geometry=arm.geometry)
        calibrated = calibrated_algorithms(algorithms, geometry=arm.geometry)
        arm_toml = "" if arm == default_arm() else arm.to_toml()
        fault_text = ",".join(faults)
        runs = []
        for shape in dict.fromkeys(shapes):
            shape_places = (random_placements(shape, random_places, seed=place_seed, profile=profile,
                                              geometry=arm.geometry)
                            if random_places else [check_place(shape, p, profile=profile, geometry=arm.geometry)
                                                   for p in places])
            for place in dict.fromkeys(shape_places):
                for seed in seeds:
                    for algorithm, uses in calibrated.items():
                        runs.append(RunSpec(shape=shape, place=place, seed=seed, profile=profile,
                                            algorithm=algorithm, reference=reference if uses else None,
                                            faults=fault_text, arm_toml=arm_toml))
        return cls(runs)


def check_reference(reference: str, *, profile: str, geometry: ArmGeometry) -> None:
    """Refuse an unknown calibration artefact before anything runs (not run by run).

    Raises:
        ShapeError / UsageError: the reference does not load (as --reference).
    """
    from forcetrace.errors import ShapeError
    from forcetrace.shapes import NO_PLACEMENT
    from forcetrace.sim.part import load_placed_shape

    try:
        load_placed_shape(reference, NO_PLACEMENT, profile=profile, geometry=geometry)
    except ShapeError as error:
        raise UsageError(f"--reference {reference!r}: {error}") from None


def absolute_plugin(spec: str) -> str:
    """An --algorithm spec with a PATH.py plug-in's path made absolute (so a worker started in
    another directory finds the same file); other specs as they are."""
    from forcetrace.algorithms import ALGORITHMS

    where, colon, name = spec.rpartition(":")
    if spec in ALGORITHMS or not colon or not where.endswith(".py"):
        return spec
    return f"{Path(where).resolve()}:{name}"


def files_of(plan: SweepPlan) -> dict[str, str]:
    """The files the workers must read, {path as the runs give it: the option that names it}:
    shape and reference files and PATH.py plug-ins."""
    files: dict[str, str] = {}
    for spec in plan.runs:
        for option, path in (("--shape", spec.shape), ("--reference", spec.reference or "")):
            if Path(path).is_file():
                files.setdefault(path, option)
        where, colon, _ = spec.algorithm.rpartition(":")
        if colon and where.endswith(".py"):
            files.setdefault(where, "--algorithm")
    return files


def calibrated_algorithms(specs: Sequence[str], *, geometry: ArmGeometry) -> dict[str, bool]:
    """Each --algorithm spec once, in order, and whether its algorithm uses the arm's
    calibration, decided as `forcetrace trace` would use one (`forcetrace.algorithms`).

    Raises:
        UsageError: a spec that does not resolve, or whose factory fails or returns no algorithm.
    """
    from forcetrace.algorithms import resolve, uses_calibration

    return {spec: uses_calibration(resolve(spec), geometry=geometry) for spec in dict.fromkeys(specs)}


def described_arm(arm_toml: str) -> ArmDescription:
    """The arm of a RunSpec's `arm_toml` ("" for the default arm)."""
    return ArmDescription.from_toml(arm_toml) if arm_toml else default_arm()


def parse_seeds(text: str) -> range:
    """--seeds "A-B" (inclusive) or "N" as a range of arm seeds.

    Raises:
        UsageError: not "A-B" or "N" with whole numbers 0 <= A <= B.
    """
    parts = text.strip().split("-")
    try:
        low, high = (int(parts[0]), int(parts[-1])) if len(parts) in (1, 2) else (-1, -1)
    except ValueError:
        low = high = -1
    if not 0 <= low <= high < 2**63:
        raise UsageError(f"--seeds {text!r}: give A-B (whole numbers, 0 <= A <= B) or one seed N")
    return range(low, high + 1)


def place_text(dx_m: float, dy_m: float, angle_deg: float) -> str:
    """The --place text of a placement that parses back to exactly these floats."""
    return ",".join(repr(float(v)) for v in (dx_m, dy_m, angle_deg))


def check_place(shape: str, place: str, *, profile: str, geometry: ArmGeometry) -> str:
    """The placement text, exact, after checking the shape loads there on the table and in reach.

    Raises:
        ShapeError / UsageError: the shape is unknown, or off the table or out of reach there.
    """
    from forcetrace.shapes import parse_placement
    from forcetrace.sim.part import load_placed_shape

    placement = parse_placement(place)
    load_placed_shape(shape, placement, profile=profile, geometry=geometry)
    return place_text(placement.dx_m, placement.dy_m, placement.angle_deg)


def random_placements(shape: str, count: int, *, seed: int, profile: str,
                      geometry: ArmGeometry) -> list[str]:
    """`count` random placements of `shape` that lie on the table and within reach.

    DX, DY uniform in +-RANDOM_SHIFT_M (rounded to 0.1 mm), DEG uniform in [0, 360) (rounded to
    0.1 deg), from a generator seeded with (seed, crc of the shape's name): the same arguments
    give the same placements, and each is exact as --place text.

    Raises:
        UsageError: the shape fits too rarely (RANDOM_PLACE_TRIES draws without success).
    """
    rng = np.random.default_rng([seed, int(hashlib.sha256(shape.encode()).hexdigest()[:8], 16)])
    found: list[str] = []
    for _ in range(count * RANDOM_PLACE_TRIES):
        if len(found) == count:
            break
        dx, dy = (round(float(v), 4) for v in rng.uniform(-RANDOM_SHIFT_M, RANDOM_SHIFT_M, 2))
        deg = round(float(rng.uniform(0.0, 360.0)), 1)
        try:
            found.append(check_place(shape, place_text(dx, dy, deg), profile=profile, geometry=geometry))
        except ForcetraceError:
            continue
    if len(found) < count:
        raise UsageError(f"--random-place: {shape} fits on the table in reach too rarely "
                         f"(found {len(found)} of {count} placements)")
    return found
