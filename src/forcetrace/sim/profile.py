"""Every number of the simulated workstation in one place: named, seedable profiles.

A `Profile` holds the physical and timing parameters of the MuJoCo workstation. Two are named:

* ``ideal``: no sensor noise, no parametric error, drive trains five times stiffer than the
  paper's arm, and the compliant probe the paper's steps were designed for (the paper profile's
  8 N/mm spring, see ``probe_stiffness_n_per_m``). A correct tracer must be accurate to a few
  tenths of a mm here (the uncompensated shrink under the 10-15 oz band is about 0.5 mm).
* ``paper``: the 1987 workstation as the paper describes it: sensor noise, compliant drives
  (more compliance radially, x, than tangentially, y), seeded parametric errors in link lengths,
  zero offsets and gear ratios.

Per-joint tuples are ordered waist, shoulder, elbow, wrist pitch, wrist roll. The figures in the
comments (tip stiffness, time constants) are for the default geometry at the tracing reference
pose x = 0.30 m, y = 0, z = 0.02 m and are measured by ``benchmarks/sim.py`` and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from forcetrace.errors import UsageError
from forcetrace.units import NEWTONS_PER_OZF

_DEG = 0.017453292519943295
_INCH_M = 0.0254

PROBE_KINDS = ("compliant", "stiff")
"""Probe kinds: a ball on two sprung slides (compliant) or a ball rigid on the tool (stiff)."""


@dataclass(frozen=True)
class Profile:
    """The workstation's numbers, each with its unit and why it is plausible.

    Attributes:
        name: Profile name.
        timestep_s: Physics step [s]. 1 ms with MuJoCo's "discrete" integrator (joint springs
            and dampers implicit: M + hD + h^2 K), stable for the stiff drive trains on light
            links and for the probe slide (8 N/mm on 20 g: 630 rad/s).
        control_period_s: The joint controller's update period [s] (integral action, settle
            checks); 5 ms = 200 Hz, typical of a 1980s microprocessor servo.
        link_mass_kg: Turret, upper arm, forearm, wrist, tool [kg]: a small table-top arm
            (the NNK arm weighs a few kg in all).
        probe_mass_kg: The sprung probe carriage with its ball [kg].
        armature_kg_m2: Motor rotor inertia reflected through the gear (rotor ~1e-6 kg m^2
            times a ratio of ~150-200 squared) [kg m^2].
        servo_kp_nm_per_rad: Position gain of each joint servo [N m/rad].
        servo_kv_nms_per_rad: Velocity (damping) gain of each servo [N m s/rad]; with the
            link inertia the step response is slightly underdamped, so its decay time
            (2 I / damping) follows the joint's effective inertia (paper, section 4 (ii)).
        servo_integral_time_s: Integral time of the servo [s]: drives the steady position error
            to zero ("will not accept a new set point until the position error is zero").
        back_emf_nms_per_rad: Motor back-EMF and gear viscous friction on the motor side
            [N m s/rad]; with the torque limit it caps the joint speed (limit / this).
        jam_force_n: F_jam_max [N]: horizontal tip force at which a motor saturates (40 ozf,
            2.7 times the paper's F_jam of 15 oz which it chose "considerably less" than this).
        jam_margin: Torque limit of each joint as a multiple of jam_force_n times the joint's
            largest lever arm over the tracing workspace (x 0.22-0.38 m at z = 0.02 m). The
            waist and shoulder (margin 1.0) jam first: tangentially at the far edge, radially
            everywhere at that height. The wrist roll carries no lever (the ball is on its
            axis); its limit is roll_torque_limit_nm.
        roll_torque_limit_nm: Torque limit of the wrist roll motor [N m].
        drive_stiffness_nm_per_rad: Torsional stiffness of each drive train between motor and
            link (gear and shaft wind-up) [N m/rad]. Ideal: tip about 195 N/mm radially; paper
            (a fifth): about 39 N/mm radially and 111 N/mm tangentially (k_waist / R^2) at the
            reference pose; the wrist roll's only turns the probe about its own axis.
        drive_damping_nms_per_rad: Structural damping of each drive train [N m s/rad].
        backlash_rad: Free play between motor and link per joint [rad]; 0 = none (default).
        probe: "compliant" or "stiff" (PROBE_KINDS).
        probe_radius_m: Radius of the probe's round tip [m].
        probe_stiffness_n_per_m: Spring of the compliant probe along each of its two slides
            [N/m]: 8 N/mm, the stiffness the paper's fixed steps allow (eqs 76-77: a move dx
            changes the force by K dx). In series with the drive trains the tip is at most
            K = 7.7 N/mm (ideal) or 6-7.5 N/mm (paper), so the 0.6 mm approach step past a
            first touch just under F_contact_min (5 oz) ends below 22 oz, a 0.4 mm right-angle
            step head-on into an inner corner's second wall from F_jam (15 oz) below the 27 oz
            watchdog (K dr <= 12 oz needs K <= 8.3 N/mm), and one band correction (0.06 mm)
            changes the force by under 2 oz, well inside the 5 oz band (no chatter). The ideal
            profile had a 20 N/mm probe (18 N/mm at the tip): its first touch on an oblique face
            and its inner corners went past the watchdog on parts like gears, crosses and stars.
        probe_damping_ns_per_m: Damping of the probe slides [N s/m] (about critical on 20 g).
        friction: Coulomb friction between ball and object (polished steel ball on acrylic,
            lubricated).
        contact_timeconst_s: MuJoCo contact solref time constant [s] (twice the time step).
        contact_solimp: MuJoCo contact solimp (dmin, dmax, width [m]): the impedance rises
            from 0.9 at first touch to 0.995 at 0.05 mm. The soft start puts the resting
            penetration at about 0.015 mm at 12 oz (under 0.02 mm at 15 oz) instead of about
            1 um, so the few-micrometre drift of a sliding ball does not open the contact for
            a step (during which the probe spring would fling the 20 g ball 0.05 mm
            into the wall). The contact adds about 5 % to the compliant probe's compliance.
        noslip_iterations: MuJoCo noslip post-solver iterations. Soft friction lets a ball
            that starts to slide creep off the wall along the normal (MuJoCo's soft contact
            model); leaving the l-notch's inner corner, that opened the contact and the ball
            fell 0.06 mm into the other wall. Five noslip iterations suppress the creep.
        plate_mass_kg: The force table's top plate with its fixture [kg]: its weight is the
            sensor bias, with the object's.
        plate_half_size_m: Half sizes of the table plate (x, y, z) [m].
        object_density_kg_m3: Density of the traced prisms (acrylic, 1190 kg/m^3).
        force_noise_n: Standard deviation of the force noise per axis [N] (0.25 ozf: the paper
            set F_contact_min = 5 oz "sufficiently high to keep sensor noise from falsely
            causing a valid contact").
        torque_noise_nm: Standard deviation of the torque noise per axis [N m] (0.25 ozf in).
        force_lsb_n: One force count [N]: 0.01 ozf, int16 full scale +-327 ozf.
        torque_lsb_nm: One torque count [N m]: 0.01 ozf in, full scale +-327 ozf in.
        bias_samples: Readings averaged by ForceSensor.bias().
        sensor_read_s: Time of one force reading [s]: the force controller's output filter
            settling after the arm has stopped (about 25 ms) plus the parallel-port transfer.
            A reading taken sooner would still carry the motion's transient.
        length_sigma_m: Standard deviation of the true link lengths about the nominal ones
            [m] (measured "using a steel ruler": paper 0.1 mm).
        zero_sigma_units: Standard deviation of the true joint zero offsets [controller units]
            (paper 1.5 units = 0.015 deg, about 0.08 mm at the tip: zeros "inaccurately measured").
        gear_sigma_rel: Relative standard deviation of the true gear ratios (units per rad)
            ("taken for granted from the operator's manual": paper 0.015 %).
            The paper profile's three sigmas are chosen so that the parametric error (about
            0.05-0.35 mm at the tip over seeds 0-11) stays below the compliance shrink (about
            0.55-0.75 mm at 10-15 oz) and the two together mostly stay under the 1 mm
            coverage tolerance of the metrics (11 of seeds 0-11 on the square).
        eccentricity_sigma_units: Standard deviation of each joint's gear eccentricity, the
            amplitude of its once-per-revolution output error [controller units] (0 = none).
        eccentric_stage_turns: Turns of each joint's eccentric gear stage per turn of the
            joint (waist to wrist roll); the error has this many periods per joint turn.
        serial_bytes_per_s: Robot controller serial line throughput [bytes/s] (9600 baud, 10
            bits a byte).
        move_bytes: Bytes of a move command and of its reply (five signed joint set points
            and framing; "done" when the motion has stopped).
        joints_bytes: Bytes of a joint-read request and of its reply.
        settle_speed_rad_s: The controller's "at rest" threshold on every joint speed, motor
            and link side [rad/s] (0.3 mm/s at 0.3 m reach).
        settle_speed_m_s: The same threshold on the probe slides [m/s].
        motion_timeout_s: How long the controller waits for a joint to reach its set point
            beyond the nominal travel time before it declares a stall and locks up [s].
    """

    name: str = "ideal"
    timestep_s: float = 0.001
    control_period_s: float = 0.005
    link_mass_kg: tuple[float, ...] = (1.5, 1.0, 0.7, 0.3, 0.2)
    probe_mass_kg: float = 0.02
    armature_kg_m2: tuple[float, ...] = (0.04, 0.04, 0.02, 0.008, 0.004)
    servo_kp_nm_per_rad: tuple[float, ...] = (1500.0, 1500.0, 800.0, 300.0, 150.0)
    servo_kv_nms_per_rad: tuple[float, ...] = (12.0, 12.0, 6.0, 1.5, 0.8)
    servo_integral_time_s: float = 0.04
    back_emf_nms_per_rad: tuple[float, ...] = (6.0, 3.5, 8.0, 6.0, 1.0)
    jam_force_n: float = 40.0 * NEWTONS_PER_OZF
    jam_margin: tuple[float, ...] = (1.0, 1.0, 1.5, 1.5, 0.0)
    roll_torque_limit_nm: float = 0.5
    drive_stiffness_nm_per_rad: tuple[float, ...] = (50000.0, 50000.0, 31000.0, 12500.0, 12500.0)
    drive_damping_nms_per_rad: tuple[float, ...] = (20.0, 20.0, 10.0, 3.0, 2.0)
    backlash_rad: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    probe: str = "compliant"
    probe_radius_m: float = 0.003
    probe_stiffness_n_per_m: float = 8000.0
    probe_damping_ns_per_m: float = 20.0
    friction: float = 0.1
    contact_timeconst_s: float = 0.002
    contact_solimp: tuple[float, float, float] = (0.9, 0.995, 5e-5)
    noslip_iterations: int = 5
    plate_mass_kg: float = 0.6
    plate_half_size_m: tuple[float, float, float] = (0.1, 0.1, 0.005)
    object_density_kg_m3: float = 1190.0
    force_noise_n: float = 0.0
    torque_noise_nm: float = 0.0
    force_lsb_n: float = 0.01 * NEWTONS_PER_OZF
    torque_lsb_nm: float = 0.01 * NEWTONS_PER_OZF * _INCH_M
    bias_samples: int = 16
    sensor_read_s: float = 0.03
    length_sigma_m: float = 0.0
    zero_sigma_units: float = 0.0
    gear_sigma_rel: float = 0.0
    eccentricity_sigma_units: float = 0.0
    eccentric_stage_turns: tuple[int, ...] = (24, 18, 18, 12, 12)
    serial_bytes_per_s: float = 960.0
    move_bytes: tuple[int, int] = (32, 30)
    joints_bytes: tuple[int, int] = (4, 32)
    settle_speed_rad_s: float = 1e-3
    settle_speed_m_s: float = 3e-4
    motion_timeout_s: float = 1.5

    @classmethod
    def named(cls, name: str) -> Profile:
        """The named profile `name` (one of PROFILE_NAMES).

        Raises:
            UsageError: an unknown name.
        """
        if name not in _NAMED:
            raise UsageError(f"unknown profile {name!r}; valid: {', '.join(PROFILE_NAMES)}")
        return _NAMED[name]

    def with_probe(self, probe: str | None) -> Profile:
        """This profile with the probe kind `probe` ("compliant" or "stiff"; None keeps it)."""
        if probe is None:
            return self
        if probe not in PROBE_KINDS:
            raise UsageError(f"unknown probe {probe!r}; valid: {', '.join(PROBE_KINDS)}")
        return replace(self, probe=probe)


IDEAL = Profile()

PAPER_FORCE_READ_S = 0.15
"""One force reading on the paper's workstation [s]: the Lord force controller's output filter
settling after the arm has come to rest. The paper chose its 5 oz contact threshold against
the sensor's noise; a 5 Hz output filter (time constant 32 ms) that keeps that noise down
settles to 1 % of a step in 4.6 time constants, 0.15 s, before the 68000 takes the six 16-bit
values from the parallel port (microseconds). A trace reads after every move; a retrace only
watches after every second point, so this, with the 9600-baud joint report a trace reads per
point, is most of what makes a retrace take about half the trace's time (paper, section 4).
A stated model, not a measured figure of the paper's sensor."""

PAPER_DRIVE_STIFFNESS_NM_PER_RAD = (4500.0, 2500.0, 1500.0, 110.0, 2500.0)
"""The paper arm's drive trains [N m/rad], waist to wrist roll. "There are three joints along the
arm in this direction, causing much more compliance in x than along the y-axis": the shoulder,
elbow and wrist-pitch drives (each a long gear train or belt to a small motor) give the tip
about 0.21 mm/N radially, the waist, alone across the arm, 0.02 mm/N tangentially. In series
with the 8 N/mm probe (0.125 mm/N) the tip is about 2.95 N/mm radially and 6.9 N/mm
tangentially at the reference pose: the radial compliance 2.3 times the tangential, so a trace
shrinks about twice as much in x as in y near the table centre, and no direction is stiffer than
the 8.3 N/mm the paper's fixed 0.6 mm approach step allows (eqs 76-77). With the stiff probe the
tip is about 4.7 N/mm radially and 50 N/mm tangentially: one 0.06 mm band correction changes
the force by about 3 N (11 oz) across the arm, more than the 5 oz band (it chatters, paper
section 4 (iii)) and less than the 12 oz from F_jam to the watchdog."""

PAPER_BACKLASH_RAD = (0.0, 2e-4, 2e-4, 0.0, 0.0)
"""Free play of the paper arm's shoulder and elbow gears [rad]: 0.01 degree each, about 0.1 mm
at the tip radially, "small" as the paper says of the distortion it causes."""

PAPER = replace(
    IDEAL,
    name="paper",
    drive_stiffness_nm_per_rad=PAPER_DRIVE_STIFFNESS_NM_PER_RAD,
    drive_damping_nms_per_rad=tuple(c / 2.2 for c in IDEAL.drive_damping_nms_per_rad),
    backlash_rad=PAPER_BACKLASH_RAD,
    # The same 8 N/mm probe as ideal (eqs 76-77); named here as well, so that the paper
    # profile's numbers never follow a change of ideal's.
    probe_stiffness_n_per_m=8000.0,
    probe_damping_ns_per_m=20.0,
    force_noise_n=0.25 * NEWTONS_PER_OZF,
    torque_noise_nm=0.25 * NEWTONS_PER_OZF * _INCH_M,
    sensor_read_s=PAPER_FORCE_READ_S,
    length_sigma_m=0.0001,
    zero_sigma_units=1.5,
    gear_sigma_rel=0.00015,
    # gear eccentricity: 2 units (0.02 degree, about 0.1 mm at the tip) of once-per-revolution
    # error of each joint's intermediate stage, the "nonlinear distortion in the radial
    # direction" the paper names beside lengths, zeros and gear ratios
    eccentricity_sigma_units=2.0,
)

_NAMED = {"ideal": IDEAL, "paper": PAPER}

PROFILE_NAMES = tuple(_NAMED)
"""Names accepted by Profile.named."""
