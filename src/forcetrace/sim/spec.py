"""The MuJoCo model of the workstation: the 5-joint arm with drive trains, the probe, the force table.

Frames: the MuJoCo world frame is the paper's base frame (x in front of the robot, y to its left,
z up, z = 0 the table top, origin under the waist axis). Every joint of the arm is a pair of
hinges on one body with the same axis: ``<name>_motor`` (the motor, rotor inertia as
``armature``, back-EMF as damping, driven by a position servo, read by the joint sensor) and
``<name>`` (the drive train's wind-up: a torsional spring and damper). The link angle is their
sum. With the ``<name>_motor`` angles at the paper's equation angles theta1..theta5 and no load,
the probe ball's centre (site ``probe_tip``) is at `forcetrace.arm.kinematics.forward` of them.

MuJoCo's "discrete" integrator treats the joint springs implicitly (stable at 1 ms), friction
uses the elliptic cone with noslip iterations (see `Profile` for why).

Only the probe ball collides (contype 1) and only the table plate and the object pieces accept it
(conaffinity 1): a handful of contacts per step at most.

The model is built as a `mujoco.MjSpec` (MuJoCo's own model-editing structure, one-to-one with
MJCF), never as text: a name (the shape's, which comes from a user's file) is a string field of
the spec and cannot add elements. `MjSpec.compile` gives the MjModel the simulator runs;
`MjSpec.to_xml` writes it as an MJCF file (``forcetrace model``) as built, numbers at full
precision, so the file reloads into the very same model.

The force table is a body fixed in the world carrying the object's convex pieces; the ``force``
and ``torque`` sensors sit on the site ``force_sensor`` under the plate, oriented as
``ForceSensor.R_base_sensor`` (sensor x along base y, y along base x, z down).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from forcetrace.arm.kinematics import ArmGeometry, inverse
from forcetrace.sim.profile import Profile

ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
"""Names of the five link-side arm hinges; the motor hinge of each is ``<name>_motor``."""

MOTOR_JOINTS = tuple(f"{name}_motor" for name in ARM_JOINTS)
"""Names of the five motor-side hinges (what the joint sensors read)."""

PROBE_SLIDES = ("probe_x", "probe_y")
"""Slide joints of the compliant probe (absent with the stiff probe)."""

TRACE_HEIGHT_M = 0.02
"""Height of the probe centre while tracing [m] (the object prisms are 0.04 m tall)."""

TRACE_REACH_M = (0.22, 0.38)
"""Radial reach of the tracing workspace [m] (the default table at x = 0.30 m, +-0.08 m)."""

_AXES = ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (0.0, -1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
"""Hinge axes in each body's frame: theta2..theta4 > 0 raise the arm (rotation about -y)."""

_LINK_RADIUS_M = (0.05, 0.025, 0.02, 0.018, 0.01)


def joint_levers_m(geometry: ArmGeometry) -> np.ndarray:
    """Largest lever arm of a horizontal tip force about each joint, over the tracing workspace.

    Evaluated on the x axis at `TRACE_REACH_M` and `TRACE_HEIGHT_M`: a tangential force F gives
    the waist F*R; a radial one gives each horizontal axis F times its height above the tip.

    Returns:
        Lever arms, shape (5,), in [m] (0 for the wrist roll: the ball is on its axis).
    """
    g = geometry
    levers = np.zeros(5)
    for reach in TRACE_REACH_M:
        q = inverse(np.array([[reach, 0.0, TRACE_HEIGHT_M]]), g)[0]
        elbow_z = g.l1 + g.l2 * np.sin(q[1])
        z = TRACE_HEIGHT_M
        here = np.abs([reach, g.l1 - z, elbow_z - z, g.l5, 0.0])
        levers = np.maximum(levers, here)
    return levers


def torque_limits_nm(profile: Profile, geometry: ArmGeometry) -> np.ndarray:
    """Motor torque limits [N m], shape (5,): jam_force_n x jam_margin x lever (roll: its own)."""
    limits = profile.jam_force_n * np.asarray(profile.jam_margin) * joint_levers_m(geometry)
    limits[4] = profile.roll_torque_limit_nm
    return limits


def workstation_spec(profile: Profile, geometry: ArmGeometry, pieces: list[np.ndarray], *,
                     height_m: float, table_origin_m: np.ndarray, object_mass_kg: float,
                     name: str = "forcetrace") -> mujoco.MjSpec:
    """The workstation's MuJoCo model specification (compile it with ``spec.compile()``).

    Args:
        profile: The workstation's numbers (probe kind included).
        geometry: The TRUE arm geometry (link lengths) the model is built from.
        pieces: The object's convex pieces, each shape (k, 2), CCW, in [m] in the table frame
            (none: an empty table).
        height_m: Height of the object prism [m].
        table_origin_m: Table frame origin in the base frame, shape (2,), in [m].
        object_mass_kg: Mass of the object [kg] (its weight is part of the sensor bias).
        name: Model name (any text: it is a string field, never markup).

    Returns:
        A fresh `mujoco.MjSpec` (each call builds a new one).
    """
    spec = mujoco.MjSpec()
    spec.modelname = str(name)
    _options(spec, profile)
    contact = _defaults(spec, profile)
    _assets(spec, pieces, height_m)
    world = spec.worldbody
    world.add_light(pos=[0.3, -0.5, 1.2], dir=[-0.2, 0.4, -1.0])
    world.add_camera(name="overview", pos=[0.95, -0.75, 0.6],
                     xyaxes=[0.62, 0.78, 0, -0.33, 0.26, 0.91])
    world.add_geom(name="bench", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.8, 0.8, 0.01],
                   pos=[0, 0, -0.03], material="floor")
    world.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.07, 0.015, 0],
                   pos=[0, 0, -0.015])
    _arm(world, profile, geometry, contact)
    _table(world, profile, pieces, height_m, table_origin_m, object_mass_kg, contact)
    _actuators(spec, profile, geometry)
    for sensor, kind in (("table_force", mujoco.mjtSensor.mjSENS_FORCE),
                         ("table_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=sensor, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="force_sensor")
    return spec


def _options(spec: mujoco.MjSpec, profile: Profile) -> None:
    """Compiler (radians, autolimits, no body fusing, how to save), solver, offscreen size."""
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.fusestatic = False
    # to_xml writes the spec as built (full-precision numbers, fromto, xyaxes), not MuJoCo's
    # compiled form at 6 digits: the file reloads into the very same model.
    spec.compiler.savecompiled = False
    spec.compiler.savecanonical = False
    spec.option.timestep = profile.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = profile.noslip_iterations
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960


def _defaults(spec: mujoco.MjSpec, profile: Profile) -> mujoco.MjsDefault:
    """No geom collides by default; class ``contact`` accepts the probe (returned)."""
    geom = spec.default.geom
    geom.contype, geom.conaffinity, geom.rgba = 0, 0, [0.75, 0.75, 0.8, 1]
    contact = spec.add_default("contact", spec.default)  # inherits the main class as it is now
    geom = contact.geom
    geom.conaffinity, geom.condim = 1, 3
    geom.friction = [profile.friction, 0.005, 0.0001]
    geom.solref = [profile.contact_timeconst_s, 1.0]
    solimp = list(profile.contact_solimp)
    geom.solimp[:len(solimp)] = solimp  # the rest keep MuJoCo's defaults
    return contact


def _assets(spec: mujoco.MjSpec, pieces: list[np.ndarray], height_m: float) -> None:
    """The bench's checker texture and material; one mesh per piece that is not a box."""
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                     rgb1=[0.35, 0.35, 0.38], rgb2=[0.3, 0.3, 0.33])
    floor = spec.add_material(name="floor", texrepeat=[8, 8])
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    for i, piece in enumerate(pieces):
        if not _is_box(piece):
            _piece_mesh(spec, i, piece, height_m)


def _joint_pair(body: mujoco.MjsBody, i: int, profile: Profile) -> None:
    """The motor hinge, optional backlash hinge and drive-train spring hinge of joint i."""
    name, axis = ARM_JOINTS[i], list(_AXES[i])
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    body.add_joint(name=f"{name}_motor", type=hinge, axis=axis,
                   armature=profile.armature_kg_m2[i], damping=profile.back_emf_nms_per_rad[i])
    play = profile.backlash_rad[i]
    if play > 0.0:
        # Free play: the link floats within +-play/2, held by gear friction (0.3 N m, under the
        # 0.6 N m a 3 N contact force makes about the shoulder, so a contact takes the play up;
        # 0.05 N m let the unloaded link rattle in the play and the arm never came to rest);
        # the output gear's own inertia keeps the three same-axis hinges' mass matrix regular.
        body.add_joint(name=f"{name}_play", type=hinge, axis=axis,
                       armature=0.1 * profile.armature_kg_m2[i],
                       damping=profile.drive_damping_nms_per_rad[i], frictionloss=0.3,
                       range=[-play / 2, play / 2], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       # the gear teeth meet hard: MuJoCo's default limit (solref 0.02 s) is a
                       # spring of a few N m/rad, softer than the drive train behind it
                       solref_limit=[2 * profile.timestep_s, 1.0],
                       solimp_limit=[0.99, 0.999, 1e-5, 0.5, 2.0])
    body.add_joint(name=name, type=hinge, axis=axis, stiffness=profile.drive_stiffness_nm_per_rad[i],
                   damping=profile.drive_damping_nms_per_rad[i])


def _arm(world: mujoco.MjsBody, profile: Profile, g: ArmGeometry, contact: mujoco.MjsDefault) -> None:
    """The arm's nested bodies: turret, upper arm, forearm, wrist, tool, probe."""
    m, r = profile.link_mass_kg, _LINK_RADIUS_M
    cylinder, capsule = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE
    turret = world.add_body(name="turret", gravcomp=1)
    _joint_pair(turret, 0, profile)
    turret.add_geom(name="turret", type=cylinder, size=[r[0], g.l1 / 2, 0], pos=[0, 0, g.l1 / 2],
                    mass=m[0])
    upper = turret.add_body(name="upper_arm", pos=[0, 0, g.l1], gravcomp=1)
    _joint_pair(upper, 1, profile)
    upper.add_geom(name="upper_arm", type=capsule, size=[r[1], 0, 0], fromto=[0, 0, 0, g.l2, 0, 0],
                   mass=m[1])
    forearm = upper.add_body(name="forearm", pos=[g.l2, 0, 0], gravcomp=1)
    _joint_pair(forearm, 2, profile)
    forearm.add_geom(name="forearm", type=capsule, size=[r[2], 0, 0], fromto=[0, 0, 0, g.l3, 0, 0],
                     mass=m[2])
    wrist = forearm.add_body(name="wrist", pos=[g.l3, 0, 0], gravcomp=1)
    _joint_pair(wrist, 3, profile)
    wrist.add_geom(name="wrist", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r[3], 0, 0], mass=m[3])
    tool = wrist.add_body(name="tool", pos=[g.l4, 0, 0], gravcomp=1)
    _joint_pair(tool, 4, profile)
    tool.add_geom(name="tool", type=capsule, size=[r[4], 0, 0], fromto=[0, 0, 0, 0, 0, -0.7 * g.l5],
                  mass=m[4])
    _probe(tool, profile, g, contact)


def _probe(tool: mujoco.MjsBody, profile: Profile, g: ArmGeometry, contact: mujoco.MjsDefault) -> None:
    """The probe ball at the tool tip: on two sprung slides (compliant) or rigid (stiff)."""
    probe = tool.add_body(name="probe", pos=[0, 0, -g.l5], gravcomp=1, explicitinertial=True,
                          ipos=[0, 0, 0], mass=profile.probe_mass_kg, inertia=[2e-6] * 3)
    if profile.probe == "compliant":
        k, c = profile.probe_stiffness_n_per_m, profile.probe_damping_ns_per_m
        for name, axis in zip(PROBE_SLIDES, ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])):
            probe.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, stiffness=k,
                            damping=c)
    probe.add_geom(name="probe_stem", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[0.0015, 0.15 * g.l5, 0], pos=[0, 0, 0.15 * g.l5])
    probe.add_geom(contact, name="probe_ball", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                   size=[profile.probe_radius_m, 0, 0], contype=1, conaffinity=0,
                   rgba=[0.9, 0.3, 0.2, 1])
    _site(probe, "probe_tip", 0.0005)


def _site(body: mujoco.MjsBody, name: str, size_m: float, **frame: Sequence[float]) -> None:
    """A marker site of radius size_m [m] (the other size entries keep MuJoCo's defaults)."""
    site = body.add_site(name=name, **frame)
    site.size[0] = size_m


def _actuators(spec: mujoco.MjSpec, profile: Profile, g: ArmGeometry) -> None:
    """One position servo per motor hinge, torque-limited (saturation: jamming)."""
    limits = torque_limits_nm(profile, g)
    for i in range(5):
        servo = spec.add_actuator(name=ARM_JOINTS[i], target=MOTOR_JOINTS[i],
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                  forcerange=[-limits[i], limits[i]])
        servo.set_to_position(kp=profile.servo_kp_nm_per_rad[i], kv=profile.servo_kv_nms_per_rad[i])


def _table(world: mujoco.MjsBody, profile: Profile, pieces: list[np.ndarray], height_m: float,
           origin: np.ndarray, object_mass_kg: float, contact: mujoco.MjsDefault) -> None:
    """The force table: a plate fixed in the world, the object's pieces, the sensor site."""
    hx, hy, hz = profile.plate_half_size_m
    mass = profile.plate_mass_kg + object_mass_kg
    inertia = [mass * (hy**2 + hz**2) / 3, mass * (hx**2 + hz**2) / 3, mass * (hx**2 + hy**2) / 3]
    table = world.add_body(name="force_table", pos=[origin[0], origin[1], 0.0], explicitinertial=True,
                           ipos=[0, 0, -hz], mass=mass, inertia=inertia)
    table.add_geom(contact, name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz],
                   pos=[0, 0, -hz], rgba=[0.55, 0.6, 0.65, 1])
    table.add_geom(name="sensor_body", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.04, 0.01, 0],
                   pos=[0, 0, -2 * hz - 0.01], rgba=[0.2, 0.2, 0.2, 1])
    _site(table, "force_sensor", 0.005, pos=[0, 0, -2 * hz], xyaxes=[0, 1, 0, 1, 0, 0])
    for i, piece in enumerate(pieces):
        _piece_geom(table, i, piece, height_m, contact)


def _is_box(piece: np.ndarray) -> bool:
    """True for a 4-vertex piece with right angles (a rectangle: exact box geom)."""
    if len(piece) != 4:
        return False
    edges = np.roll(piece, -1, axis=0) - piece
    dots = np.einsum("ij,ij->i", edges, np.roll(edges, -1, axis=0))
    return bool(np.all(np.abs(dots) <= 1e-9 * np.einsum("ij,ij->i", edges, edges).max()))


_PIECE_RGBA = [0.85, 0.75, 0.4, 1]


def _piece_geom(table: mujoco.MjsBody, i: int, piece: np.ndarray, height_m: float,
                contact: mujoco.MjsDefault) -> None:
    """One convex piece as a geom of the table body: an exact box or a convex mesh prism."""
    if not _is_box(piece):
        table.add_geom(contact, name=f"object_{i}", type=mujoco.mjtGeom.mjGEOM_MESH,
                       meshname=f"piece_{i}", rgba=_PIECE_RGBA)
        return
    centre = piece.mean(axis=0)
    edge = piece[1] - piece[0]
    angle = np.arctan2(edge[1], edge[0])
    half = [float(np.linalg.norm(edge)) / 2, float(np.linalg.norm(piece[2] - piece[1])) / 2, height_m / 2]
    quat = [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]
    table.add_geom(contact, name=f"object_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                   pos=[centre[0], centre[1], height_m / 2], quat=quat, rgba=_PIECE_RGBA)


def _piece_mesh(spec: mujoco.MjSpec, i: int, piece: np.ndarray, height_m: float) -> None:
    """A convex piece extruded from z = 0 to height_m as a mesh asset (vertices in the table frame)."""
    bottom = np.column_stack([piece, np.zeros(len(piece))])
    top = np.column_stack([piece, np.full(len(piece), height_m)])
    spec.add_mesh(name=f"piece_{i}", uservert=np.concatenate([bottom, top]).ravel().tolist())
