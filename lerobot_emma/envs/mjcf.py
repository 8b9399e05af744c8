"""MJCF of the EMMA robot, generated from the ViperX 300s parameter table (``lerobot_emma.embodiment.viperx``).

Why generated: the dataset converters compute gripper positions with ``viperx.forward_kinematics``;
building the simulated arm from the very same table (joint origins, axes, limits, gripper travel)
guarantees that the sim's gripper pose equals that FK (``tests/envs/test_mjcf.py`` checks it). Only primitive
geoms are used: nothing is downloaded, no mesh files.

API
    * ``viperx_arm_mjcf(prefix)``: a standalone model of one arm, ``base_link`` fixed at the world origin.
    * ``viperx_arm_parts(prefix, wrist_camera)``: the arm's elements (body tree, actuators, equalities),
      to insert into a bigger model.
    * ``emma_robot_mjcf(config)`` / ``emma_robot_element(config)`` / ``emma_robot_spec(config)``: the whole
      robot on a floor, as XML, as an ElementTree root or as an editable ``mujoco.MjSpec``
      (``envs/scene.py`` adds the task objects to the ElementTree).

Naming (``<p>`` is the arm prefix, ``left_`` / ``right_`` in the robot)
    joints ``<p>waist`` ... ``<p>wrist_rotate`` (hinges, axes and limits from the table),
    ``<p>left_finger`` / ``<p>right_finger`` (slides along the fingers frame's y; the right finger is
    tied to minus the left by an equality, as ALOHA's ``right = -left`` finger convention);
    actuators (position servos) ``<p>waist`` ... ``<p>wrist_rotate``, ``<p>gripper`` (drives the left
    finger, target in metres of left-finger position); site ``<p>ee`` = ``ee_gripper_link``.

Robot modelling choices (all in ``SimRobotGeometry``; arm mounts and ego camera in its ``rig``, the
hand-eye geometry shared with ``lerobot_emma.embodiment.rig``)
    * Base: body ``base`` with planar joints ``base_x``, ``base_y`` (slides) and ``base_yaw`` (hinge about
      z), no actuators: the unicycle controller sets these kinematically (qpos/qvel), so the chassis
      stays flat, cannot slip sideways unless commanded, and still collides with the world.
    * Chassis: TRACER-like box 0.7 x 0.6 x 0.25 m, cosmetic (non-colliding) drive wheels.
    * Rig: a mast at the rear of the chassis and a cross bar at arm-mount height.
    * Arms: mounted in the identical inverted configuration of the paper: both ``base_link`` frames
      rotated by pi about x (z down, x forward), hanging from the cross bar at 1.15 m, 0.3 m left and
      right of the centre line, 0.2 m ahead of the base origin; at home the grippers reach ~0.72 m,
      table height, 0.74 m ahead.
    * Cameras: ``ego`` (Aria head camera) at 1.6 m, 0.1 m ahead of the base origin, looking forward,
      tilted 35 deg down, fovy 90 deg; ``wrist_left`` / ``wrist_right`` (D405-like, fovy 58 deg) on each
      ``gripper_link`` (after wrist_rotate), 7 cm above the approach axis (on the side that is up when the
      arm hangs inverted), tilted 45 deg down toward the fingertips.
    * Collisions: robot geoms collide with the world (contype 2, conaffinity 1) but not with each other;
      world geoms use contype = conaffinity = 1. Arm-vs-arm checks are left to the task code.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.embodiment.rig import ArmMount, RigGeometry, mount_transform, rot_rpy

__all__ = [
    "ARM_ACTUATOR_SUFFIXES",
    "BASE_JOINT_NAMES",
    "ArmParts",
    "SimRobotGeometry",
    "arm_actuator_names",
    "emma_robot_element",
    "emma_robot_mjcf",
    "emma_robot_spec",
    "robot_actuator_names",
    "viperx_arm_mjcf",
    "viperx_arm_parts",
]

#: Planar base joints, in qpos order.
BASE_JOINT_NAMES: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
#: Actuators of one arm, in ctrl order (prefixed with the arm prefix).
ARM_ACTUATOR_SUFFIXES: tuple[str, ...] = (*vx.ARM_JOINT_NAMES, "gripper")

# Body names of the links moved by each arm joint (URDF child links).
_LINK_NAMES: tuple[str, ...] = (
    "shoulder_link",
    "upper_arm_link",
    "upper_forearm_link",
    "lower_forearm_link",
    "wrist_link",
    "gripper_link",
)
# Approximate link masses (kg, rounded vx300s URDF inertials; dynamics only, not kinematics).
_BASE_LINK_MASS = 0.97
_LINK_MASSES: tuple[float, ...] = (0.80, 0.79, 0.32, 0.41, 0.12, 0.35)
_FINGER_MASS = 0.016
GRIPPER_LINK_RADIUS = 0.02  # the gripper link's collision capsule, on the approach axis behind the fingers
_LINK_RADII: tuple[float, ...] = (0.045, 0.035, 0.03, 0.03, 0.03, GRIPPER_LINK_RADIUS)
# Position-servo gains per arm joint (Nm/rad), joint damping (Nm s/rad) and rotor armature (kg m^2).
_KP: tuple[float, ...] = (200.0, 400.0, 300.0, 100.0, 100.0, 40.0)
_DAMPING: tuple[float, ...] = (10.0, 20.0, 15.0, 5.0, 5.0, 2.0)
_ARMATURE: tuple[float, ...] = (0.1, 0.1, 0.1, 0.05, 0.05, 0.02)
# Dynamixel stall torque (Nm at 12 V); a joint with a shadow servo gets the sum.
_STALL_TORQUE = {"XM540-W270": 10.6, "XM430-W350": 4.1}
# Gripper: servo gain on the left-finger position (N/m), force limit (N), finger pad geometry.
_GRIPPER_KP = 3000.0
_GRIPPER_FORCE = 25.0
_PAD_INNER = 0.0165  # inner pad face sits this far inside the finger-joint position (m)
_PAD_HALF = (0.02, 0.005, 0.012)  # pad box half sizes (x along approach, y thickness, z)

_ROBOT_COLLISION = {"contype": "2", "conaffinity": "1"}
_WORLD_COLLISION = {"contype": "1", "conaffinity": "1"}
_NO_COLLISION = {"contype": "0", "conaffinity": "0"}


def _f(*xs: float) -> str:
    """Floats as an MJCF attribute, with full precision (the FK test checks 1e-6)."""
    return " ".join(f"{float(x):.17g}" for x in xs)


def _sub(parent: ET.Element, tag: str, attrs: dict[str, str] | None = None, **kw: str) -> ET.Element:
    return ET.SubElement(parent, tag, {**(attrs or {}), **kw})


def _look_xyaxes(tilt: float, upside_down: bool = False) -> str:
    """Camera ``xyaxes`` looking along +x of its body, pitched down by ``tilt`` rad (image right = -y).

    ``upside_down``: for a body whose z points down in the world (an inverted arm's gripper): pitched toward
    the body's +z and with image up along its -z, so the image is upright and looks down in the world."""
    if upside_down:
        return _f(0.0, 1.0, 0.0, math.sin(tilt), 0.0, -math.cos(tilt))
    return _f(0.0, -1.0, 0.0, math.sin(tilt), 0.0, math.cos(tilt))


# --------------------------------------------------------------------------------------------------
# One arm.
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ArmParts:
    """The MJCF elements of one arm: the ``base_link`` body tree and its top-level sections."""

    body: ET.Element
    actuators: list[ET.Element]
    equalities: list[ET.Element]


def arm_actuator_names(prefix: str) -> tuple[str, ...]:
    """Actuator names of one arm in ctrl order: 6 joints then ``gripper``."""
    return tuple(prefix + s for s in ARM_ACTUATOR_SUFFIXES)


def _link_geoms(body: ET.Element, name: str, offset: np.ndarray, radius: float, mass: float, rgba: str) -> None:
    """Capsules from the body origin to the next joint origin (an L, z first, when the offset bends)."""
    corners = [np.zeros(3)]
    if abs(offset[0]) > 1e-9 and abs(offset[2]) > 1e-9:
        corners.append(np.array([0.0, 0.0, offset[2]]))
    corners.append(np.asarray(offset, dtype=float))
    segs = list(zip(corners[:-1], corners[1:], strict=True))
    lengths = np.array([np.linalg.norm(b - a) for a, b in segs])
    for k, ((a, b), ln) in enumerate(zip(segs, lengths, strict=True)):
        _sub(
            body,
            "geom",
            _ROBOT_COLLISION,
            name=f"{name}_geom{k}",
            type="capsule",
            fromto=_f(*a, *b),
            size=_f(radius),
            mass=_f(mass * ln / lengths.sum()),
            rgba=rgba,
        )


def viperx_arm_parts(
    prefix: str,
    wrist_camera: str | None = None,
    wrist_fovy_deg: float = 58.0,
    wrist_tilt_deg: float = 45.0,
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    inverted: bool = False,
) -> ArmParts:
    """Build one ViperX 300s arm from the ``viperx`` table; ``base_link`` placed at ``pos``/``quat`` (wxyz).

    Bodies sit at the cumulative URDF joint origins (all frames parallel to ``base_link`` at home), hinge
    axes and limits come from ``joint_frames_at_home()`` / ``ARM_JOINTS``, the fingers slide with the
    table's finger travel and the ``<prefix>ee`` site sits at ``ee_gripper_link``. ``inverted`` (the arm
    hangs with ``base_link`` z down) puts the wrist camera on the gripper's -z side, which is then its top.
    """
    frames = vx.joint_frames_at_home()
    dark, light = "0.15 0.15 0.15 1", "0.55 0.55 0.6 1"
    base = ET.Element("body", name=f"{prefix}base_link", pos=_f(*pos), quat=_f(*quat))
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name=f"{prefix}base_link_geom",
        type="cylinder",
        fromto=_f(0, 0, 0, *vx.JOINT_ORIGIN_OFFSETS[0]),
        size="0.05",
        mass=_f(_BASE_LINK_MASS),
        rgba=dark,
    )
    actuators: list[ET.Element] = []
    parent = base
    # Offsets to the next joint origin for each link body; the gripper link reaches the fingers frame.
    next_offsets = [*vx.JOINT_ORIGIN_OFFSETS[1:], vx.EE_ARM_OFFSET + vx.FINGERS_OFFSET]
    for i, (frame, spec, link) in enumerate(zip(frames, vx.ARM_JOINTS, _LINK_NAMES, strict=True)):
        body = _sub(parent, "body", name=prefix + link, pos=_f(*vx.JOINT_ORIGIN_OFFSETS[i]))
        _sub(
            body,
            "joint",
            name=prefix + frame.name,
            type="hinge",
            axis=_f(*frame.axis),
            range=_f(spec.lower, spec.upper),
            damping=_f(_DAMPING[i]),
            armature=_f(_ARMATURE[i]),
        )
        _link_geoms(body, prefix + link, next_offsets[i], _LINK_RADII[i], _LINK_MASSES[i], light if i % 2 else dark)
        torque = _STALL_TORQUE[spec.servo_model] * len(spec.servo_ids)
        act = ET.Element(
            "position",
            name=prefix + frame.name,
            joint=prefix + frame.name,
            kp=_f(_KP[i]),
            ctrlrange=_f(spec.lower, spec.upper),
            forcerange=_f(-torque, torque),
        )
        actuators.append(act)
        parent = body
    gripper_link = parent
    if wrist_camera is not None:
        tilt = math.radians(wrist_tilt_deg)
        _sub(
            gripper_link,
            "camera",
            name=wrist_camera,
            pos=_f(0.03, 0.0, -0.07 if inverted else 0.07),
            xyaxes=_look_xyaxes(tilt, upside_down=inverted),
            fovy=_f(wrist_fovy_deg),
        )
    fingers = _sub(gripper_link, "body", name=f"{prefix}fingers_link", pos=_f(*(vx.EE_ARM_OFFSET + vx.FINGERS_OFFSET)))
    _sub(
        fingers,
        "geom",
        _ROBOT_COLLISION,
        name=f"{prefix}fingers_bar",
        type="box",
        size="0.012 0.06 0.015",
        pos="-0.012 0 0",
        mass="0.05",
        rgba=dark,
    )
    _sub(fingers, "site", name=f"{prefix}ee", pos=_f(*vx.EE_GRIPPER_OFFSET), size="0.005", rgba="1 0 0 1", group="4")
    lo, hi = vx.GRIPPER_FINGER_POSITION_CLOSE, vx.GRIPPER_FINGER_POSITION_OPEN
    for side, sign in (("left", 1.0), ("right", -1.0)):
        fbody = _sub(fingers, "body", name=f"{prefix}{side}_finger_link")
        rng = (lo, hi) if sign > 0 else (-hi, -lo)
        _sub(
            fbody,
            "joint",
            name=f"{prefix}{side}_finger",
            type="slide",
            axis="0 1 0",
            range=_f(*rng),
            damping="10",
            armature="0.1",
        )
        pad_y = -sign * (_PAD_INNER - _PAD_HALF[1])
        _sub(
            fbody,
            "geom",
            _ROBOT_COLLISION,
            name=f"{prefix}{side}_finger_pad",
            type="box",
            size=_f(*_PAD_HALF),
            pos=_f(_PAD_HALF[0] + 0.01, pad_y, 0.0),
            mass=_f(_FINGER_MASS),
            friction="1.5 0.01 0.001",
            rgba=light,
        )
    actuators.append(
        ET.Element(
            "position",
            name=f"{prefix}gripper",
            joint=f"{prefix}left_finger",
            kp=_f(_GRIPPER_KP),
            ctrlrange=_f(lo, hi),
            forcerange=_f(-_GRIPPER_FORCE, _GRIPPER_FORCE),
        )
    )
    # right = -left (polycoef: right = a0 + a1 * left).
    eq = ET.Element(
        "joint",
        name=f"{prefix}finger_coupling",
        joint1=f"{prefix}right_finger",
        joint2=f"{prefix}left_finger",
        polycoef="0 -1 0 0 0",
    )
    return ArmParts(body=base, actuators=actuators, equalities=[eq])


def _model_root(name: str, timestep: float) -> tuple[ET.Element, ET.Element]:
    """A ``<mujoco>`` root with compiler/option/visual settings for headless rendering; returns (root, worldbody)."""
    root = ET.Element("mujoco", model=name)
    _sub(root, "compiler", angle="radian", autolimits="true")
    _sub(root, "option", timestep=_f(timestep), integrator="implicitfast", cone="elliptic", impratio="10")
    visual = _sub(root, "visual")
    # Coarser built-in meshes than MuJoCo's 28 x 16 slices x stacks and 4 quads per box face: on the software
    # rasteriser most of a 224-px render is vertex work, not pixels (bench_env; table_service 15.7 -> 8.4 ms for three).
    _sub(visual, "quality", shadowsize="0", offsamples="0", numslices="12", numstacks="6", numquads="1")
    _sub(visual, "headlight", ambient="0.4 0.4 0.4", diffuse="0.6 0.6 0.6", specular="0 0 0")
    world = _sub(root, "worldbody")
    return root, world


def _add_arm(root: ET.Element, parent: ET.Element, parts: ArmParts) -> None:
    parent.append(parts.body)
    act = root.find("actuator")
    if act is None:
        act = _sub(root, "actuator")
    act.extend(parts.actuators)
    eq = root.find("equality")
    if eq is None:
        eq = _sub(root, "equality")
    eq.extend(parts.equalities)


def _to_xml(root: ET.Element) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def viperx_arm_mjcf(prefix: str = "", wrist_camera: str | None = "wrist") -> str:
    """Standalone MJCF of one arm, ``base_link`` fixed at the world origin (for tests and arm-only IK)."""
    root, world = _model_root(f"{prefix}vx300s", 0.002)
    _sub(world, "light", pos="0 0 2", dir="0 0 -1")
    _add_arm(root, world, viperx_arm_parts(prefix, wrist_camera))
    return _to_xml(root)


# --------------------------------------------------------------------------------------------------
# Whole robot.
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimRobotGeometry:
    """Geometry of the simulated EMMA robot (see the module docstring for the choices)."""

    rig: RigGeometry = field(default_factory=RigGeometry)  # arm mounts and ego camera (hand-eye)
    chassis_size: tuple[float, float, float] = (0.7, 0.6, 0.25)
    chassis_clearance: float = 0.05
    chassis_mass: float = 30.0
    wheel_radius: float = 0.08
    mast_x: float = -0.2
    rig_height: float = 1.65
    wrist_fovy_deg: float = 58.0
    wrist_tilt_deg: float = 45.0
    timestep: float = 0.002


def _quat(mount: ArmMount) -> tuple[float, float, float, float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot_rpy(mount.rpy).reshape(-1))
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def robot_actuator_names() -> tuple[str, ...]:
    """The robot's 14 actuators in ctrl order: left arm (6 joints, gripper), then right arm."""
    return (*arm_actuator_names("left_"), *arm_actuator_names("right_"))


def emma_robot_mjcf(config: SimRobotGeometry | None = None) -> str:
    """MJCF of the whole EMMA robot on a floor: planar base, rig, two inverted arms, three cameras."""
    return _to_xml(emma_robot_element(config))


def emma_robot_element(config: SimRobotGeometry | None = None) -> ET.Element:
    """The robot MJCF as an ElementTree ``<mujoco>`` root, for scenes that add their objects to it."""
    cfg = config or SimRobotGeometry()
    root, world = _model_root("emma_robot", cfg.timestep)
    asset = _sub(root, "asset")
    _sub(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.6 0.7 0.8",
        rgb2="0.2 0.25 0.3",
        width="64",
        height="64",
    )
    _sub(
        asset,
        "texture",
        name="floor_tex",
        type="2d",
        builtin="checker",
        rgb1="0.75 0.75 0.72",
        rgb2="0.45 0.45 0.43",
        width="256",
        height="256",
    )
    _sub(asset, "material", name="floor_mat", texture="floor_tex", texrepeat="24 24", reflectance="0")
    _sub(world, "light", name="sun", pos="0 0 4", dir="0 0 -1", directional="true", diffuse="0.5 0.5 0.5")
    # A finite floor with a coarse render grid: an infinite plane is drawn as many small quads (slow on llvmpipe).
    _sub(world, "geom", _WORLD_COLLISION, name="floor", type="plane", size="12 12 1", material="floor_mat")

    base = _sub(world, "body", name="base")
    for name, jtype, axis in zip(
        BASE_JOINT_NAMES, ("slide", "slide", "hinge"), ("1 0 0", "0 1 0", "0 0 1"), strict=True
    ):
        _sub(base, "joint", name=name, type=jtype, axis=axis, damping="0")
    lx, ly, lz = (s / 2 for s in cfg.chassis_size)
    zc = cfg.chassis_clearance + lz
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name="chassis",
        type="box",
        size=_f(lx, ly, lz),
        pos=_f(0, 0, zc),
        mass=_f(cfg.chassis_mass),
        rgba="0.2 0.2 0.22 1",
    )
    for side, y in (("left", ly - 0.03), ("right", -(ly - 0.03))):
        _sub(
            base,
            "geom",
            _NO_COLLISION,
            name=f"wheel_{side}",
            type="cylinder",
            size=_f(cfg.wheel_radius, 0.03),
            pos=_f(0, y, cfg.wheel_radius),
            euler=_f(math.pi / 2, 0, 0),
            mass="1",
            rgba="0.05 0.05 0.05 1",
        )
    # Rig: mast from the chassis top to rig_height, a beam forward to a cross bar above the arm mounts.
    top = cfg.chassis_clearance + 2 * lz
    mast_half = (cfg.rig_height - top) / 2
    grey = "0.6 0.6 0.62 1"
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name="mast",
        type="box",
        size=_f(0.03, 0.03, mast_half),
        pos=_f(cfg.mast_x, 0, top + mast_half),
        mass="3",
        rgba=grey,
    )
    mz = max(cfg.rig.left_mount.pos[2], cfg.rig.right_mount.pos[2]) + 0.02
    mx = (cfg.rig.left_mount.pos[0] + cfg.rig.right_mount.pos[0]) / 2
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name="rig_beam",
        type="box",
        size=_f((mx - cfg.mast_x) / 2 + 0.02, 0.02, 0.02),
        pos=_f((mx + cfg.mast_x) / 2, 0, mz),
        mass="1",
        rgba=grey,
    )
    half_y = max(abs(cfg.rig.left_mount.pos[1]), abs(cfg.rig.right_mount.pos[1])) + 0.06
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name="rig_crossbar",
        type="box",
        size=_f(0.04, half_y, 0.02),
        pos=_f(mx, 0, mz),
        mass="1",
        rgba=grey,
    )
    _sub(
        base,
        "geom",
        _ROBOT_COLLISION,
        name="head",
        type="box",
        size="0.06 0.08 0.05",
        pos=_f(cfg.rig.ego_pos[0] - 0.07, cfg.rig.ego_pos[1], cfg.rig.ego_pos[2]),
        mass="0.5",
        rgba="0.3 0.3 0.32 1",
    )
    _sub(
        base,
        "camera",
        name="ego",
        pos=_f(*cfg.rig.ego_pos),
        xyaxes=_look_xyaxes(math.radians(cfg.rig.ego_tilt_deg)),
        fovy=_f(cfg.rig.ego_fovy_deg),
    )

    for side, mount in (("left", cfg.rig.left_mount), ("right", cfg.rig.right_mount)):
        inverted = bool(mount_transform(mount)[2, 2] < 0.0)  # base_link z points down
        parts = viperx_arm_parts(
            f"{side}_", f"wrist_{side}", cfg.wrist_fovy_deg, cfg.wrist_tilt_deg, mount.pos, _quat(mount), inverted
        )
        _add_arm(root, base, parts)
    return root


def emma_robot_spec(config: SimRobotGeometry | None = None) -> mujoco.MjSpec:
    """The robot as an editable ``mujoco.MjSpec`` (scenes add tables and objects, then ``compile()``)."""
    return mujoco.MjSpec.from_string(emma_robot_mjcf(config))
