"""Kinematic calibration from a known artefact (beyond the paper, section 4 "broad edge distortion").

The paper blames the edge distortion on parametric errors: "The length information of the arm is
approximate, as is the joint angle zero positions and as is the arm gear ratios". Here a reference
shape of known size at the known table position is traced, and the errors are identified by
regularised Gauss-Newton least squares (numeric Jacobian, numpy only): the residual of each
recorded point is its signed distance to the known probe-centre path.

Identified subset, and why. Tracing happens in one horizontal plane over a small patch of the
workspace, so only a few combinations of the parameters are observable there:
  * l2, l3 and the zero offsets of joints 2 and 3 set the radial position and scale (the arm's
    x, where the paper saw most distortion); the gear ratios (units per rad) of joints 2 and 3
    its slope with the joint angle;
  * the zero offset of joint 1 rotates the patch about the waist (a y shift);
  * l1 and l5 only move the tip up and down (the commanded height is fixed, their xy effect is
    the same as a zero offset of joint 2/3), l4 is a pure radial offset like l2 + l3, joints 4
    and 5 do not enter the tracing-pose kinematics, and the gear of joint 1 scales y by a few
    micrometres over the patch: left at nominal.
Even this subset is nearly degenerate over one patch, so each parameter is scaled by a prior
tolerance (a steel-ruler length, a few controller units, a fraction of a per cent of gear ratio,
chosen here, not taken from the simulator) and a ridge pulls it toward nominal: a MAP estimate
that spreads a radial offset over the parameters instead of letting them run away. What matters
downstream is the corrected position over the traced patch, which the data do pin down.

Gear eccentricity (section 4: "along with the eccentricity of the gears this will lead to
nonlinear distortion"). Beside the geometry the fit identifies, for the joints that move the ball
(ONE_PLACE_ECCENTRIC_JOINTS and ECCENTRIC_JOINTS say which), the once-per-revolution error
of the joint's eccentric gear stage (`forcetrace.improved.gear_trains`):
a cos(n theta) + b sin(n theta) controller units, n the stage's turns per joint turn, design data
the fit takes as given (`turns`, by default the NNK manual's gear train,
`parameters.NNK_ECCENTRIC_STAGE_TURNS`). Over the patch the waist turns about 10 degrees, so its
stage (24 turns) sweeps most of a period and the error bends the sides of a part broadly, which
no zero or gear ratio mimics; the elbow's stage sweeps most of a period across the part
radially. The calibrated gear trains are used both to read positions (`measured_xy`) and to
command (`command_q`). Joint 5 (wrist roll) does not move the ball.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike
from shapely.geometry import LineString, Polygon

from forcetrace.arm.kinematics import ArmGeometry, forward, inverse
from forcetrace.errors import ForcetraceError
from forcetrace.improved.compensation import Compliance
from forcetrace.improved.gear_trains import Eccentricity, GearTrains
from forcetrace.improved.parameters import NNK_ECCENTRIC_STAGE_TURNS

PARAMETERS = ("l2", "l3", "zero1", "zero2", "zero3", "gear2", "gear3")
"""The identified subset (see module doc)."""

PRIOR_SCALE = np.array([0.0002, 0.0002, 3.0, 3.0, 3.0, 0.0009, 0.0009])
"""Prior tolerance of each parameter: [m], [m], [units] x 3, relative gear error x 2: a length
measured with a steel ruler (0.2 mm), a zero set by eye on a mark (3 units = 0.03 deg), a gear
ratio from the manual (0.09 %: at 0.03 % the square's radial size error went into the backlash,
0.10-0.12 mm on arm seed 11 against 0.04-0.05 on seed 4, and parts 20-30 mm off the square came
out 0.004-0.006 mm rms worse; part_families seed 0)."""

COMPLIANCE_SCALE_PRIOR = 0.3
"""Prior tolerance of the nuisance factors on the reference run's radial and tangential
compliance estimates (30 %)."""

NUISANCE = ("compliance_radial", "compliance_tangential")

ECCENTRIC_JOINTS = (0, 1, 2, 3)
"""Joints whose gear eccentricity is identified from references at several places: all that
move the ball (the wrist roll only turns the probe about its own axis). At the tracing height the
shoulder's, elbow's and wrist pitch's angles all follow the radius alone, so their errors add up
to one radial error E(r), and a reference face sees it only along its normal's radial part. The
square at several places (`forcetrace.improved.run.REFERENCE_PLACES`: turned 45 degrees, so
each face sees E(r) along its whole length, and shifted toward and away from the base) sees it
over the radii parts anywhere on the table span, and then the shoulder's and wrist pitch's
stages are what carries the fit from the reference to parts 25-55 mm from the table centre: on
ten such parts (arm seeds 4 and 11, paper profile) the worst rms was 0.068-0.073 mm after the
centre square with the waist and elbow alone, 0.027 mm after the three places with all four."""

ONE_PLACE_ECCENTRIC_JOINTS = (0, 2)
"""Joints whose eccentricity is identified from one reference: the waist and the elbow. A
square set square-on to the arm sees the radial error at two radii only (its near and far
faces): there the shoulder's stage (18 turns over its 6 degrees across a 50 mm part) and the
wrist pitch's (12 turns over 12 degrees), which sweep nearly the same phase per mm of radius
(2.3 and 2.8 deg/mm), cannot be told from each other, from the radial scale or from the backlash
(which shrinks a part radially by a constant). Fitted, they follow the reference's structured
errors (whole-count set points) and bend the arm's model just outside it (calibrated commands
on a circle 1 mm wider than the square landed 0.084 mm rms off, against 0.03-0.07 without
them). The elbow's stage sweeps 6.5 deg/mm and the waist's most of a period round the part:
those one reference pins. The model and the stored form keep all five joints."""

ECCENTRICITY_PARAMETERS = tuple(f"ecc{j + 1}_{part}" for j in ECCENTRIC_JOINTS for part in ("cos", "sin"))
"""The eccentricity's cosine and sine amplitudes, per joint of ECCENTRIC_JOINTS [controller units]."""

ECCENTRICITY_PRIOR_UNITS = 3.0
"""Prior tolerance of each amplitude [controller units]: 3 units (0.03 deg) of
once-per-revolution runout, the size of a zero set by eye, chosen here, not taken from the
simulator."""


def eccentricity_parameters(joints: tuple[int, ...]) -> tuple[str, ...]:
    """Names of the cosine and sine amplitudes of `joints` (0-based), ``ecc<j+1>_cos`` ..."""
    return tuple(f"ecc{j + 1}_{part}" for j in joints for part in ("cos", "sin"))


class CalibrationError(ForcetraceError):
    """The calibration data are too few or the fit did not converge."""


def perturbed(nominal: ArmGeometry, x: np.ndarray) -> ArmGeometry:
    """The geometry with parameter changes x (PARAMETERS order, in the PRIOR_SCALE units)."""
    zeros = np.asarray(nominal.zero_units, float).copy()
    zeros[:3] += x[2:5]
    gears = np.asarray(nominal.units_per_rad, float).copy()
    gears[1:3] *= 1.0 + x[5:7]
    return replace(nominal, l2=nominal.l2 + float(x[0]), l3=nominal.l3 + float(x[1]),
                   zero_units=tuple(float(z) for z in zeros),
                   units_per_rad=tuple(float(g) for g in gears))


def eccentricity_of(e: np.ndarray, turns: tuple[int, ...],
                    joints: tuple[int, ...] = ECCENTRIC_JOINTS) -> Eccentricity:
    """The eccentricity with amplitudes e (`eccentricity_parameters(joints)` order [controller
    units]) of stages with `turns` per joint turn (five)."""
    cos_units, sin_units = np.zeros(5), np.zeros(5)
    cos_units[list(joints)] = e[0::2]
    sin_units[list(joints)] = e[1::2]
    return Eccentricity(turns=tuple(turns), cos_units=tuple(float(a) for a in cos_units),
                        sin_units=tuple(float(b) for b in sin_units))


def _model(nominal: ArmGeometry, z: np.ndarray, turns: tuple[int, ...],
           joints: tuple[int, ...]) -> GearTrains:
    """The gear trains for scaled parameters z: PARAMETERS, then the amplitudes of `joints`
    (each in units of its prior tolerance)."""
    k, m = len(PARAMETERS), 2 * len(joints)
    return GearTrains(perturbed(nominal, z[:k] * PRIOR_SCALE),
                      eccentricity_of(z[k:k + m] * ECCENTRICITY_PRIOR_UNITS, turns, joints))


def tip_xy(q_rad: np.ndarray, geometry: ArmGeometry) -> np.ndarray:
    """Tip xy from equation angles, the wrist pitch included: eqs 11-14 with theta234 free.

    `forward` assumes the wrist constraint theta234 = 0; the arm holds it only as well as the
    zeros of joints 2-4 are known. A tilt phi = theta2 + theta3 + theta4 swings the tool
    (l4 along the wrist link, l5 down to the ball) about the wrist: the radius grows by
    l4 (cos phi - 1) + l5 sin phi (0.12 m x 0.06 deg = 0.13 mm). A calibration that left it out
    would absorb the reference run's tilt into the arm lengths and zeros, and the calibrated
    commands, which level the wrist differently, would then be off by it.

    Args:
        q_rad: Equation angles, shape (..., 5) [rad].
        geometry: The geometry they belong to.

    Returns:
        Tip positions, shape (..., 2), in [m] in the base frame.
    """
    q = np.asarray(q_rad, float)
    phi = q[..., 1] + q[..., 2] + q[..., 3]
    extra = geometry.l4 * (np.cos(phi) - 1.0) + geometry.l5 * np.sin(phi)
    xy = forward(q, geometry)[..., :2]
    return xy + extra[..., None] * np.stack([np.cos(q[..., 0]), np.sin(q[..., 0])], axis=-1)


def measured_xy(q_sensor_rad: np.ndarray, nominal: ArmGeometry, cal: ArmGeometry | GearTrains) -> np.ndarray:
    """Tip xy from joint sensor angles read through the nominal geometry, via the calibration.

    units = nominal.to_controller(q_sensor); q_true = cal.output_rad(units) (the calibrated
    geometry and gear eccentricity); tip_xy(q_true, cal.geometry) (the wrist pitch included).

    Args:
        q_sensor_rad: Sensor angles as the arm reports them, shape (n, 5) [rad].
        nominal: The geometry the controller maps angles with.
        cal: The calibrated gear trains (a bare geometry: without eccentricity).

    Returns:
        Rigid-arm tip positions, shape (n, 2), in [m] in the base frame.
    """
    gears = GearTrains.of(cal)
    return tip_xy(gears.output_rad(nominal.to_controller(q_sensor_rad)), gears.geometry)


def command_q(p_base_m: np.ndarray, nominal: ArmGeometry, cal: ArmGeometry | GearTrains) -> np.ndarray:
    """Joint set points (nominal equation angles, (..., 5) [rad]) that put the calibrated tip at p.

    q_cal = inverse(p, cal.geometry); units = cal.encoder_units(q_cal) (the eccentricity
    inverted); q = nominal.from_controller(units).
    """
    gears = GearTrains.of(cal)
    return nominal.from_controller(gears.encoder_units(inverse(p_base_m, gears.geometry)))


@dataclass
class Calibration:
    """A fitted calibration.

    Attributes:
        geometry: The calibrated geometry.
        x: Parameter changes in PARAMETERS order ([m], [units], relative).
        residual_mm: RMS distance of the reference points to the known path after the fit [mm].
        residual_before_mm: The same with the nominal geometry [mm].
        points: Reference points used.
        iterations: Gauss-Newton iterations.
        extra: Further JSON-ready figures (reference shape, nuisance factors, probe estimate).
        compliance: The secant tip compliance fitted with the geometry
            (`calibrate_with_compliance`), or None.
        sigma: 1-sigma uncertainty of each fitted parameter, by name (PARAMETERS and
            ECCENTRICITY_PARAMETERS in their units, COMPLIANCE_PARAMETERS in [m/N]).
        eccentricity: The gear eccentricity fitted with the geometry (zeros: none fitted).
        eccentric_joints: The joints whose eccentricity was fitted (0-based).
    """

    geometry: ArmGeometry
    x: np.ndarray
    residual_mm: float
    residual_before_mm: float
    points: int
    iterations: int
    extra: dict = field(default_factory=dict)
    compliance: Compliance | None = None
    sigma: dict = field(default_factory=dict)
    eccentricity: Eccentricity = Eccentricity()
    eccentric_joints: tuple[int, ...] = ONE_PLACE_ECCENTRIC_JOINTS

    @property
    def gear_trains(self) -> GearTrains:
        """The calibrated model the algorithm commands and measures with."""
        return GearTrains(self.geometry, self.eccentricity)

    def parameters(self) -> dict:
        """JSON-ready: the fitted changes, the full calibrated geometry and the eccentricity."""
        g, e = self.geometry, self.eccentricity
        eccentric = {f"ecc{j + 1}_{part}": float(values[j]) for j in self.eccentric_joints
                     for part, values in (("cos", e.cos_units), ("sin", e.sin_units))}
        fitted = {"fitted": {**dict(zip(PARAMETERS, (float(v) for v in self.x))), **eccentric}}
        if self.compliance is not None:
            fitted["compliance"] = self.compliance.as_dict()
            fitted["sigma"] = dict(self.sigma)
        return {**fitted,
                "geometry": {"l1": g.l1, "l2": g.l2, "l3": g.l3, "l4": g.l4, "l5": g.l5,
                             "zero_units": list(g.zero_units), "units_per_rad": list(g.units_per_rad)},
                "eccentricity": e.as_dict(),
                "residual_before_mm": self.residual_before_mm, "residual_mm": self.residual_mm,
                "points": self.points, **self.extra}


def nominal_calibration(nominal: ArmGeometry) -> Calibration:
    """The calibration that changes nothing: the nominal geometry, no fitted change, no
    compliance (what an algorithm is offered when asked whether it uses a calibration at all,
    before the arm has one: `forcetrace.algorithms.uses_calibration`)."""
    return Calibration(geometry=nominal, x=np.zeros(len(PARAMETERS)), residual_mm=0.0,
                       residual_before_mm=0.0, points=0, iterations=0)


def compliance_from_parameters(parameters: dict) -> Compliance | None:
    """The calibrated tip compliance stored by `Calibration.parameters`, or None (an older
    calibration, fitted without the compliance); one stored before the backlash and the
    compliance's change with the radius were identified has neither (zeros)."""
    c = parameters.get("compliance")
    if not isinstance(c, dict) or "c_rr_mm_per_n" not in c or "sigma" not in parameters:
        return None
    return Compliance(c["c_rr_mm_per_n"] * 1e-3, c["c_rt_mm_per_n"] * 1e-3, c["c_tt_mm_per_n"] * 1e-3,
                      samples=int(c.get("samples", 0)), backlash_m=float(c.get("backlash_mm", 0.0)) * 1e-3,
                      c_rr_per_m=float(c.get("c_rr_mm_per_n_per_m", 0.0)) * 1e-3,
                      c_tt_per_m=float(c.get("c_tt_mm_per_n_per_m", 0.0)) * 1e-3,
                      radius_ref_m=float(c.get("radius_ref_m", 0.30)))


def geometry_from_parameters(parameters: dict, nominal: ArmGeometry) -> ArmGeometry:
    """The calibrated geometry stored by `Calibration.parameters` (joint limits from nominal)."""
    g = parameters["geometry"]
    return replace(nominal, l1=g["l1"], l2=g["l2"], l3=g["l3"], l4=g["l4"], l5=g["l5"],
                   zero_units=tuple(g["zero_units"]), units_per_rad=tuple(g["units_per_rad"]))


def gear_trains_from_parameters(parameters: dict, nominal: ArmGeometry) -> GearTrains:
    """The calibrated gear trains stored by `Calibration.parameters`: the geometry and the
    eccentricity (zeros for a calibration stored before the eccentricity was identified)."""
    return GearTrains(geometry_from_parameters(parameters, nominal),
                      Eccentricity.from_dict(parameters.get("eccentricity")))


def _gauss_newton(residuals, n: int, *, noise_m: float, iterations: int, tol: float
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """Minimise |residuals(z) / noise|^2 + |z|^2 over z (n,) (each unknown scaled by its prior
    tolerance) by Gauss-Newton with a forward-difference Jacobian.

    Returns:
        (z, the last stacked normal-equation matrix (data and prior rows), iterations made).
    """
    z = np.zeros(n)
    a = np.eye(n)
    it = 0
    for it in range(1, iterations + 1):
        r = residuals(z)
        jac = np.column_stack([(residuals(z + 1e-3 * e) - r) / 1e-3 for e in np.eye(n)])
        a = np.vstack([jac / noise_m, np.eye(n)])
        dz, *_ = np.linalg.lstsq(a, np.concatenate([-r / noise_m, -z]), rcond=None)
        z = z + dz
        if np.max(np.abs(dz)) < tol:
            break
    return z, a, it


def _scaled_radially(v_xy: np.ndarray, p_xy: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """Vectors v (n, 2) with their radial and tangential parts (about the waist axis, at p)
    scaled by factors (2,)."""
    radial = p_xy / np.linalg.norm(p_xy, axis=1, keepdims=True)
    along = np.einsum("ij,ij->i", v_xy, radial)[:, None] * radial
    return factors[0] * along + factors[1] * (v_xy - along)


def calibrate(q_sensor_rad: np.ndarray, deflection_xy_m: np.ndarray, *, outline_base: Polygon,
              probe_radius_m: float, nominal: ArmGeometry, noise_m: float = 2e-5,
              iterations: int = 12, tol: float = 1e-4,
              turns: tuple[int, ...] = NNK_ECCENTRIC_STAGE_TURNS) -> Calibration:
    """Fit PARAMETERS and the eccentricity of ONE_PLACE_ECCENTRIC_JOINTS so the compensated
    reference points lie on the known probe-centre path.

    Minimises sum(r_i^2) / noise^2 + |x / PRIOR_SCALE|^2 + |e / ECCENTRICITY_PRIOR_UNITS|^2
    + (a / COMPLIANCE_SCALE_PRIOR)^2 by Gauss-Newton with a forward-difference Jacobian; r_i is
    the signed distance of point i to the true path with the deflection's radial and tangential
    parts scaled by (1 + a_r), (1 + a_t). These nuisance factors take up the error of the
    reference run's own stiffness estimate (an offset along the normals, larger on the faces it
    is larger for), which the kinematic parameters would otherwise mimic by scaling the shape;
    they are not transferred.

    Args:
        q_sensor_rad: Joint sensor angles of the reference trace, shape (n, 5) [rad].
        deflection_xy_m: Compliance deflection C F of each point, shape (n, 2) [m] (subtracted).
        outline_base: The reference shape's true outline in the base frame [m].
        probe_radius_m: Probe tip radius [m].
        nominal: The controller's nominal geometry.
        noise_m: Expected point noise [m] (weighs the data against the prior).
        iterations: Most Gauss-Newton steps.
        tol: Stop when the step (in prior units) is smaller than this.
        turns: Turns of each joint's eccentric gear stage per joint turn (five; the gear
            train's design data, default the NNK manual's).

    Raises:
        CalibrationError: fewer points than twice the parameters.
    """
    q = np.asarray(q_sensor_rad, float)
    joints = ONE_PLACE_ECCENTRIC_JOINTS
    k, m = len(PARAMETERS), 2 * len(joints)
    if len(q) < 2 * (k + m):
        raise CalibrationError(f"{len(q)} reference points; need at least {2 * (k + m)}")
    from forcetrace.evaluation.metrics import probe_centre_path, signed_errors_m  # a known artefact

    path = probe_centre_path(outline_base, probe_radius_m)

    def residuals(z: np.ndarray) -> np.ndarray:
        p = measured_xy(q, nominal, _model(nominal, z, turns, joints))
        factors = 1.0 + z[k + m:] * COMPLIANCE_SCALE_PRIOR
        return signed_errors_m(p - _scaled_radially(deflection_xy_m, p, factors), path)

    before = residuals(np.zeros(k + m + len(NUISANCE)))
    z, _, it = _gauss_newton(residuals, k + m + len(NUISANCE), noise_m=noise_m, iterations=iterations, tol=tol)
    model = _model(nominal, z, turns, joints)
    factors = 1.0 + z[k + m:] * COMPLIANCE_SCALE_PRIOR
    return Calibration(geometry=model.geometry, x=z[:k] * PRIOR_SCALE, residual_mm=_rms_mm(residuals(z)),
                       residual_before_mm=_rms_mm(before), points=len(q), iterations=it,
                       extra={f"{name}_factor": float(f) for name, f in zip(NUISANCE, factors)},
                       eccentricity=model.eccentricity)


def _rms_mm(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2)) * 1e3)


COMPLIANCE_PARAMETERS = ("c_rr", "c_rt", "c_tt", "backlash", "c_rr_per_m", "c_tt_per_m")
"""The secant tip compliance in the radial frame [m/N], the radial backlash b [m]
(`compensation.Compliance.backlash_m`) and the change of c_rr and c_tt with the radius
[m/N per m], identified jointly with the geometry."""

COMPLIANCE_SLOPE_PRIOR = 0.0002
"""Prior tolerance of the change of c_rr and c_tt per metre of radius [m/N per m]: 0.2 mm/N per
metre, what a lever changing by about 3 % across a 50 mm part does to a 0.3 mm/N compliance."""

BACKLASH_PRIOR_M = 0.0001
"""Prior tolerance of the radial backlash b at the tip [m]: 0.1 mm, about what 0.01 degree of play
in each of the shoulder and elbow gears gives through their levers (0.2-0.3 m); its mean is 0."""


def calibrate_with_compliance(q_sensor_rad: np.ndarray, f_xy_n: np.ndarray, *,
                              outline_base: Polygon | Sequence[Polygon], probe_radius_m: float,
                              nominal: ArmGeometry, prior: Compliance,
                              reference_index: ArrayLike | None = None,
                              prior_rel: float = 0.3, noise_m: float = 2e-5, iterations: int = 15,
                              tol: float = 1e-4, turns: tuple[int, ...] = NNK_ECCENTRIC_STAGE_TURNS
                              ) -> Calibration:
    """Fit PARAMETERS, the gear eccentricity and the tip compliance together, from a reference
    traced at several forces.

    The point i is compensated as p_i - C(theta1_i, r_i) F_i - b tanh(F_r / BACKLASH_FORCE_N) e_r
    with C the radial-frame compliance (c_rr, c_rt, c_tt at the reference's mean radius, c_rr
    and c_tt changing linearly with the radius r_i) and b the radial backlash
    (`compensation.Compliance.deflection_base`: it does not grow with the force, so the two
    force levels separate it from c_rr as they separate c_rr from the radial scale); its signed distance to the known probe-centre path is the
    residual. At one force level a radial compliance error is a radial offset that l2, l3 and
    the zeros mimic; with the force varied (the reference traced at two desired forces) the
    deflection changes while the kinematics does not, so the two separate. C found here is the
    secant compliance from a set point to where the ball's contact path lies (drives, probe and
    the contact's own penetration), exactly what the compensation needs, unlike an incremental
    stiffness from probe moves (whose commanded moves are off by the controller's rounding and
    the servo's dead band). The eccentricity (ECCENTRICITY_PARAMETERS, stages of `turns`) is
    the gear trains' once-per-revolution error (module doc).

    Several references (the artefact traced at several places, `reference_index` saying which
    point belongs to which outline) are fitted as one: each point's residual is its distance
    to its own reference's path, and the parameters are shared. With one reference the
    eccentricity of ONE_PLACE_ECCENTRIC_JOINTS is fitted, with several that of ECCENTRIC_JOINTS.

    Args:
        q_sensor_rad: Joint sensor angles of the reference points, shape (n, 5) [rad].
        f_xy_n: Force of the probe on the object at each point, shape (n, 2), [N] base frame.
        outline_base: The reference shape's true outline in the base frame [m], or one per
            reference.
        probe_radius_m: Probe tip radius [m].
        nominal: The controller's nominal geometry.
        prior: Compliance the run's probe moves gave: the prior mean.
        reference_index: With several outlines: the outline of each point, shape (n,), integers
            from 0; None with one outline.
        prior_rel: Prior tolerance of each compliance term, relative to (c_rr + c_tt) / 2.
        noise_m: Expected point noise [m].
        iterations: Most Gauss-Newton steps.
        tol: Stop when the step (in prior units) is smaller than this.
        turns: Turns of each joint's eccentric gear stage per joint turn (five; the gear
            train's design data, default the NNK manual's).

    Returns:
        The calibration; ``compliance`` holds the fitted C and b, ``eccentricity`` the gears',
        ``sigma`` the 1-sigma uncertainty of every parameter (PARAMETERS and
        ECCENTRICITY_PARAMETERS in their units, compliances [m/N], backlash [m]) from the Gauss-Newton
        normal matrix scaled by the residual.

    Raises:
        CalibrationError: fewer points than twice the parameters, or a reference_index that does
            not match the points and outlines.
    """
    q, f = np.asarray(q_sensor_rad, float), np.asarray(f_xy_n, float)
    several = not isinstance(outline_base, Polygon) and len(outline_base) > 1
    joints = ECCENTRIC_JOINTS if several else ONE_PLACE_ECCENTRIC_JOINTS
    k, m = len(PARAMETERS), 2 * len(joints)
    n = k + m + len(COMPLIANCE_PARAMETERS)
    if len(q) < 2 * n:
        raise CalibrationError(f"{len(q)} reference points; need at least {2 * n}")
    signed_errors = _reference_errors(outline_base, reference_index, len(q), probe_radius_m)
    c_scale = prior_rel * 0.5 * (prior.c_rr + prior.c_tt)
    c0 = np.array([prior.c_rr, prior.c_rt, prior.c_tt, 0.0, 0.0, 0.0])
    c_scales = np.array([c_scale, c_scale, c_scale, BACKLASH_PRIOR_M, COMPLIANCE_SLOPE_PRIOR,
                         COMPLIANCE_SLOPE_PRIOR])
    nominal_xy = measured_xy(q, nominal, nominal)
    radius_ref = float(np.mean(np.hypot(nominal_xy[:, 0], nominal_xy[:, 1])))

    def compliance_of(z: np.ndarray) -> Compliance:
        c = c0 + z[k + m:] * c_scales
        return Compliance(float(c[0]), float(c[1]), float(c[2]), backlash_m=float(c[3]),
                          c_rr_per_m=float(c[4]), c_tt_per_m=float(c[5]), radius_ref_m=radius_ref)

    def residuals(z: np.ndarray) -> np.ndarray:
        p = measured_xy(q, nominal, _model(nominal, z, turns, joints))
        return signed_errors(p - compliance_of(z).deflection_base(f, p))

    before = residuals(np.zeros(n))
    z, a, it = _gauss_newton(residuals, n, noise_m=noise_m, iterations=iterations, tol=tol)
    after = residuals(z)
    model, compliance = _model(nominal, z, turns, joints), compliance_of(z)
    scale = np.concatenate([PRIOR_SCALE, np.full(m, ECCENTRICITY_PRIOR_UNITS), c_scales])
    chi2 = max(float(np.mean((after / noise_m) ** 2)), 1.0)
    sigma = np.sqrt(np.diag(np.linalg.inv(a.T @ a)) * chi2) * scale
    names = PARAMETERS + eccentricity_parameters(joints) + COMPLIANCE_PARAMETERS
    return Calibration(geometry=model.geometry, x=z[:k] * PRIOR_SCALE, residual_mm=_rms_mm(after),
                       residual_before_mm=_rms_mm(before), points=len(q), iterations=it,
                       compliance=replace(compliance, samples=len(q)),
                       sigma=dict(zip(names, (float(v) for v in sigma))), eccentricity=model.eccentricity,
                       eccentric_joints=joints)


def _reference_errors(outline_base: Polygon | Sequence[Polygon], reference_index: ArrayLike | None,
                      points: int, probe_radius_m: float) -> Callable[[np.ndarray], np.ndarray]:
    """The signed distance (n,) [m] of points (n, 2) [m] to their references' probe-centre
    paths: one outline for all, or outline ``reference_index[i]`` for point i."""
    from forcetrace.evaluation.metrics import probe_centre_path, signed_errors_m  # a known artefact

    outlines = [outline_base] if isinstance(outline_base, Polygon) else list(outline_base)
    paths = [probe_centre_path(outline, probe_radius_m) for outline in outlines]
    if reference_index is None:
        if len(paths) != 1:
            raise CalibrationError(f"{len(paths)} reference outlines need a reference_index per point")
        return lambda p: signed_errors_m(p, paths[0])
    index = np.asarray(reference_index)
    if index.shape != (points,) or not np.issubdtype(index.dtype, np.integer) \
            or index.min() < 0 or index.max() >= len(paths):
        raise CalibrationError(f"reference_index must give each of the {points} points an outline "
                               f"from 0 to {len(paths) - 1}")
    groups = [(index == i, path) for i, path in enumerate(paths)]

    def signed(p: np.ndarray) -> np.ndarray:
        out = np.empty(len(p))
        for members, path in groups:
            out[members] = signed_errors_m(p[members], path)
        return out

    return signed
