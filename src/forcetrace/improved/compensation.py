"""Compliance and probe-radius compensation of recorded points (beyond the paper).

The paper names the error ("the shrinking of the object ... caused by the compliance of the probe
and the robot arm joints", section 4) and the remedy ("This position must be compensated for",
section 3, Record Position) but does not compensate. Here:

* The tip stiffness is estimated from the run's own data, never from the simulator: at a
  contact the wall stops the ball along its normal n, so a commanded move dn along n of the
  (rigid) set point raises the normal force by about dn n^T K n (eq 77 read as a stiffness
  matrix K = C^-1, probe and drives in series). Least squares over such probe moves at several
  normal directions gives K, symmetric, in the arm's *radial frame* (radial = from the waist axis to the tip,
  tangential = across it), because the drive compliance is radial/tangential (section 4:
  "three joints along the arm ... much more compliance in x than along the y-axis").
* Each recorded set-point position p (where the tip would be with rigid drives and probe) is
  corrected to the probe centre p - C F - b tanh(F_r / BACKLASH_FORCE_N) e_r, F the measured
  force on the object. The last term is the free play of the shoulder and elbow gears
  (backlash): a contact takes the play up in the direction of its force, so the ball sits a
  fixed distance b further back along the radial direction e_r whichever the force's size, on
  the side the radial force F_r points to. A linear compliance cannot represent it (it does not
  grow with the force); it matters only where the force has a radial part, which is where the
  radial direction lies along the contact normal. b is identified by the calibration
  (`forcetrace.improved.calibration.calibrate_with_compliance`); the probe moves cannot see it
  (they measure the slope, not the offset).
* The object's outline is the compensated probe-centre path offset inwards by the probe radius
  (`forcetrace.shapes.implied_outline.object_outline`, which any contour's outline uses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrace.errors import ForcetraceError


BACKLASH_FORCE_N = 0.3
"""Radial force [N] over which the backlash offset turns from one side of the play to the other
(the width of the tanh): the play is taken up once the contact's torque about the shoulder and
elbow beats the gear friction, a fraction of a newton at the tip; the trace's 2-3 N contact holds
it firmly to one side. Chosen here, not taken from the simulator."""


class CompensationError(ForcetraceError):
    """Too little or degenerate data to estimate the tip compliance."""


@dataclass(frozen=True)
class ProbeSample:
    """One probe move at a contact.

    Attributes:
        normal_xy: Unit contact normal (into the object), shape (2,), base frame.
        dp_xy_m: Commanded set-point change, shape (2,), in [m] in the base frame.
        df_xy_n: Measured force change, shape (2,), in [N] in the base frame.
        theta1_rad: Waist angle at the contact [rad] (orients the radial frame).
        reversal: The move reversed the previous (normal) move's direction. A position servo
            that stops once within half a controller unit of its set point stops short of it,
            on the side it came from; reversing loses about twice that at the tip, so a
            reversal move changes the force by b less than K predicts (b fitted, [N]).
    """

    normal_xy: np.ndarray
    dp_xy_m: np.ndarray
    df_xy_n: np.ndarray
    theta1_rad: float
    reversal: bool = False


@dataclass(frozen=True)
class Compliance:
    """Tip compliance, symmetric 2x2, in the radial frame [m/N].

    Attributes:
        c_rr: Radial compliance [m/N].
        c_rt: Radial-tangential coupling [m/N].
        c_tt: Tangential compliance [m/N].
        samples: Probe moves it was fitted from.
        rms_residual_n: RMS residual of the fit, normal force [N].
        isotropic: The fit fell back to one stiffness for all directions.
        backlash_m: Half the radial free play at the tip, b [m]: the ball sits b further back
            along the radial direction on the side the radial force points to (0: none).
        c_rr_per_m, c_tt_per_m: Change of c_rr and c_tt per metre of radius away from
            radius_ref_m [m/N per m] (0: the same C everywhere). A drive's compliance reaches
            the tip through its lever, and the levers change with the radius: the elbow's (its
            height above the ball) shrinks as the arm reaches out, the waist's (the radius
            itself) grows, a few per cent across a part.
        radius_ref_m: The radius at which C is (c_rr, c_rt, c_tt) [m] (the calibration
            reference's mean radius).
    """

    c_rr: float
    c_rt: float
    c_tt: float
    samples: int = 0
    rms_residual_n: float = float("nan")
    isotropic: bool = False
    backlash_m: float = 0.0
    c_rr_per_m: float = 0.0
    c_tt_per_m: float = 0.0
    radius_ref_m: float = 0.30

    def matrix_base(self, theta1_rad) -> np.ndarray:
        """C in the base frame at waist angle(s) theta1, shape (..., 2, 2), [m/N]."""
        c, s = np.cos(theta1_rad), np.sin(theta1_rad)
        rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
        local = np.array([[self.c_rr, self.c_rt], [self.c_rt, self.c_tt]])
        return rot @ local @ np.swapaxes(rot, -1, -2)

    def deflection_base(self, f_xy_n: np.ndarray, p_xy_m: np.ndarray) -> np.ndarray:
        """Where the ball sits back from the rigid set point under forces F: C(r) F plus the
        backlash's b tanh(F_r / BACKLASH_FORCE_N) e_r, with C(r) the radial-frame compliance
        at the point's radius r (c_rr and c_tt changed by their per-metre slopes).

        Args:
            f_xy_n: Forces of the probe on the object, shape (n, 2), in [N] in the base frame.
            p_xy_m: The (rigid-arm) points, shape (n, 2), in [m] in the base frame (their waist
                angle orients the radial frame, their radius sets C(r)).

        Returns:
            Deflections, shape (n, 2), in [m] in the base frame (subtract from the set point).
        """
        f, p = np.asarray(f_xy_n, float), np.asarray(p_xy_m, float)
        theta1 = np.arctan2(p[:, 1], p[:, 0])
        dr = np.hypot(p[:, 0], p[:, 1]) - self.radius_ref_m
        radial = np.stack([np.cos(theta1), np.sin(theta1)], axis=-1)
        across = np.stack([-np.sin(theta1), np.cos(theta1)], axis=-1)
        f_r, f_t = np.einsum("ni,ni->n", f, radial), np.einsum("ni,ni->n", f, across)
        along_r = ((self.c_rr + self.c_rr_per_m * dr) * f_r + self.c_rt * f_t
                   + self.backlash_m * np.tanh(f_r / BACKLASH_FORCE_N))
        along_t = self.c_rt * f_r + (self.c_tt + self.c_tt_per_m * dr) * f_t
        return along_r[:, None] * radial + along_t[:, None] * across

    def along(self, normal_xy: np.ndarray, theta1_rad: float) -> float:
        """Compliance n^T C n seen along a unit normal (2,) [m/N]."""
        n = np.asarray(normal_xy, float)
        return float(n @ self.matrix_base(theta1_rad) @ n)

    def stiffness_max_n_per_m(self) -> float:
        """The largest stiffness over all directions, 1 / smallest eigenvalue [N/m]."""
        return float(1.0 / np.linalg.eigvalsh([[self.c_rr, self.c_rt], [self.c_rt, self.c_tt]])[0])

    @classmethod
    def from_dict(cls, figures: dict) -> Compliance:
        """The compliance `as_dict` wrote (compliances in [mm/N])."""
        return cls(figures["c_rr_mm_per_n"] * 1e-3, figures["c_rt_mm_per_n"] * 1e-3,
                   figures["c_tt_mm_per_n"] * 1e-3, samples=int(figures.get("samples", 0)))

    def stiffer(self, other: Compliance | None) -> Compliance:
        """The less compliant of the two radially and tangentially (this one's coupling):
        the compliance a force bound must assume when two estimates disagree."""
        if other is None:
            return self
        c_rr, c_tt = min(self.c_rr, other.c_rr), min(self.c_tt, other.c_tt)
        if c_rr * c_tt <= self.c_rt**2:
            return self
        return Compliance(c_rr, self.c_rt, c_tt, samples=self.samples)

    def as_dict(self) -> dict:
        """JSON-ready figures: compliances [mm/N] and stiffnesses [N/mm]."""
        return {"c_rr_mm_per_n": self.c_rr * 1e3, "c_rt_mm_per_n": self.c_rt * 1e3,
                "c_tt_mm_per_n": self.c_tt * 1e3, "k_radial_n_per_mm": 1e-3 / self.c_rr,
                "k_tangential_n_per_mm": 1e-3 / self.c_tt, "samples": self.samples,
                "rms_residual_n": self.rms_residual_n, "isotropic": self.isotropic,
                "backlash_mm": self.backlash_m * 1e3, "c_rr_mm_per_n_per_m": self.c_rr_per_m * 1e3,
                "c_tt_mm_per_n_per_m": self.c_tt_per_m * 1e3, "radius_ref_m": self.radius_ref_m}


def _radial(v: np.ndarray, theta1: np.ndarray) -> np.ndarray:
    """Base-frame xy vectors (n, 2) into the radial frame at theta1 (n,)."""
    c, s = np.cos(theta1), np.sin(theta1)
    return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]])


def fit_compliance(samples: list[ProbeSample], *, isotropy_weight: float = 0.4,
                   coupling_weight: float = 1.0, min_anisotropic: int = 24) -> Compliance:
    """Least-squares tip stiffness from probe moves, returned as the compliance C = K^-1.

    A move dn along the normal n of a wall that holds the ball raises the normal force by
    n . dF = dn n^T K n (eq 77: F = K dx), exactly if the ball sticks and within 1 % for the
    arm's anisotropy if it slides (then the slope is 1 / n^T C n). The unknowns k_rr, k_rt, k_tt
    (radial frame) enter linearly with the commanded dn as exact regressors, so the sensor noise
    is only in the response and the fit is unbiased. Ridges pull k_rr toward k_tt (weakly) and
    k_rt toward 0 (more firmly), so probes along a single direction give an isotropic estimate
    instead of an undetermined one. Weights are relative to the RMS commanded move (0.4: a
    30 % anisotropy costs about as much as the sensor noise of one sample). If the data still
    give a stiffness that is not positive definite (few, noisy samples), the isotropic model
    k = sum(dn dF_n) / sum(dn^2) is fitted instead and ``isotropic`` says so.

    Args:
        samples: Probe moves (at least one, with a commanded move along the normal).
        isotropy_weight: Ridge weight on k_rr - k_tt.
        coupling_weight: Ridge weight on k_rt.
        min_anisotropic: Fewer samples than this fit the isotropic model (one sample's force
            change is only known to about 20 % through sensor noise and servo resolution, too
            little to split three stiffnesses).

    Raises:
        CompensationError: no samples, no move along the normals, or a fit that is not a stiffness.
    """
    if not samples:
        raise CompensationError("no probe moves to estimate the tip compliance from; need >= 1")
    normal = np.array([s.normal_xy for s in samples])
    n = _radial(normal, np.array([s.theta1_rad for s in samples]))
    dn = np.einsum("ij,ij->i", normal, np.array([s.dp_xy_m for s in samples]))
    y = np.einsum("ij,ij->i", normal, np.array([s.df_xy_n for s in samples]))
    lost = -np.sign(dn) * np.array([float(s.reversal) for s in samples])
    if len(samples) < min_anisotropic:
        return _isotropic(dn, y, lost)
    a = np.column_stack([dn[:, None] * np.column_stack([n[:, 0] ** 2, 2 * n[:, 0] * n[:, 1], n[:, 1] ** 2]),
                         lost])
    scale = float(np.sqrt(np.mean(dn**2)))
    if scale < 1e-9:
        raise CompensationError("the probe moves had no component along the normal; nothing to fit")
    w, v = isotropy_weight * scale, coupling_weight * scale
    ridge = np.array([[0.0, v, 0.0, 0.0], [w, 0.0, -w, 0.0]])
    if not lost.any():
        a, ridge = a[:, :3], ridge[:, :3]
    k, *_ = np.linalg.lstsq(np.vstack([a, ridge]), np.concatenate([y, [0.0, 0.0]]), rcond=None)
    stiffness = np.array([[k[0], k[1]], [k[1], k[2]]])
    if np.linalg.eigvalsh(stiffness)[0] <= 0.0:
        return _isotropic(dn, y, lost)
    c = np.linalg.inv(stiffness)
    residual = float(np.sqrt(np.mean((a @ k - y) ** 2)))
    return Compliance(float(c[0, 0]), float(c[0, 1]), float(c[1, 1]), len(samples), residual)


def _isotropic(dn: np.ndarray, y: np.ndarray, lost: np.ndarray) -> Compliance:
    """One stiffness for all directions (and the reversal loss): y = k dn + b lost."""
    a = np.column_stack([dn, lost]) if lost.any() else dn[:, None]
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    k = float(coef[0])
    if k <= 0.0:
        raise CompensationError(f"the probe moves gave a stiffness of {k * 1e-3:.2f} N/mm; need > 0")
    residual = float(np.sqrt(np.mean((a @ coef - y) ** 2)))
    return Compliance(1.0 / k, 0.0, 1.0 / k, len(dn), residual, isotropic=True)


def compensate(p_xy_m: np.ndarray, f_xy_n: np.ndarray, compliance: Compliance) -> np.ndarray:
    """Probe-centre positions from set-point positions and forces: p - C(r) F less the backlash
    offset (`Compliance.deflection_base`).

    Args:
        p_xy_m: Recorded (rigid-arm) positions, shape (n, 2), in [m] in the base frame.
        f_xy_n: Forces of the probe on the object, shape (n, 2), in [N] in the base frame.
        compliance: The estimated tip compliance.

    Returns:
        Compensated probe-centre positions, shape (n, 2), in [m].
    """
    p = np.asarray(p_xy_m, float)
    return p - compliance.deflection_base(f_xy_n, p)
