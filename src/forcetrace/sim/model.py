"""The MJCF model of the workstation: the 5-joint arm with drive trains, the probe, the force table.

Frames: the MuJoCo world frame is the paper's base frame (x in front of the robot, y to its left,
z up, z = 0 the table top, origin under the waist axis). Every joint of the arm is a pair of
hinges on one body with the same axis: ``<name>_motor`` (the motor, rotor inertia as
``armature``, back-EMF as damping, driven by a position servo, read by the joint sensor) and
``<name>`` (the drive train's wind-up: a torsional spring and damper). The link angle is their
sum. With the ``<name>_motor`` angles at the paper's equation angles theta1..theta5 and no load,
the probe ball's centre (site ``probe_tip``) is at `forcetrace.kinematics.forward` of them.

MuJoCo's "discrete" integrator treats the joint springs implicitly (stable at 1 ms), friction
uses the elliptic cone with noslip iterations (see `Profile` for why).

Only the probe ball collides (contype 1) and only the table plate and the object pieces accept it
(conaffinity 1): a handful of contacts per step at most.

The document is built as an XML tree (`xml.etree.ElementTree`), never by pasting text: a name
(the shape's, which comes from a user's file) is an attribute value and cannot add elements.

The force table is a body fixed in the world carrying the object's convex pieces; the ``force``
and ``torque`` sensors sit on the site ``force_sensor`` under the plate, oriented as
``ForceSensor.R_base_sensor`` (sensor x along base y, y along base x, z down).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from forcetrace.kinematics import ArmGeometry, inverse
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

_AXES = ("0 0 1", "0 -1 0", "0 -1 0", "0 -1 0", "0 0 1")
"""Hinge axes in each body's frame: theta2..theta4 > 0 raise the arm (rotation about -y)."""

_LINK_RADIUS_M = (0.05, 0.025, 0.02, 0.018, 0.01)


def _v(*numbers: float) -> str:
    """Numbers as an MJCF attribute value (full precision)."""
    return " ".join(repr(float(n)) for n in numbers)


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


def mjcf(profile: Profile, geometry: ArmGeometry, pieces: list[np.ndarray], *, height_m: float,
         table_origin_m: np.ndarray, object_mass_kg: float, name: str = "forcetrace") -> str:
    """The workstation's MJCF document.

    Args:
        profile: The workstation's numbers (probe kind included).
        geometry: The TRUE arm geometry (link lengths) the model is built from.
        pieces: The object's convex pieces, each shape (k, 2), CCW, in [m] in the table frame
            (none: an empty table).
        height_m: Height of the object prism [m].
        table_origin_m: Table frame origin in the base frame, shape (2,), in [m].
        object_mass_kg: Mass of the object [kg] (its weight is part of the sensor bias).
        name: Model name (any text: it is escaped as an attribute value).

    Returns:
        The MJCF XML text.
    """
    root = ET.Element("mujoco", model=str(name))
    _el(root, "compiler", angle="radian", autolimits="true", fusestatic="false")
    _el(root, "option", timestep=repr(profile.timestep_s), integrator="discrete", cone="elliptic",
        noslip_iterations=str(profile.noslip_iterations))
    _el(_el(root, "visual"), "global", offwidth="1280", offheight="960")
    default = _el(root, "default")
    _el(default, "geom", contype="0", conaffinity="0", rgba="0.75 0.75 0.8 1")
    _el(_el(default, "default", **{"class": "contact"}), "geom", contype="0", conaffinity="1",
        condim="3", friction=_v(profile.friction, 0.005, 0.0001),
        solref=_v(profile.contact_timeconst_s, 1.0), solimp=_v(*profile.contact_solimp))
    asset = _el(root, "asset")
    _el(asset, "texture", name="grid", type="2d", builtin="checker", width="256", height="256",
        rgb1="0.35 0.35 0.38", rgb2="0.3 0.3 0.33")
    _el(asset, "material", name="floor", texture="grid", texrepeat="8 8")
    for i, piece in enumerate(pieces):
        if not _is_box(piece):
            _piece_mesh(asset, i, piece, height_m)
    world = _el(root, "worldbody")
    _el(world, "light", pos="0.3 -0.5 1.2", dir="-0.2 0.4 -1")
    _el(world, "camera", name="overview", pos="0.95 -0.75 0.6", xyaxes="0.62 0.78 0 -0.33 0.26 0.91")
    _el(world, "geom", name="bench", type="plane", size="0.8 0.8 0.01", pos="0 0 -0.03",
        material="floor")
    _el(world, "geom", name="pedestal", type="cylinder", size="0.07 0.015", pos="0 0 -0.015")
    _arm(world, profile, geometry)
    _table(world, profile, pieces, height_m, table_origin_m, object_mass_kg)
    _actuators(_el(root, "actuator"), profile, geometry)
    sensor = _el(root, "sensor")
    _el(sensor, "force", name="table_force", site="force_sensor")
    _el(sensor, "torque", name="table_torque", site="force_sensor")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _el(parent: ET.Element, tag: str, **attributes: str) -> ET.Element:
    """A child element; attribute values are escaped by ElementTree."""
    return ET.SubElement(parent, tag, {key: str(value) for key, value in attributes.items()})


def _joint_pair(body: ET.Element, i: int, profile: Profile) -> None:
    """The motor hinge, optional backlash hinge and drive-train spring hinge of joint i."""
    name, axis = ARM_JOINTS[i], _AXES[i]
    _el(body, "joint", name=f"{name}_motor", type="hinge", axis=axis,
        armature=repr(profile.armature_kg_m2[i]), damping=repr(profile.back_emf_nms_per_rad[i]))
    play = profile.backlash_rad[i]
    if play > 0.0:
        # Free play: the link floats within +-play/2, held by gear friction when unloaded; the
        # output gear's own inertia keeps the three same-axis hinges' mass matrix regular.
        _el(body, "joint", name=f"{name}_play", type="hinge", axis=axis,
            armature=repr(0.1 * profile.armature_kg_m2[i]),
            damping=repr(profile.drive_damping_nms_per_rad[i]), frictionloss="0.05",
            range=_v(-play / 2, play / 2))
    _el(body, "joint", name=name, type="hinge", axis=axis,
        stiffness=repr(profile.drive_stiffness_nm_per_rad[i]),
        damping=repr(profile.drive_damping_nms_per_rad[i]))


def _arm(world: ET.Element, profile: Profile, g: ArmGeometry) -> None:
    """The arm's nested bodies: turret, upper arm, forearm, wrist, tool, probe."""
    m, r = profile.link_mass_kg, _LINK_RADIUS_M
    turret = _el(world, "body", name="turret", gravcomp="1")
    _joint_pair(turret, 0, profile)
    _el(turret, "geom", name="turret", type="cylinder", size=_v(r[0], g.l1 / 2),
        pos=_v(0, 0, g.l1 / 2), mass=repr(m[0]))
    upper = _el(turret, "body", name="upper_arm", pos=_v(0, 0, g.l1), gravcomp="1")
    _joint_pair(upper, 1, profile)
    _el(upper, "geom", name="upper_arm", type="capsule", size=repr(r[1]),
        fromto=_v(0, 0, 0, g.l2, 0, 0), mass=repr(m[1]))
    forearm = _el(upper, "body", name="forearm", pos=_v(g.l2, 0, 0), gravcomp="1")
    _joint_pair(forearm, 2, profile)
    _el(forearm, "geom", name="forearm", type="capsule", size=repr(r[2]),
        fromto=_v(0, 0, 0, g.l3, 0, 0), mass=repr(m[2]))
    wrist = _el(forearm, "body", name="wrist", pos=_v(g.l3, 0, 0), gravcomp="1")
    _joint_pair(wrist, 3, profile)
    _el(wrist, "geom", name="wrist", type="sphere", size=repr(r[3]), mass=repr(m[3]))
    tool = _el(wrist, "body", name="tool", pos=_v(g.l4, 0, 0), gravcomp="1")
    _joint_pair(tool, 4, profile)
    _el(tool, "geom", name="tool", type="capsule", size=repr(r[4]),
        fromto=_v(0, 0, 0, 0, 0, -0.7 * g.l5), mass=repr(m[4]))
    _probe(tool, profile, g)


def _probe(tool: ET.Element, profile: Profile, g: ArmGeometry) -> None:
    """The probe ball at the tool tip: on two sprung slides (compliant) or rigid (stiff)."""
    probe = _el(tool, "body", name="probe", pos=_v(0, 0, -g.l5), gravcomp="1")
    _el(probe, "inertial", pos="0 0 0", mass=repr(profile.probe_mass_kg),
        diaginertia=_v(*[2e-6] * 3))
    if profile.probe == "compliant":
        k, c = profile.probe_stiffness_n_per_m, profile.probe_damping_ns_per_m
        for name, axis in zip(PROBE_SLIDES, ("1 0 0", "0 1 0")):
            _el(probe, "joint", name=name, type="slide", axis=axis, stiffness=repr(k),
                damping=repr(c))
    _el(probe, "geom", name="probe_stem", type="cylinder", size=_v(0.0015, 0.15 * g.l5),
        pos=_v(0, 0, 0.15 * g.l5))
    _el(probe, "geom", name="probe_ball", type="sphere", size=repr(profile.probe_radius_m),
        contype="1", conaffinity="0", rgba="0.9 0.3 0.2 1", **{"class": "contact"})
    _el(probe, "site", name="probe_tip", size="0.0005")


def _actuators(actuator: ET.Element, profile: Profile, g: ArmGeometry) -> None:
    """One position servo per motor hinge, torque-limited (saturation: jamming)."""
    limits = torque_limits_nm(profile, g)
    for i in range(5):
        _el(actuator, "position", name=ARM_JOINTS[i], joint=MOTOR_JOINTS[i],
            kp=repr(profile.servo_kp_nm_per_rad[i]), kv=repr(profile.servo_kv_nms_per_rad[i]),
            forcerange=_v(-limits[i], limits[i]))


def _table(world: ET.Element, profile: Profile, pieces: list[np.ndarray], height_m: float,
           origin: np.ndarray, object_mass_kg: float) -> None:
    """The force table: a plate fixed in the world, the object's pieces, the sensor site."""
    hx, hy, hz = profile.plate_half_size_m
    mass = profile.plate_mass_kg + object_mass_kg
    inertia = _v(mass * (hy**2 + hz**2) / 3, mass * (hx**2 + hz**2) / 3, mass * (hx**2 + hy**2) / 3)
    table = _el(world, "body", name="force_table", pos=_v(origin[0], origin[1], 0.0))
    _el(table, "inertial", pos=_v(0, 0, -hz), mass=repr(mass), diaginertia=inertia)
    _el(table, "geom", name="plate", type="box", size=_v(hx, hy, hz), pos=_v(0, 0, -hz),
        rgba="0.55 0.6 0.65 1", **{"class": "contact"})
    _el(table, "geom", name="sensor_body", type="cylinder", size=_v(0.04, 0.01),
        pos=_v(0, 0, -2 * hz - 0.01), rgba="0.2 0.2 0.2 1")
    _el(table, "site", name="force_sensor", pos=_v(0, 0, -2 * hz), xyaxes="0 1 0 1 0 0",
        size="0.005")
    for i, piece in enumerate(pieces):
        _piece_geom(table, i, piece, height_m)


def _is_box(piece: np.ndarray) -> bool:
    """True for a 4-vertex piece with right angles (a rectangle: exact box geom)."""
    if len(piece) != 4:
        return False
    edges = np.roll(piece, -1, axis=0) - piece
    dots = np.einsum("ij,ij->i", edges, np.roll(edges, -1, axis=0))
    return bool(np.all(np.abs(dots) <= 1e-9 * np.einsum("ij,ij->i", edges, edges).max()))


def _piece_geom(table: ET.Element, i: int, piece: np.ndarray, height_m: float) -> None:
    """One convex piece as a geom of the table body: an exact box or a convex mesh prism."""
    colour = "0.85 0.75 0.4 1"
    if not _is_box(piece):
        _el(table, "geom", name=f"object_{i}", type="mesh", mesh=f"piece_{i}", rgba=colour,
            **{"class": "contact"})
        return
    centre = piece.mean(axis=0)
    edge = piece[1] - piece[0]
    angle = np.arctan2(edge[1], edge[0])
    half = (float(np.linalg.norm(edge)) / 2, float(np.linalg.norm(piece[2] - piece[1])) / 2, height_m / 2)
    quat = (np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2))
    _el(table, "geom", name=f"object_{i}", type="box", size=_v(*half),
        pos=_v(centre[0], centre[1], height_m / 2), quat=_v(*quat), rgba=colour,
        **{"class": "contact"})


def _piece_mesh(asset: ET.Element, i: int, piece: np.ndarray, height_m: float) -> None:
    """A convex piece extruded from z = 0 to height_m as a mesh asset (vertices in the table frame)."""
    bottom = np.column_stack([piece, np.zeros(len(piece))])
    top = np.column_stack([piece, np.full(len(piece), height_m)])
    _el(asset, "mesh", name=f"piece_{i}", vertex=_v(*np.concatenate([bottom, top]).ravel()))
