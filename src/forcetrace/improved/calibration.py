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
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from shapely.geometry import LineString, Polygon

from forcetrace.arm.kinematics import ArmGeometry, forward, inverse
from forcetrace.errors import ForcetraceError
from forcetrace.improved.compensation import Compliance

PARAMETERS = ("l2", "l3", "zero1", "zero2", "zero3", "gear2", "gear3")
"""The identified subset (see module doc)."""

PRIOR_SCALE = np.array([0.0002, 0.0002, 3.0, 3.0, 3.0, 0.0003, 0.0003])
"""Prior tolerance of each parameter: [m], [m], [units] x 3, relative gear error x 2: a length
measured with a steel ruler (0.2 mm), a zero set by eye on a mark (3 units = 0.03 deg), a gear
ratio from the manual (0.03 %)."""

COMPLIANCE_SCALE_PRIOR = 0.3
"""Prior tolerance of the nuisance factors on the reference run's radial and tangential
compliance estimates (30 %)."""

NUISANCE = ("compliance_radial", "compliance_tangential")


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


def measured_xy(q_sensor_rad: np.ndarray, nominal: ArmGeometry, cal: ArmGeometry) -> np.ndarray:
    """Tip xy from joint sensor angles read through the nominal geometry, via the calibration.

    units = nominal.to_controller(q_sensor); q_true = cal.from_controller(units);
    tip_xy(q_true, cal) (the wrist pitch included).

    Args:
        q_sensor_rad: Sensor angles as the arm reports them, shape (n, 5) [rad].

    Returns:
        Rigid-arm tip positions, shape (n, 2), in [m] in the base frame.
    """
    units = nominal.to_controller(q_sensor_rad)
    return tip_xy(cal.from_controller(units), cal)


def command_q(p_base_m: np.ndarray, nominal: ArmGeometry, cal: ArmGeometry) -> np.ndarray:
    """Joint set points (nominal equation angles, (..., 5) [rad]) that put the calibrated tip at p.

    q_cal = inverse(p, cal); units = cal.to_controller(q_cal); q = nominal.from_controller(units).
    """
    return nominal.from_controller(cal.to_controller(inverse(p_base_m, cal)))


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
        sigma: 1-sigma uncertainty of each fitted parameter, by name (PARAMETERS in their
            units, COMPLIANCE_PARAMETERS in [m/N]).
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

    def parameters(self) -> dict:
        """JSON-ready: the fitted changes and the full calibrated geometry."""
        g = self.geometry
        fitted = {"fitted": dict(zip(PARAMETERS, (float(v) for v in self.x)))}
        if self.compliance is not None:
            fitted["compliance"] = self.compliance.as_dict()
            fitted["sigma"] = dict(self.sigma)
        return {**fitted,
                "geometry": {"l1": g.l1, "l2": g.l2, "l3": g.l3, "l4": g.l4, "l5": g.l5,
                             "zero_units": list(g.zero_units), "units_per_rad": list(g.units_per_rad)},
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
    calibration, fitted without the compliance)."""
    c = parameters.get("compliance")
    if not isinstance(c, dict) or "c_rr_mm_per_n" not in c or "sigma" not in parameters:
        return None
    return Compliance(c["c_rr_mm_per_n"] * 1e-3, c["c_rt_mm_per_n"] * 1e-3, c["c_tt_mm_per_n"] * 1e-3,
                      samples=int(c.get("samples", 0)))


def geometry_from_parameters(parameters: dict, nominal: ArmGeometry) -> ArmGeometry:
    """The calibrated geometry stored by `Calibration.parameters` (joint limits from nominal)."""
    g = parameters["geometry"]
    return replace(nominal, l1=g["l1"], l2=g["l2"], l3=g["l3"], l4=g["l4"], l5=g["l5"],
                   zero_units=tuple(g["zero_units"]), units_per_rad=tuple(g["units_per_rad"]))


def _residuals(z: np.ndarray, q: np.ndarray, deflection_xy: np.ndarray, nominal: ArmGeometry,
               path: LineString) -> np.ndarray:
    """Signed distances [m] for scaled parameters z (PARAMETERS, then the NUISANCE factors)."""
    k = len(PARAMETERS)
    p = measured_xy(q, nominal, perturbed(nominal, z[:k] * PRIOR_SCALE))
    from forcetrace.evaluation.metrics import signed_errors_m  # the fit reads the truth, the tracer does not

    return signed_errors_m(p - _scaled_radially(deflection_xy, p, 1.0 + z[k:] * COMPLIANCE_SCALE_PRIOR), path)


def _scaled_radially(v_xy: np.ndarray, p_xy: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """Vectors v (n, 2) with their radial and tangential parts (about the waist axis, at p)
    scaled by factors (2,)."""
    radial = p_xy / np.linalg.norm(p_xy, axis=1, keepdims=True)
    along = np.einsum("ij,ij->i", v_xy, radial)[:, None] * radial
    return factors[0] * along + factors[1] * (v_xy - along)


def calibrate(q_sensor_rad: np.ndarray, deflection_xy_m: np.ndarray, *, outline_base: Polygon,
              probe_radius_m: float, nominal: ArmGeometry, noise_m: float = 2e-5,
              iterations: int = 12, tol: float = 1e-4) -> Calibration:
    """Fit PARAMETERS so the compensated reference points lie on the known probe-centre path.

    Minimises sum(r_i^2) / noise^2 + |x / PRIOR_SCALE|^2 + (a / COMPLIANCE_SCALE_PRIOR)^2 by
    Gauss-Newton with a forward-difference Jacobian; r_i is the signed distance of point i to the
    true path with the deflection's radial and tangential parts scaled by (1 + a_r), (1 + a_t).
    These nuisance factors take up the error of the reference run's own stiffness estimate (an
    offset along the normals, larger on the faces it is larger for), which the kinematic
    parameters would otherwise mimic by scaling the shape; they are not transferred.

    Args:
        q_sensor_rad: Joint sensor angles of the reference trace, shape (n, 5) [rad].
        deflection_xy_m: Compliance deflection C F of each point, shape (n, 2) [m] (subtracted).
        outline_base: The reference shape's true outline in the base frame [m].
        probe_radius_m: Probe tip radius [m].
        nominal: The controller's nominal geometry.
        noise_m: Expected point noise [m] (weighs the data against the prior).
        iterations: Most Gauss-Newton steps.
        tol: Stop when the step (in prior units) is smaller than this.

    Raises:
        CalibrationError: fewer points than twice the parameters.
    """
    q = np.asarray(q_sensor_rad, float)
    if len(q) < 2 * len(PARAMETERS):
        raise CalibrationError(f"{len(q)} reference points; need at least {2 * len(PARAMETERS)}")
    from forcetrace.evaluation.metrics import probe_centre_path  # calibration on a known artefact

    path = probe_centre_path(outline_base, probe_radius_m)
    z = np.zeros(len(PARAMETERS) + len(NUISANCE))
    before = _residuals(z, q, deflection_xy_m, nominal, path)
    for it in range(1, iterations + 1):
        r = _residuals(z, q, deflection_xy_m, nominal, path)
        jac = np.column_stack([(_residuals(z + 1e-3 * e, q, deflection_xy_m, nominal, path) - r) / 1e-3
                               for e in np.eye(len(z))])
        a = np.vstack([jac / noise_m, np.eye(len(z))])
        b = np.concatenate([-r / noise_m, -z])
        dz, *_ = np.linalg.lstsq(a, b, rcond=None)
        z = z + dz
        if np.max(np.abs(dz)) < tol:
            break
    x = z[:len(PARAMETERS)] * PRIOR_SCALE
    after = _residuals(z, q, deflection_xy_m, nominal, path)
    factors = 1.0 + z[len(PARAMETERS):] * COMPLIANCE_SCALE_PRIOR
    return Calibration(geometry=perturbed(nominal, x), x=x, residual_mm=_rms_mm(after),
                       residual_before_mm=_rms_mm(before), points=len(q), iterations=it,
                       extra={f"{name}_factor": float(f) for name, f in zip(NUISANCE, factors)})


def _rms_mm(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2)) * 1e3)


COMPLIANCE_PARAMETERS = ("c_rr", "c_rt", "c_tt")
"""The secant tip compliance in the radial frame [m/N], identified jointly with the geometry."""


def calibrate_with_compliance(q_sensor_rad: np.ndarray, f_xy_n: np.ndarray, *, outline_base: Polygon,
                              probe_radius_m: float, nominal: ArmGeometry, prior: Compliance,
                              prior_rel: float = 0.3, noise_m: float = 2e-5, iterations: int = 15,
                              tol: float = 1e-4) -> Calibration:
    """Fit PARAMETERS and the tip compliance together, from a reference traced at several forces.

    The point i is compensated as p_i - C(theta1_i) F_i with C the constant radial-frame
    compliance (c_rr, c_rt, c_tt); its signed distance to the known probe-centre path is the
    residual. At one force level a radial compliance error is a radial offset that l2, l3 and
    the zeros mimic; with the force varied (the reference traced at two desired forces) the
    deflection changes while the kinematics does not, so the two separate. C found here is the
    secant compliance from a set point to where the ball's contact path lies (drives, probe and
    the contact's own penetration), exactly what the compensation needs, unlike an incremental
    stiffness from probe moves (whose commanded moves are off by the controller's rounding and
    the servo's dead band).

    Args:
        q_sensor_rad: Joint sensor angles of the reference points, shape (n, 5) [rad].
        f_xy_n: Force of the probe on the object at each point, shape (n, 2), [N] base frame.
        outline_base: The reference shape's true outline in the base frame [m].
        probe_radius_m: Probe tip radius [m].
        nominal: The controller's nominal geometry.
        prior: Compliance the run's probe moves gave: the prior mean.
        prior_rel: Prior tolerance of each compliance term, relative to (c_rr + c_tt) / 2.
        noise_m: Expected point noise [m].
        iterations: Most Gauss-Newton steps.
        tol: Stop when the step (in prior units) is smaller than this.

    Returns:
        The calibration; ``compliance`` holds the fitted C, ``sigma`` the 1-sigma uncertainty of
        every parameter (PARAMETERS in their units, compliances [m/N]) from the Gauss-Newton
        normal matrix scaled by the residual.

    Raises:
        CalibrationError: fewer points than twice the parameters.
    """
    q, f = np.asarray(q_sensor_rad, float), np.asarray(f_xy_n, float)
    k = len(PARAMETERS)
    if len(q) < 2 * (k + 3):
        raise CalibrationError(f"{len(q)} reference points; need at least {2 * (k + 3)}")
    from forcetrace.evaluation.metrics import probe_centre_path, signed_errors_m  # a known artefact

    path = probe_centre_path(outline_base, probe_radius_m)
    c0 = np.array([prior.c_rr, prior.c_rt, prior.c_tt])
    c_scale = prior_rel * 0.5 * (prior.c_rr + prior.c_tt)

    def unpack(z: np.ndarray) -> tuple[ArmGeometry, Compliance]:
        c = c0 + z[k:] * c_scale
        return perturbed(nominal, z[:k] * PRIOR_SCALE), Compliance(float(c[0]), float(c[1]), float(c[2]))

    def residuals(z: np.ndarray) -> np.ndarray:
        geometry, compliance = unpack(z)
        p = measured_xy(q, nominal, geometry)
        theta1 = np.arctan2(p[:, 1], p[:, 0])
        return signed_errors_m(p - np.einsum("nij,nj->ni", compliance.matrix_base(theta1), f), path)

    z = np.zeros(k + 3)
    before = residuals(z)
    a = np.eye(k + 3)
    for it in range(1, iterations + 1):
        r = residuals(z)
        jac = np.column_stack([(residuals(z + 1e-3 * e) - r) / 1e-3 for e in np.eye(len(z))])
        a = np.vstack([jac / noise_m, np.eye(len(z))])
        dz, *_ = np.linalg.lstsq(a, np.concatenate([-r / noise_m, -z]), rcond=None)
        z = z + dz
        if np.max(np.abs(dz)) < tol:
            break
    after = residuals(z)
    geometry, compliance = unpack(z)
    scale = np.concatenate([PRIOR_SCALE, np.full(3, c_scale)])
    chi2 = max(float(np.mean((after / noise_m) ** 2)), 1.0)
    sigma = np.sqrt(np.diag(np.linalg.inv(a.T @ a)) * chi2) * scale
    fit = Calibration(geometry=geometry, x=z[:k] * PRIOR_SCALE, residual_mm=_rms_mm(after),
                      residual_before_mm=_rms_mm(before), points=len(q), iterations=it,
                      compliance=Compliance(compliance.c_rr, compliance.c_rt, compliance.c_tt,
                                            samples=len(q), rms_residual_n=float("nan")),
                      sigma=dict(zip(PARAMETERS + COMPLIANCE_PARAMETERS, (float(v) for v in sigma))))
    return fit
