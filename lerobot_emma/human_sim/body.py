"""The demonstrator's body in MuJoCo: the robot task's scene without the robot, plus a mocap head and hands.

:func:`human_scene_xml` takes the task's own scene (:func:`lerobot_emma.envs.scene.build_scene_xml`), removes
the robot and adds the demonstrator as mocap bodies: ``human_head`` (camera ``human_ego``, upright) and
``human_<side>_hand`` (palm, fingers, thumb and forearm geoms; body origin = palm centre, x along the
fingers). An ``overview`` camera follows the head, for previews. Nothing is simulated dynamically: every
frame is posed kinematically and rendered (:mod:`lerobot_emma.human_sim.render`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco

from lerobot_emma.envs import mjcf
from lerobot_emma.envs import scene as task_scene
from lerobot_emma.human_sim.camera import EgoCamera

__all__ = ["NECK_TO_EYE", "PALM_TO_WRIST", "human_scene_xml"]

NECK_TO_EYE = 0.09  # eye ahead of the head's yaw axis (m)
PALM_TO_WRIST = 0.075  # wrist behind the palm centre along the fingers (m)
SKIN = "0.85 0.67 0.53 1"


def _f(*xs: float) -> str:
    return " ".join(f"{float(x):.9g}" for x in xs)


def _add_hand(world: ET.Element, side: str) -> None:
    """A mocap hand: frame origin at the palm centre, x along the fingers, y toward the palm's side (left)."""
    s = 1.0 if side == "right" else -1.0  # the palm faces +y (right hand) or -y (left hand)
    body = ET.SubElement(world, "body", name=f"human_{side}_hand", mocap="true")
    vis = {"contype": "0", "conaffinity": "0", "rgba": SKIN}
    ET.SubElement(body, "geom", vis, name=f"human_{side}_palm", type="box", size="0.045 0.013 0.042")
    ET.SubElement(
        body,
        "geom",
        vis,
        name=f"human_{side}_fingers",
        type="box",
        size="0.03 0.011 0.038",
        pos=_f(0.068, s * 0.014, -0.004),
        euler=_f(0, 0, s * 0.5),
    )
    ET.SubElement(
        body,
        "geom",
        vis,
        name=f"human_{side}_thumb",
        type="capsule",
        size="0.011",
        fromto=_f(0.0, s * 0.01, 0.04, 0.04, s * 0.03, 0.045),
    )
    ET.SubElement(
        body,
        "geom",
        vis,
        name=f"human_{side}_forearm",
        type="capsule",
        size="0.03",
        fromto=_f(-PALM_TO_WRIST, 0, 0, -0.33, -s * 0.02, -0.1),
    )
    ET.SubElement(body, "site", name=f"human_{side}_palm", size="0.01", group="4")


def human_scene_xml(layout: task_scene.SceneLayout, camera: EgoCamera) -> str:
    """MJCF of the task scene without the robot, plus the demonstrator's head camera and hands (mocap)."""
    root = ET.fromstring(task_scene.build_scene_xml(layout))
    world = root.find("worldbody")
    if world is None:
        raise RuntimeError("scene.build_scene_xml returned an MJCF without <worldbody>")
    for body in list(world.findall("body")):  # the robot: the body carrying the planar base joints
        if any(j.get("name") in mjcf.BASE_JOINT_NAMES for j in body.iter("joint")):
            world.remove(body)
    for cam in list(world.findall("camera")):  # the robot-following overview camera
        world.remove(cam)
    for tag in ("actuator", "sensor", "tendon", "contact", "keyframe", "equality"):
        for el in root.findall(tag):  # robot actuators/couplings; the person's weld is physics-only
            root.remove(el)
    head = ET.SubElement(world, "body", name="human_head", mocap="true", pos=_f(0, 0, 1.6))
    ET.SubElement(head, "camera", name="human_ego", fovy=_f(camera.render_fovy_deg), pos="0 0 0")
    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    size = str(camera.render_size)  # offscreen buffer = the render: a larger one slows software GL
    glob = visual.find("global")
    if glob is None:
        glob = ET.SubElement(visual, "global")
    glob.set("offwidth", size)
    glob.set("offheight", size)
    for side in ("right", "left"):
        _add_hand(world, side)
    ET.SubElement(world, "camera", name="overview", mode="targetbody", target="human_head", pos="-3 3 3.5", fovy="60")
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode")
    model = mujoco.MjModel.from_xml_string(xml)
    if model.nu or any(model.joint(j).name in mjcf.BASE_JOINT_NAMES for j in range(model.njnt)):
        raise RuntimeError("human_scene_xml: robot elements left in the task scene after removing the robot")
    return xml
