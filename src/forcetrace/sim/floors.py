"""The workstation's floors: the best accuracy and the least time any tracer could reach on it.

Both follow from the numbers in `sim/profile.py` (and the nominal geometry at the tracing
reference pose x = 0.30 m, y = 0, z = 0.02 m); `benchmarks/compare.py` prints each run's ratio
to them.

Accuracy [mm rms]. Each point is one joint reading and one force reading. Two errors are left
that no model removes from one point:
  * force noise through the compensation: the point is corrected by C F, so the sensor's noise
    sigma_F per axis moves it by sigma_F c_n along the normal (c_n = n^T C n, the tip compliance
    along the normal: probe spring in series with the drive trains);
  * the encoder's resolution: the controller reports each joint to one count (1 / units_per_rad
    rad), so the tip is known to a uniform +-half count of every joint: 1 / sqrt(12) count rms,
    through each joint's lever (the waist's across the arm, the shoulder's, elbow's and wrist
    pitch's along it: their height above the ball).
Averaged over normal directions (radial and tangential equally). The first is the floor; the
second is a bound the simulated servo stays well inside (see Floors.encoder_mm).

Time [s] = per_mm_s x perimeter + fixed_s. Per recorded point a tracer needs at least one move
(its serial transfer, move_bytes at serial_bytes_per_s, plus the servo's motion time, simulated
from the profile's servo and drive numbers: `measure_move_s`) and one force
read (sensor_read_s); the longest step it may take where a concave corner can come is the one
after which meeting that corner leaves the force under the 20 oz bound:
s = sqrt(F_bound^2 - F^2) / k_t at the desired force F (adaptive.concave_bound_m with the stiffer,
tangential, stiffness). The fixed part is the setup at the envelope's longest moves (software zero
to SAFE, over and down beside the object, 40 mm a set point), the sensor bias and the approach
from the planned start (8 mm clear of the object) in 0.6 mm steps. It is the floor of a tracer
that takes the corner-safe step everywhere: one that anticipates corners and takes longer steps
on straight stretches can go under its per-mm part there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, forward, inverse
from forcetrace.sim.profile import Profile
from forcetrace.units import ozf_to_newtons

REFERENCE_POSE_M = (0.30, 0.0, 0.02)
"""The tracing reference pose the floors are evaluated at [m] (centre of the force table)."""


@dataclass(frozen=True)
class Floors:
    """The floors of one workstation (see module doc).

    Attributes:
        c_radial_mm_per_n, c_tangential_mm_per_n: Tip compliance at the reference pose [mm/N].
        force_noise_mm: sigma_F through the compliance, rms over normal directions [mm]: the
            accuracy floor of a tracer that reads the force once per point.
        encoder_mm: One count's uniform quantisation through the levers, rms [mm]: what the
            controller's report guarantees. The simulated servo's integral action parks each
            motor well inside its count (at rest the reading equals the set point and the
            motor is within about a tenth of a count of it), so this term is not reached.
        accuracy_mm: The accuracy floor: force_noise_mm.
        accuracy_bound_mm: force_noise_mm and encoder_mm in quadrature [mm rms].
        corner_step_mm: Longest step a concave corner allows [mm].
        per_point_s: One move (serial + motion) and one force read [s].
        per_mm_s: per_point_s / corner_step [s/mm].
        fixed_s: Setup, bias and approach [s].
    """

    c_radial_mm_per_n: float
    c_tangential_mm_per_n: float
    force_noise_mm: float
    encoder_mm: float
    accuracy_mm: float
    accuracy_bound_mm: float
    corner_step_mm: float
    per_point_s: float
    per_mm_s: float
    fixed_s: float

    def time_s(self, perimeter_mm: float) -> float:
        """The time floor of a trace of this perimeter [mm] [s]."""
        return self.fixed_s + self.per_mm_s * perimeter_mm

    def as_dict(self) -> dict:
        """JSON-ready figures."""
        return asdict(self)


def lever_arms_m(geometry: ArmGeometry, pose_m=REFERENCE_POSE_M) -> np.ndarray:
    """Lever of each of waist, shoulder, elbow, wrist pitch for a horizontal tip force [m].

    The waist turns the tip across the arm at its reach; the horizontal axes move it along the
    arm by their height above the ball.
    """
    p = np.asarray(pose_m, float)
    q = inverse(p, geometry)
    z_elbow = geometry.l1 + geometry.l2 * math.sin(float(q[1]))
    reach = float(np.hypot(*forward(q, geometry)[:2]))
    return np.array([reach, geometry.l1 - p[2], z_elbow - p[2], geometry.l5])


def compliance_mm_per_n(profile: Profile, geometry: ArmGeometry) -> tuple[float, float]:
    """Radial and tangential tip compliance at the reference pose [mm/N] (eq 77 as a sum of
    springs: probe slide plus sum lever^2 / k over the drive trains)."""
    lever = lever_arms_m(geometry)
    k = np.asarray(profile.drive_stiffness_nm_per_rad[:4], float)
    probe = 1.0 / profile.probe_stiffness_n_per_m if profile.probe == "compliant" else 0.0
    radial = probe + float(np.sum(lever[1:] ** 2 / k[1:]))
    tangential = probe + float(lever[0] ** 2 / k[0])
    return radial * 1e3, tangential * 1e3


def accuracy_floor_mm(profile: Profile, geometry: ArmGeometry) -> tuple[float, float]:
    """(force-noise term, encoder term) [mm rms], see module doc."""
    c_r, c_t = compliance_mm_per_n(profile, geometry)
    force = profile.force_noise_n * math.sqrt((c_r**2 + c_t**2) / 2.0)
    lever = lever_arms_m(geometry)
    count_m = lever / np.asarray(geometry.units_per_rad[:4], float) / math.sqrt(12.0)
    radial, tangential = float(np.linalg.norm(count_m[1:])), float(count_m[0])
    encoder = math.sqrt((radial**2 + tangential**2) / 2.0) * 1e3
    return force, encoder


def floors(profile: Profile, geometry: ArmGeometry, *, move_step_s: float, move_setup_s: float,
           setup_moves: int, f_desired_oz: float = 10.0, f_bound_oz: float = 19.5,
           approach_m: float = 0.008, approach_step_m: float = 0.0006) -> Floors:
    """The floors of a workstation.

    Args:
        profile: The workstation's numbers.
        geometry: The nominal geometry.
        move_step_s: Time of one tracing step's move, serial transfer and servo motion [s]
            (`measure_move_s`).
        move_setup_s: The same for one longest setup move [s].
        setup_moves: Set points the setup needs at the envelope's longest moves.
        f_desired_oz, f_bound_oz: Contact force held and the bound at a concave corner [oz].
        approach_m, approach_step_m: Approach distance and step [m].
    """
    c_r, c_t = compliance_mm_per_n(profile, geometry)
    force_mm, encoder_mm = accuracy_floor_mm(profile, geometry)
    f, f_bound = float(ozf_to_newtons(f_desired_oz)), float(ozf_to_newtons(f_bound_oz))
    corner_mm = math.sqrt(f_bound**2 - f**2) * c_t  # k_t = 1 / c_t, [N] x [mm/N]
    per_point = move_step_s + profile.sensor_read_s
    approach = math.ceil(approach_m / approach_step_m) * per_point
    setup = setup_moves * move_setup_s + profile.bias_samples * profile.sensor_read_s
    return Floors(c_radial_mm_per_n=c_r, c_tangential_mm_per_n=c_t, force_noise_mm=force_mm,
                  encoder_mm=encoder_mm, accuracy_mm=force_mm,
                  accuracy_bound_mm=math.hypot(force_mm, encoder_mm),
                  corner_step_mm=corner_mm, per_point_s=per_point, per_mm_s=per_point / corner_mm,
                  fixed_s=setup + approach)


def setup_moves(geometry: ArmGeometry, *, safe_m, start_m, max_step_m: float = 0.040) -> int:
    """Set points from the software zero to SAFE (joint space), over to above the start and down
    to it, none moving the tip more than max_step_m [m]."""
    q0 = np.zeros(5)
    q_safe = inverse(np.asarray(safe_m, float), geometry)
    path = q0 + np.outer(np.linspace(0.0, 1.0, 200), q_safe - q0)
    tip = forward(path, geometry)
    to_safe = math.ceil(float(np.sum(np.linalg.norm(np.diff(tip, axis=0), axis=1))) / max_step_m)
    safe, start = np.asarray(safe_m, float), np.asarray(start_m, float)
    above = np.array([start[0], start[1], safe[2]])
    over = math.ceil(float(np.linalg.norm(above - safe)) / max_step_m)
    down = math.ceil(float(np.linalg.norm(start - above)) / max_step_m)
    return to_safe + over + down


def measure_move_s(arm, clock, geometry: ArmGeometry, *, step_m: float,
                   pose_m=(0.24, 0.0, 0.02), repeats: int = 3) -> float:
    """Mean time of a move of step_m [m] across the arm at a free pose, serial transfer and
    servo motion, round trips [s]. Moves the arm: use a fresh workstation."""
    from forcetrace.arm.paths import joint_path

    p = np.asarray(pose_m, float)
    q_above = inverse(np.array([p[0], p[1], p[2] + 0.07]), geometry)
    for q in np.vstack([joint_path(arm.joints(), q_above), joint_path(q_above, inverse(p, geometry))]):
        arm.move(q)
    times = []
    for _ in range(repeats):
        for target in (p + np.array([0.0, step_m, 0.0]), p):
            t0 = clock.now()
            arm.move(inverse(target, geometry))
            times.append(clock.now() - t0)
    return float(np.mean(times))
