"""Tracing algorithms by name, and user algorithms as plug-ins.

``--algorithm SPEC`` (trace, calibrate, the shell, the benchmarks) takes:

    NAME              a registered algorithm: `ALGORITHMS` ("paper", "improved"), or one an
                      installed package registers in the entry-point group
                      ``forcetrace.algorithms`` (``name = "package.module:factory"``);
    PATH.py:FACTORY   a factory in a Python file (e.g. examples/custom_step.py:make_algorithm);
    MODULE:FACTORY    a factory in an importable module;

each optionally followed by ``?KEY=VALUE&KEY=VALUE`` (e.g. ``PATH.py:make?growth=1.5``): the
plug-in's own parameters, given to the factory as `AlgorithmSetup.params` (strings).

A factory takes an `AlgorithmSetup` (nominal geometry, the loop's config, the arm's stored
calibration or None) and returns a fresh `Algorithm` (`forcetrace.tracing.strategies`) for one
trace. Plug-ins run in the same loop as the built-in algorithms, so the safety envelope, the
force watchdog and the recording cannot be switched off by one. A file that is not there, an
import that fails, a missing factory, one that returns something else or an algorithm whose
config is not valid (a zero step, a NaN) is a one-line `UsageError` (exit 2), raised before
anything moves. Every plug-in (anything but the built-in names) runs behind the boundary of
`forcetrace.plugin` (time and memory per call, Ctrl-C, checked return values): one that
misbehaves during the trace ends it parked, exit 1 (`PluginFailed`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol

from forcetrace.arm.kinematics import ArmGeometry
from forcetrace.errors import ForcetraceError, UsageError
from forcetrace.plugin.watch import PluginLimits, PluginWatch
from forcetrace.tracing.config import PAPER_CONFIG, TraceConfig
from forcetrace.tracing.paper import paper_algorithm

if TYPE_CHECKING:
    from forcetrace.arms import ArmDescription
from forcetrace.tracing.strategies import (Algorithm, AlgorithmSetup, Finisher, ForceHold,
                                           JointSensing, Kinematics, LossRecovery, SetupMoves,
                                           Stepper)

AlgorithmFactory = Callable[[AlgorithmSetup], Algorithm]
"""Builds an algorithm for one trace."""

ENTRY_POINT_GROUP = "forcetrace.algorithms"
"""Entry-point group in which installed packages register algorithm factories."""


def paper(setup: AlgorithmSetup) -> Algorithm:
    """The paper's algorithm (`forcetrace.tracing.paper`), nominal kinematics."""
    return paper_algorithm(geometry=setup.geometry, config=setup.config)


def improved(setup: AlgorithmSetup) -> Algorithm:
    """The improved algorithm (`forcetrace.improved`), with the arm's calibration if it has one."""
    from forcetrace.improved.algorithm import improved_algorithm
    from forcetrace.improved.calibration import compliance_from_parameters, gear_trains_from_parameters

    if setup.calibration is None:
        return improved_algorithm(geometry=setup.geometry, config=setup.config)
    from forcetrace.improved.compensation import Compliance

    probed = setup.calibration.get("probe_compliance")
    algorithm = improved_algorithm(
        geometry=setup.geometry, config=setup.config,
        calibration=gear_trains_from_parameters(dict(setup.calibration), setup.geometry),
        compliance=compliance_from_parameters(dict(setup.calibration)),
        probed_compliance=Compliance.from_dict(probed) if isinstance(probed, dict) else None)
    return replace(algorithm, uses_calibration=True)


ALGORITHMS: Mapping[str, AlgorithmFactory] = {"paper": paper, "improved": improved}
"""The built-in algorithms by name."""

STRATEGIES = (("kinematics", Kinematics), ("hold", ForceHold), ("stepper", Stepper),
              ("loss", LossRecovery), ("finisher", Finisher), ("setup", SetupMoves),
              ("sensing", JointSensing))


@dataclass(frozen=True)
class AlgorithmChoice:
    """A resolved ``--algorithm SPEC``: its spec, the factory it names, whether it is a plug-in
    (run behind `forcetrace.plugin`'s boundary) and the limits of a plug-in's calls."""

    spec: str
    factory: AlgorithmFactory
    plugin: bool = False
    limits: PluginLimits = PluginLimits()
    params: Mapping[str, str] = field(default_factory=dict)

    def limited(self, limits: PluginLimits) -> AlgorithmChoice:
        """The same choice with these limits per plug-in call (``--step-timeout``)."""
        return replace(self, limits=limits)

    def build(self, setup: AlgorithmSetup) -> Algorithm:
        """A fresh algorithm for one trace, checked to be one (a plug-in's behind the boundary).

        Raises:
            UsageError: the factory failed (raised, or ran over the time or memory of a call) or
                returned something that is not an Algorithm with the strategies and a valid
                config.
        """
        if self.params:
            setup = replace(setup, params={**setup.params, **self.params})
        if self.plugin:
            algorithm = self._from_plugin(setup)
        else:
            algorithm = self.factory(setup)
        for field, protocol in STRATEGIES:
            if not isinstance(getattr(algorithm, field), protocol):
                raise UsageError(f"--algorithm {self.spec}: its {field} is not a {protocol.__name__} "
                                 "(see forcetrace.tracing.strategies)")
        if not isinstance(algorithm.config, TraceConfig):
            raise UsageError(f"--algorithm {self.spec}: its config is a {type(algorithm.config).__name__}, "
                             "not a forcetrace.tracing.config.TraceConfig")
        try:
            algorithm.config.check()
        except UsageError as error:
            raise UsageError(f"--algorithm {self.spec}: {error}") from None
        if not self.plugin:
            return algorithm
        from forcetrace.plugin.boundary import behind_boundary

        return behind_boundary(algorithm, plugin=self.spec, limits=self.limits, geometry=setup.geometry)

    def _from_plugin(self, setup: AlgorithmSetup) -> Algorithm:
        """The plug-in's factory called under the limits of one call."""
        from forcetrace.errors import PluginFailed

        try:
            algorithm = PluginWatch(self.spec, self.limits).call("factory", self.factory, setup)
        except PluginFailed as error:  # a plug-in's bug: one line, before anything moves
            cause = error.__cause__
            said = _one_line(cause) if cause is not None and "raised" in str(error) else str(error)
            raise UsageError(f"--algorithm {self.spec}: the factory failed: {said}") from None
        except ForcetraceError as error:  # the user's Ctrl-C while it ran
            raise UsageError(f"--algorithm {self.spec}: the factory was stopped: {error}") from None
        if not isinstance(algorithm, Algorithm):
            raise UsageError(f"--algorithm {self.spec}: the factory returned {type(algorithm).__name__}, "
                             "not a forcetrace.tracing.strategies.Algorithm")
        return algorithm


def resolve(spec: str) -> AlgorithmChoice:
    """The algorithm ``--algorithm SPEC[?KEY=VALUE&...]`` names (see module doc).

    Raises:
        UsageError: unknown name, missing file, failed import, no such factory, a parameter
            that is not KEY=VALUE.
    """
    base, sep, query = spec.partition("?")
    if not sep:
        return _resolve(spec)
    return replace(_resolve(base), spec=spec, params=_query_params(spec, query))


def _query_params(spec: str, query: str) -> dict[str, str]:
    """{KEY: VALUE} of "KEY=VALUE&KEY=VALUE"."""
    params = {}
    for pair in query.split("&"):
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--algorithm {spec!r}: parameters are ?KEY=VALUE&KEY=VALUE, got {pair!r}")
        params[key.strip()] = value.strip()
    return params


def _resolve(spec: str) -> AlgorithmChoice:
    if spec in ALGORITHMS:
        return AlgorithmChoice(spec, ALGORITHMS[spec])
    installed = _entry_points()
    if spec in installed:
        return AlgorithmChoice(spec, _factory(spec, installed[spec]), plugin=True)
    if ":" in spec:
        return AlgorithmChoice(spec, _factory(spec, spec), plugin=True)
    names = ", ".join(sorted({*ALGORITHMS, *installed}))
    raise UsageError(f"--algorithm {spec!r}: unknown; give one of {names}, PATH.py:FACTORY or "
                     "MODULE:FACTORY")


def _entry_points() -> dict[str, str]:
    """Installed plug-ins: {name: "module:factory"}."""
    return {ep.name: ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _factory(spec: str, target: str) -> AlgorithmFactory:
    """The callable FACTORY of "PATH.py:FACTORY" or "MODULE:FACTORY"."""
    where, _, name = target.rpartition(":")
    if not where or not name:
        raise UsageError(f"--algorithm {spec!r}: give PATH.py:FACTORY or MODULE:FACTORY")
    module = _load_file(spec, Path(where)) if where.endswith(".py") else _import(spec, where)
    factory = getattr(module, name, None)
    if not callable(factory):
        raise UsageError(f"--algorithm {spec!r}: {where} has no factory {name!r}")
    return factory


def _load_file(spec: str, path: Path) -> ModuleType:
    if not path.is_file():
        raise UsageError(f"--algorithm {spec!r}: no such file {str(path)!r}")
    module_name = f"forcetrace_plugin_{abs(hash(str(path.resolve())))}"
    loader_spec = importlib.util.spec_from_file_location(module_name, path)
    if loader_spec is None or loader_spec.loader is None:
        raise UsageError(f"--algorithm {spec!r}: {str(path)!r} is not a Python file")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[module_name] = module  # dataclasses and pickling look modules up by name
    try:
        loader_spec.loader.exec_module(module)
    except Exception as error:
        del sys.modules[module_name]
        raise UsageError(f"--algorithm {spec!r}: cannot import {str(path)!r}: {_one_line(error)}") from None
    return module


def _import(spec: str, module_name: str) -> ModuleType:
    try:
        return importlib.import_module(module_name)
    except Exception as error:
        raise UsageError(f"--algorithm {spec!r}: cannot import {module_name!r}: {_one_line(error)}") from None


def _one_line(error: BaseException) -> str:
    text = f"{type(error).__name__}: {error}"
    return " ".join(text.split())


LEGACY_ARM_DIGEST = "8fd38b30944c"
"""The digest (`forcetrace.arms.ArmDescription.digest`) of the one arm there was before arms were
data (nnk's numbers): calibrations stored then are keyed without an arm, and are this arm's."""


def arm_key_for(robot: str, profile: str, seed: int, arm: ArmDescription) -> str:
    """The arm's key in the part library: where it is, then which arm, ``PLACE:NAME@DIGEST``.
    PLACE is f"sim:{profile}:{seed}" for the simulator (profile and seed fix its parametric
    errors), else the robot port ("serial:/dev/ttyUSB0"); NAME@DIGEST is `arm.key`."""
    place = f"sim:{profile}:{seed}" if robot == "sim" else robot
    return f"{place}:{arm.key}"


def legacy_arm_key(key: str) -> str | None:
    """The key an arm's calibrations had before arms were data (the PLACE of `arm_key_for`), for
    the one arm there was then (`LEGACY_ARM_DIGEST`); None for any other arm."""
    place, _, arm = key.rpartition(":")
    return place if place and arm.endswith(f"@{LEGACY_ARM_DIGEST}") else None


def latest_for_arm(calibrations: CalibrationStore, arm_key: str) -> dict[str, Any] | None:
    """The newest calibration stored for `arm_key`; if there is none, the one a library from
    before arms were data holds for the same arm (`legacy_arm_key`), said on stderr."""
    stored = calibrations.latest_calibration(arm_key)
    legacy = legacy_arm_key(arm_key)
    if stored is not None or legacy is None:
        return stored
    stored = calibrations.latest_calibration(legacy)
    if stored is not None:
        print(f"forcetrace: calibration {stored.get('id')} is stored under {legacy!r} (before arms had "
              f"names): used as {arm_key!r}'s", file=sys.stderr)
    return stored


class CalibrationStore(Protocol):
    """Where an arm's calibrations are kept (`forcetrace.store.Library`)."""

    def latest_calibration(self, arm_key: str) -> dict[str, Any] | None:
        """The newest calibration of the arm ({"id", "parameters", ...}), or None."""


def build_for_arm(choice: AlgorithmChoice, calibrations: CalibrationStore, *, arm_key: str,
                  geometry: ArmGeometry, config: TraceConfig = PAPER_CONFIG) -> tuple[Algorithm, int | None]:
    """A fresh algorithm of `choice` for this arm, given the newest calibration stored for
    `arm_key` (if any); and that calibration's id if the algorithm uses it (None for one kept
    outside the part library, whose ``id`` is None).

    Raises:
        UsageError: the factory failed or returned something else.
    """
    stored = latest_for_arm(calibrations, arm_key)
    setup = AlgorithmSetup(geometry=geometry, config=config,
                           calibration=None if stored is None else stored["parameters"])
    algorithm = choice.build(setup)
    if stored is None or not algorithm.uses_calibration or stored.get("id") is None:
        return algorithm, None
    return algorithm, int(stored["id"])


def uses_calibration(choice: AlgorithmChoice, *, geometry: ArmGeometry,
                     config: TraceConfig = PAPER_CONFIG) -> bool:
    """Whether `choice` uses an arm's calibration (so a sweep calibrates each arm for it first):
    built as `build_for_arm` builds it for an arm that has one (here `nominal_calibration`, in
    the stored form), its algorithm's ``uses_calibration``.

    Raises:
        UsageError: the factory failed or returned something else (a bad plug-in is found here,
            before anything runs).
    """
    from forcetrace.improved.calibration import nominal_calibration

    offered = nominal_calibration(geometry).parameters()
    return choice.build(AlgorithmSetup(geometry=geometry, config=config, calibration=offered)).uses_calibration
