"""Task scenes of the EMMA simulation: tables, mats, wine glass, table-service objects and a person.

Every scene is the generated robot (``mjcf.emma_robot_element``) plus task objects added to the same MJCF
tree, built from a :class:`SceneLayout` that the task samples from the episode seed. Only primitive geoms,
nothing downloaded.

Names (the contract with ``tasks.py``, the expert, the simulated person in ``lerobot_emma/human_sim/`` and the demo)
    tables      body ``<table>`` (static), geom ``<table>_top``, site ``<table>_top`` at the centre of
                the top surface; ``table`` (handover_wine), ``kitchen_table`` / ``dining_table``
                (table_service). :data:`TABLE_HEIGHT` is the top surface height.
    mats        site ``<mat>`` on the table top (visual geom ``<mat>_geom``, non-colliding): ``mat``
                (handover_wine), ``dining_mat`` (table_service). Half sizes in :data:`MAT_HALF`.
    wine glass  free body ``wine_glass`` (joint ``wine_glass_joint``): geoms ``wine_glass_base``,
                ``wine_glass_stem`` (the robot grasps here), ``wine_glass_bowl``; sites
                ``wine_glass_grasp`` (middle of the stem) and ``wine_glass_bowl`` (bowl centre).
    office chair  free body ``office_chair`` (joint ``office_chair_joint``; seat, backrest, two vertical push
                posts ``office_chair_post_<side>`` behind the backrest, with grasp sites
                ``office_chair_grasp_<side>``) on five ball casters (child bodies ``office_chair_caster<i>``
                with ball joints: it rolls and turns on the floor by friction), push_chair.
    table_service  free bodies ``utensils`` (a wrapped bundle, long axis = body x; site ``utensils_grasp``
                at its near end), ``croissant_<i>`` (:data:`CROISSANTS`, long axis = body x; site
                ``croissant_<i>_grasp`` at its near end), ``plate`` (sites ``plate_centre``, ``plate_rim_left``,
                ``plate_rim_right`` on top of the rim wall, pinched bimanually); static body ``oven`` (open
                front toward -x, no door: rack, roof, back and side walls ``oven_<part>``; site ``oven_opening``
                at the rack's front edge, centred) holding the croissants in two rows of two.
    grocery     static body ``shelf`` (boards ``shelf_main`` at :data:`SHELF_MAIN_Z`, ``shelf_low`` reaching
                :data:`SHELF_LOW_AHEAD` further out at :data:`SHELF_LOW_Z`, with sites of the same names at their
                front edges' centres); free bodies ``juice_pouch``, ``chip_bag``, ``popcorn`` (:data:`PRODUCTS`,
                sites ``<name>_grasp``, the popcorn bag's ``popcorn_grasp_<side>`` on its two front seams) and
                ``shopping_bag`` (open top; handle straps ``shopping_bag_handle_<side>`` with sites of the same
                names; site ``shopping_bag_floor``), grocery_shopping.
    person      mocap bodies ``person`` (torso, legs, head, left arm; site ``person_head`` at eye height,
                x forward), ``person_right_hand`` and ``person_left_hand`` (a hand sphere with its forearm,
                geom ``person_<side>_hand_geom``; site ``person_<side>_hand`` at the palm and
                ``person_<side>_hand_grasp`` 6 cm in front of it, where the handed-over glass's bowl
                goes). Move them through ``data.mocap_pos`` / ``data.mocap_quat``; weld equality
                ``person_takes_glass`` (inactive at reset) lets the right hand carry the glass
                kinematically after a handover (the person may; the robot never does).
    cameras     robot ``ego``, ``wrist_left``, ``wrist_right``; world ``overview`` (for videos).

Collision classes: world geoms (tables, objects, person, floor) contype = conaffinity = 1; robot geoms
contype 2 / conaffinity 1 (see ``mjcf``); visual-only geoms 0 / 0.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_emma.envs import mjcf

__all__ = [
    "CROISSANTS",
    "GLASS_GRASP_HEIGHT",
    "MAT_HALF",
    "PERSON_HAND_OFFSET",
    "TABLE_HEIGHT",
    "TABLE_HALF",
    "SceneLayout",
    "build_scene_model",
    "build_scene_xml",
    "person_hand_pose",
]

TABLE_HEIGHT = 0.75  # top surface (m)
TABLE_HALF = (0.4, 0.5)  # table top half sizes (x, y)
TABLE_THICKNESS = 0.04
MAT_HALF = (0.15, 0.22)  # dining mat half sizes (x, y)
GLASS_GRASP_HEIGHT = 0.06  # stem grasp point above the glass's base
GLASS_STEM_TOP = 0.10
GLASS_BOWL = (0.036, 0.045)  # bowl radius, half height
PERSON_HAND_OFFSET = np.array([0.38, -0.22, 1.02])  # right palm in the person frame (x forward, y left)
PERSON_GRASP_AHEAD = 0.06  # the grasp site sits this far ahead of the palm
PLATE_RADIUS = 0.1
PLATE_RIM_HEIGHT = 0.04
PLATE_FLOOR = 0.008  # top of the plate's floor above its base
CROISSANT_HALF = (0.05, 0.025, 0.025)  # collision box half sizes (long axis x)
# Grasp site 1.5 cm in from the near end, above the centre: a horizontal gripper's wrist link clears the rack.
CROISSANT_GRASP = (-CROISSANT_HALF[0] + 0.015, 0.0, 0.01)
UTENSILS_HALF = (0.09, 0.016, 0.016)
UTENSILS_GRASP_X = -0.055  # grasp site on the bundle's long axis, toward its near end
CROISSANTS = tuple(f"croissant_{i}" for i in range(4))  # in the oven: front row (0, 1), back row (2, 3)
OVEN_INNER = (0.29, 0.26, 0.12)  # interior depth (x), width (y), height above the rack (m)
OVEN_WALL = 0.01
OVEN_RACK = 0.015  # rack thickness: the croissants lie this far above the table top
OVEN_SLOTS = ((0.07, -0.06), (0.07, 0.06), (0.19, -0.06), (0.19, 0.06))  # croissant centres from the opening (x, y)
# Office chair (push_chair), in the chair frame (x toward its front, z up from the floor).
# grocery_shopping: a shelf facing -x; ``SceneLayout.shelf`` is the centre of its main board's front edge.
SHELF_MAIN_Z = 0.65  # main board top: the juice pouch (left), the popcorn bag (centre), the chip bag (right)
SHELF_LOW_Z = 0.40  # lower board top; it reaches SHELF_LOW_AHEAD further out: the shopping bag stands there
SHELF_LOW_AHEAD = 0.3
SHELF_DEPTH = 0.4  # main board, front to back
SHELF_HALF_WIDTH = 0.55
SHELF_BOARD = 0.03  # board thickness
SHELF_TOP = 1.3  # height of the side and back panels
POUCH_HALF = (0.035, 0.018, 0.07)  # juice pouch: flat faces toward +-y (one gripper pinches across y)
CHIPS_HALF = (0.05, 0.019, 0.075)  # chip bag: flat faces toward +-y
POPCORN_HALF = (0.05, 0.11, 0.07)  # large popcorn bag: wider than a gripper opens, heavier than the others
POPCORN_TAB_HALF = (0.02, 0.003, 0.03)  # its two folded seams, out of the front face, thin in y: one per gripper
POPCORN_TAB_Y = 0.08  # the seams either side of the centre
BACK_TABLE_HEIGHT = 0.45  # the low table behind the robot: the carried bag clears it (the arms lift it 0.14 m)
BAG_HALF = (0.135, 0.17, 0.08)  # open shopping bag, outer half sizes (x, y, z): the popcorn bag fits beside the others
BAG_WALL = 0.005
BAG_HANDLE_HALF = (0.04, 0.005, 0.03)  # a strap on each short (+-y) wall, rising above the rim; pinched across y
BAG_HANDLE_GRASP = (-0.03, 0.01)  # grasp sites, (x, z) from a strap's centre: its front part (the palm clears it)
PRODUCTS = ("juice_pouch", "chip_bag", "popcorn")
PRODUCT_HALF = {"juice_pouch": POUCH_HALF, "chip_bag": CHIPS_HALF, "popcorn": POPCORN_HALF}  # box half sizes
PRODUCT_GRASP_BELOW_TOP = 0.03  # the pouch's and the chip bag's grasp sites: below the top,
PRODUCT_GRASP_DEPTH = 0.025  # and behind the front face
CHAIR_SEAT = (0.23, 0.23, 0.03, 0.48)  # seat half sizes (x, y, z) and centre height
CHAIR_BACK_FRONT = -0.17  # x of the backrest's front face
CHAIR_BACK_HALF_WIDTH = 0.2
CHAIR_POSTS = (-0.28, 0.16, 0.55, 0.97)  # push posts behind the backrest: x, |y|, bottom and top height
CHAIR_POST_RADIUS = 0.012
CHAIR_GRASP_HEIGHT = 0.92  # where the robot grasps the posts: its elbows then clear a table top
CHAIR_CASTER_RADIUS = 0.03

_WORLD = {"contype": "1", "conaffinity": "1"}
_VISUAL = {"contype": "0", "conaffinity": "0"}


@dataclass
class SceneLayout:
    """What a scene contains and where (world frame, metres / radians); sampled by the task from the seed."""

    tables: dict[str, tuple[float, float]] = field(default_factory=dict)  # name -> top centre (x, y)
    mats: dict[str, tuple[float, float]] = field(default_factory=dict)  # name -> centre (x, y) on a table
    table_heights: dict[str, float] = field(default_factory=dict)  # name -> top height (default TABLE_HEIGHT)
    objects: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # name -> (x, y, yaw) on a table
    person: tuple[float, float, float] | None = None  # (x, y, yaw) of the person, or no person
    oven: tuple[float, float] | None = None  # (x, y) of the open oven's rack front edge on a table, or no oven
    shelf: tuple[float, float] | None = None  # (x, y) of the grocery shelf's main board front edge, or no shelf
    robot: tuple[float, float, float] = (0.0, 0.0, 0.0)  # initial base pose


def _f(*xs: float) -> str:
    return " ".join(f"{float(x):.9g}" for x in xs)


def _sub(parent: ET.Element, tag: str, attrs: dict[str, str] | None = None, **kw: str) -> ET.Element:
    return ET.SubElement(parent, tag, {**(attrs or {}), **kw})


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _add_table(world: ET.Element, name: str, xy: tuple[float, float], height: float = TABLE_HEIGHT) -> None:
    body = _sub(world, "body", name=name, pos=_f(xy[0], xy[1], 0))
    hx, hy = TABLE_HALF
    top_z = height - TABLE_THICKNESS / 2
    _sub(
        body,
        "geom",
        _WORLD,
        name=f"{name}_top",
        type="box",
        size=_f(hx, hy, TABLE_THICKNESS / 2),
        pos=_f(0, 0, top_z),
        rgba="0.55 0.38 0.22 1",
        friction="0.8 0.01 0.001",
    )
    leg_h = (height - TABLE_THICKNESS) / 2
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        _sub(
            body,
            "geom",
            _WORLD,
            name=f"{name}_leg{i}",
            type="box",
            size=_f(0.025, 0.025, leg_h),
            pos=_f(sx * (hx - 0.04), sy * (hy - 0.04), leg_h),
            rgba="0.35 0.24 0.14 1",
        )
    _sub(body, "site", name=f"{name}_top", pos=_f(0, 0, height), size="0.01", group="4")


def _add_mat(world: ET.Element, name: str, xy: tuple[float, float]) -> None:
    body = _sub(world, "body", name=name, pos=_f(xy[0], xy[1], TABLE_HEIGHT))
    _sub(
        body,
        "geom",
        _VISUAL,
        name=f"{name}_geom",
        type="box",
        size=_f(*MAT_HALF, 0.001),
        pos="0 0 0.001",
        rgba="0.15 0.35 0.6 1",
    )
    _sub(body, "site", name=name, pos="0 0 0.002", size="0.01", group="4")


def _free_body(world: ET.Element, name: str, x: float, y: float, z: float, yaw: float) -> ET.Element:
    body = _sub(world, "body", name=name, pos=_f(x, y, z), quat=_f(*_yaw_quat(yaw)))
    _sub(body, "freejoint", name=f"{name}_joint")
    return body


def _add_glass(world: ET.Element, x: float, y: float) -> None:
    body = _free_body(world, "wine_glass", x, y, TABLE_HEIGHT, 0.0)
    glass = {**_WORLD, "condim": "4", "friction": "1.2 0.05 0.001", "rgba": "0.8 0.9 0.95 0.6"}
    _sub(body, "geom", glass, name="wine_glass_base", type="cylinder", size="0.035 0.003", pos="0 0 0.003", mass="0.04")
    _sub(
        body,
        "geom",
        glass,
        name="wine_glass_stem",
        type="cylinder",
        size=_f(0.008, GLASS_STEM_TOP / 2 - 0.003),
        pos=_f(0, 0, GLASS_STEM_TOP / 2 + 0.003),
        mass="0.03",
    )
    r, h = GLASS_BOWL
    _sub(
        body,
        "geom",
        glass,
        name="wine_glass_bowl",
        type="cylinder",
        size=_f(r, h),
        pos=_f(0, 0, GLASS_STEM_TOP + h),
        mass="0.08",
    )
    _sub(body, "site", name="wine_glass_grasp", pos=_f(0, 0, GLASS_GRASP_HEIGHT), size="0.005", group="4")
    _sub(body, "site", name="wine_glass_bowl", pos=_f(0, 0, GLASS_STEM_TOP + h), size="0.005", group="4")


def _add_utensils(world: ET.Element, x: float, y: float, yaw: float) -> None:
    body = _free_body(world, "utensils", x, y, TABLE_HEIGHT + UTENSILS_HALF[2], yaw)
    _sub(
        body,
        "geom",
        {**_WORLD, "condim": "4"},
        name="utensils_geom",
        type="box",
        size=_f(*UTENSILS_HALF),
        mass="0.08",
        rgba="0.95 0.95 0.9 1",
    )
    _sub(body, "site", name="utensils_grasp", pos=_f(UTENSILS_GRASP_X, 0, 0), size="0.005", group="4")


def _add_croissant(world: ET.Element, name: str, x: float, y: float, yaw: float, z: float) -> None:
    body = _free_body(world, name, x, y, z + CROISSANT_HALF[2], yaw)
    # A box collides (an ellipsoid rocks on flat ground); the ellipsoid is what the cameras see.
    _sub(
        body,
        "geom",
        {**_WORLD, "condim": "4"},
        name=f"{name}_geom",
        type="box",
        size=_f(*CROISSANT_HALF),
        mass="0.05",
        rgba="0.85 0.6 0.25 0",
    )
    _sub(
        body,
        "geom",
        _VISUAL,
        name=f"{name}_visual",
        type="ellipsoid",
        size=_f(CROISSANT_HALF[0] + 0.01, CROISSANT_HALF[1] + 0.005, CROISSANT_HALF[2]),
        mass="0",
        rgba="0.85 0.6 0.25 1",
    )
    _sub(body, "site", name=f"{name}_grasp", pos=_f(*CROISSANT_GRASP), size="0.005", group="4")


def _add_oven(world: ET.Element, x: float, y: float) -> None:
    """Open oven on a table: (x, y) is the centre of the rack's front edge; the opening faces -x."""
    body = _sub(world, "body", name="oven", pos=_f(x, y, TABLE_HEIGHT))
    oven = {**_WORLD, "rgba": "0.25 0.25 0.27 1"}
    (depth, width, height), w = OVEN_INNER, OVEN_WALL
    hd, hw = depth / 2 + w / 2, width / 2 + w
    parts = {
        "rack": ((depth / 2, 0, OVEN_RACK / 2), (depth / 2, width / 2, OVEN_RACK / 2)),
        "roof": ((hd, 0, OVEN_RACK + height + w / 2), (hd, hw, w / 2)),
        "back": ((depth + w / 2, 0, (OVEN_RACK + height) / 2), (w / 2, hw, (OVEN_RACK + height) / 2)),
    }
    for side, sy in (("left", 1.0), ("right", -1.0)):
        parts[f"{side}_wall"] = (
            (hd, sy * (width / 2 + w / 2), (OVEN_RACK + height) / 2),
            (hd, w / 2, (OVEN_RACK + height) / 2),
        )
    for part, (pos, size) in parts.items():
        _sub(body, "geom", oven, name=f"oven_{part}", type="box", size=_f(*size), pos=_f(*pos))
    _sub(body, "site", name="oven_opening", pos=_f(0, 0, OVEN_RACK), size="0.01", group="4")


def _add_plate(world: ET.Element, x: float, y: float) -> None:
    body = _free_body(world, "plate", x, y, TABLE_HEIGHT, 0.0)
    plate = {**_WORLD, "condim": "4", "rgba": "0.95 0.95 0.97 1"}
    _sub(
        body,
        "geom",
        plate,
        name="plate_floor",
        type="cylinder",
        size=_f(PLATE_RADIUS, PLATE_FLOOR / 2),
        pos=_f(0, 0, PLATE_FLOOR / 2),
        mass="0.2",
    )
    n = 16
    seg = 2 * PLATE_RADIUS * math.tan(math.pi / n)
    for i in range(n):
        a = 2 * math.pi * i / n
        _sub(
            body,
            "geom",
            plate,
            name=f"plate_rim{i}",
            type="box",
            size=_f(0.004, seg / 2, PLATE_RIM_HEIGHT / 2),
            pos=_f(PLATE_RADIUS * math.cos(a), PLATE_RADIUS * math.sin(a), PLATE_RIM_HEIGHT / 2),
            euler=_f(0, 0, a),
            mass="0.01",
        )
    _sub(body, "site", name="plate_centre", pos=_f(0, 0, PLATE_FLOOR), size="0.005", group="4")
    for side, sy in (("left", 1.0), ("right", -1.0)):
        _sub(
            body,
            "site",
            name=f"plate_rim_{side}",
            pos=_f(0, sy * PLATE_RADIUS, PLATE_RIM_HEIGHT),
            size="0.005",
            group="4",
        )


def _add_office_chair(world: ET.Element, x: float, y: float, yaw: float) -> None:
    body = _free_body(world, "office_chair", x, y, 0.0, yaw)
    frame, fabric = {**_WORLD, "rgba": "0.2 0.2 0.22 1"}, {**_WORLD, "rgba": "0.25 0.3 0.45 1"}
    hx, hy, hz, seat_z = CHAIR_SEAT
    _sub(
        body, "geom", fabric, name="office_chair_seat", type="box", size=_f(hx, hy, hz), pos=_f(0, 0, seat_z), mass="4"
    )
    back_z = (seat_z + hz + CHAIR_POSTS[3]) / 2
    back_half_z = (CHAIR_POSTS[3] - seat_z - hz) / 2 - 0.04
    _sub(
        body,
        "geom",
        fabric,
        name="office_chair_back",
        type="box",
        size=_f(0.03, CHAIR_BACK_HALF_WIDTH, back_half_z),
        pos=_f(CHAIR_BACK_FRONT - 0.03, 0, back_z + 0.04),
        mass="2",
    )
    px, py, z0, z1 = CHAIR_POSTS
    for side, sy in (("left", 1.0), ("right", -1.0)):
        _sub(
            body,
            "geom",
            {**frame, "condim": "4", "friction": "1.2 0.05 0.001"},
            name=f"office_chair_post_{side}",
            type="cylinder",
            fromto=_f(px, sy * py, z0, px, sy * py, z1),
            size=_f(CHAIR_POST_RADIUS),
            mass="0.3",
        )
        _sub(body, "site", name=f"office_chair_grasp_{side}", pos=_f(px, sy * py, CHAIR_GRASP_HEIGHT), size="0.005")
    _sub(body, "geom", frame, name="office_chair_rail", type="box", size=_f(0.02, py, 0.015), pos=_f(px + 0.01, 0, z0))
    _sub(body, "geom", frame, name="office_chair_column", type="cylinder", size="0.025 0.18", pos="0 0 0.27", mass="2")
    r = 0.28  # star base: five legs to the casters
    for i in range(5):
        a = 2 * math.pi * i / 5
        _sub(
            body,
            "geom",
            frame,
            name=f"office_chair_leg{i}",
            type="box",
            size=_f(r / 2, 0.02, 0.012),
            pos=_f(r / 2 * math.cos(a), r / 2 * math.sin(a), 2 * CHAIR_CASTER_RADIUS + 0.01),
            euler=_f(0, 0, a),
            mass="0.4",
        )
        caster = _sub(
            body, "body", name=f"office_chair_caster{i}", pos=_f(r * math.cos(a), r * math.sin(a), CHAIR_CASTER_RADIUS)
        )
        _sub(caster, "joint", name=f"office_chair_caster{i}_ball", type="ball", damping="0.005")
        _sub(
            caster,
            "geom",
            {**frame, "condim": "3", "friction": "1.0 0.005 0.0001"},
            name=f"office_chair_caster{i}_geom",
            type="sphere",
            size=_f(CHAIR_CASTER_RADIUS),
            mass="0.1",
        )


def _add_shelf(world: ET.Element, x: float, y: float) -> None:
    """Grocery shelf at (x, y), the centre of its main board's front edge; open toward -x."""
    body = _sub(world, "body", name="shelf", pos=_f(x, y, 0))
    wood = {**_WORLD, "rgba": "0.75 0.72 0.66 1", "friction": "0.8 0.01 0.001"}
    t, hw, d = SHELF_BOARD, SHELF_HALF_WIDTH, SHELF_DEPTH
    low_depth = d + SHELF_LOW_AHEAD
    parts = {
        "main": ((d / 2, 0, SHELF_MAIN_Z - t / 2), (d / 2, hw, t / 2)),
        "low": ((d - low_depth / 2, 0, SHELF_LOW_Z - t / 2), (low_depth / 2, hw, t / 2)),
        "back": ((d + t / 2, 0, SHELF_TOP / 2), (t / 2, hw + t, SHELF_TOP / 2)),
    }
    for side, sy in (("left", 1.0), ("right", -1.0)):
        parts[f"{side}_side"] = (
            (d - low_depth / 2, sy * (hw + t / 2), SHELF_TOP / 2),
            (low_depth / 2, t / 2, SHELF_TOP / 2),
        )
    for part, (pos, size) in parts.items():
        _sub(body, "geom", wood, name=f"shelf_{part}", type="box", size=_f(*size), pos=_f(*pos))
    _sub(body, "site", name="shelf_main", pos=_f(0, 0, SHELF_MAIN_Z), size="0.01", group="4")
    _sub(body, "site", name="shelf_low", pos=_f(-SHELF_LOW_AHEAD, 0, SHELF_LOW_Z), size="0.01", group="4")


def _add_product(world: ET.Element, name: str, x: float, y: float, yaw: float) -> None:
    """A grocery product standing on the shelf's main board: ``juice_pouch``, ``chip_bag`` or ``popcorn``."""
    half = PRODUCT_HALF[name]
    mass, rgba = {
        "juice_pouch": (0.12, "0.95 0.55 0.1 1"),
        "chip_bag": (0.08, "0.85 0.15 0.15 1"),
        "popcorn": (0.25, "0.95 0.9 0.35 1"),
    }[name]
    body = _free_body(world, name, x, y, SHELF_MAIN_Z + half[2], yaw)
    product = {**_WORLD, "condim": "4", "friction": "1.2 0.05 0.001", "rgba": rgba}
    _sub(body, "geom", product, name=f"{name}_geom", type="box", size=_f(*half), mass=_f(mass))
    if name != "popcorn":  # pinched across y below the top, near the front face (the gripper's palm clears it)
        grasp = _f(-half[0] + PRODUCT_GRASP_DEPTH, 0, half[2] - PRODUCT_GRASP_BELOW_TOP)
        _sub(body, "site", name=f"{name}_grasp", pos=grasp, size="0.005", group="4")
        return
    tx, ty, tz = POPCORN_TAB_HALF
    for side, sy in (("left", 1.0), ("right", -1.0)):
        pos = _f(-half[0] - tx, sy * POPCORN_TAB_Y, half[2] - tz)
        _sub(body, "geom", product, name=f"{name}_seam_{side}", type="box", size=_f(tx, ty, tz), pos=pos, mass="0.005")
        _sub(body, "site", name=f"{name}_grasp_{side}", pos=pos, size="0.005", group="4")


def _add_shopping_bag(world: ET.Element, x: float, y: float, yaw: float) -> None:
    """An open shopping bag standing on the shelf's lower board, a handle strap on each short (+-y) wall."""
    body = _free_body(world, "shopping_bag", x, y, SHELF_LOW_Z, yaw)
    paper = {**_WORLD, "condim": "4", "friction": "1.2 0.05 0.001", "rgba": "0.72 0.58 0.4 1"}
    (hx, hy, hz), w = BAG_HALF, BAG_WALL
    walls = {
        "floor": ((0, 0, w / 2), (hx, hy, w / 2)),
        "front": ((-hx + w / 2, 0, hz), (w / 2, hy, hz)),
        "back": ((hx - w / 2, 0, hz), (w / 2, hy, hz)),
        "left": ((0, hy - w / 2, hz), (hx - w, w / 2, hz)),
        "right": ((0, -hy + w / 2, hz), (hx - w, w / 2, hz)),
    }
    for part, (pos, size) in walls.items():
        _sub(body, "geom", paper, name=f"shopping_bag_{part}", type="box", size=_f(*size), pos=_f(*pos), mass="0.03")
    sx, sw, sz = BAG_HANDLE_HALF
    for side, sy in (("left", 1.0), ("right", -1.0)):
        strap_y = sy * (hy - w / 2)
        _sub(
            body,
            "geom",
            {**paper, "rgba": "0.55 0.42 0.28 1"},
            name=f"shopping_bag_handle_{side}",
            type="box",
            size=_f(sx, sw, sz),
            pos=_f(0, strap_y, 2 * hz + sz),
            mass="0.005",
        )
        grasp = _f(BAG_HANDLE_GRASP[0], strap_y, 2 * hz + sz + BAG_HANDLE_GRASP[1])
        _sub(body, "site", name=f"shopping_bag_handle_{side}", pos=grasp, size="0.005", group="4")
    _sub(body, "site", name="shopping_bag_floor", pos=_f(0, 0, w), size="0.005", group="4")


def person_hand_pose(person: tuple[float, float, float], side: str = "right") -> tuple[np.ndarray, np.ndarray]:
    """World (position, quaternion wxyz) of a person's hand mocap body for the person's (x, y, yaw)."""
    x, y, yaw = person
    off = PERSON_HAND_OFFSET * (1.0, 1.0 if side == "right" else -1.0, 1.0)
    c, s = math.cos(yaw), math.sin(yaw)
    pos = np.array([x + c * off[0] - s * off[1], y + s * off[0] + c * off[1], off[2]])
    return pos, np.array(_yaw_quat(yaw))


def _add_person(world: ET.Element, person: tuple[float, float, float]) -> None:
    x, y, yaw = person
    skin, cloth = "0.9 0.75 0.6 1", "0.3 0.5 0.35 1"
    body = _sub(world, "body", name="person", mocap="true", pos=_f(x, y, 0), quat=_f(*_yaw_quat(yaw)))
    _sub(body, "geom", _WORLD, name="person_torso", type="capsule", fromto="0 0 0.95 0 0 1.4", size="0.17", rgba=cloth)
    for side, sy in (("left", 1), ("right", -1)):
        _sub(
            body,
            "geom",
            _WORLD,
            name=f"person_{side}_leg",
            type="capsule",
            fromto=_f(0, sy * 0.1, 0.08, 0, sy * 0.1, 0.85),
            size="0.07",
            rgba="0.2 0.2 0.35 1",
        )
        _sub(
            body,
            "geom",
            _WORLD,
            name=f"person_{side}_upper_arm",
            type="capsule",
            fromto=_f(0, sy * 0.24, 1.42, 0.02, sy * 0.25, 1.12),
            size="0.045",
            rgba=cloth,
        )
    _sub(body, "geom", _WORLD, name="person_head", type="sphere", size="0.11", pos="0 0 1.62", rgba=skin)
    _sub(body, "site", name="person_head", pos="0.08 0 1.65", size="0.01", group="4")
    for side in ("right", "left"):
        pos, quat = person_hand_pose(person, side)
        hand = _sub(world, "body", name=f"person_{side}_hand", mocap="true", pos=_f(*pos), quat=_f(*quat))
        # Collides with the robot (a touch is a collision) but not with objects (the hand closes around them).
        _sub(
            hand,
            "geom",
            name=f"person_{side}_hand_geom",
            type="sphere",
            size="0.045",
            rgba=skin,
            contype="0",
            conaffinity="2",
        )
        _sub(
            hand,
            "geom",
            _VISUAL,
            name=f"person_{side}_forearm",
            type="capsule",
            fromto="-0.05 0 0 -0.33 0 0.1",
            size="0.04",
            rgba=skin,
        )
        _sub(hand, "site", name=f"person_{side}_hand", size="0.01", group="4")
        _sub(
            hand,
            "site",
            name=f"person_{side}_hand_grasp",
            pos=_f(PERSON_GRASP_AHEAD + 0.045, 0, 0),
            size="0.01",
            group="4",
        )


def _rest_height(layout: SceneLayout, x: float, y: float) -> float:
    """Height of the surface an object at (x, y) rests on: the oven's rack inside the oven, else the table top."""
    if layout.oven is not None:
        ox, oy = layout.oven
        if 0.0 <= x - ox <= OVEN_INNER[0] and abs(y - oy) <= OVEN_INNER[1] / 2:
            return TABLE_HEIGHT + OVEN_RACK
    return TABLE_HEIGHT


def build_scene_xml(layout: SceneLayout, geometry: mjcf.SimRobotGeometry | None = None) -> str:
    """MJCF of the robot plus the layout's tables, mats, objects and person."""
    root = mjcf.emma_robot_element(geometry)
    world = root.find("worldbody")
    assert world is not None
    for name, xy in layout.tables.items():
        _add_table(world, name, xy, layout.table_heights.get(name, TABLE_HEIGHT))
    for name, xy in layout.mats.items():
        _add_mat(world, name, xy)
    adders = {
        "wine_glass": lambda x, y, yaw: _add_glass(world, x, y),
        "utensils": lambda x, y, yaw: _add_utensils(world, x, y, yaw),
        **{
            name: lambda x, y, yaw, name=name: _add_croissant(world, name, x, y, yaw, _rest_height(layout, x, y))
            for name in CROISSANTS
        },
        "plate": lambda x, y, yaw: _add_plate(world, x, y),
        "office_chair": lambda x, y, yaw: _add_office_chair(world, x, y, yaw),
        **{name: lambda x, y, yaw, name=name: _add_product(world, name, x, y, yaw) for name in PRODUCTS},
        "shopping_bag": lambda x, y, yaw: _add_shopping_bag(world, x, y, yaw),
    }
    if layout.oven is not None:
        _add_oven(world, *layout.oven)
    if layout.shelf is not None:
        _add_shelf(world, *layout.shelf)
    for name, (x, y, yaw) in layout.objects.items():
        if name not in adders:
            raise ValueError(f"unknown scene object {name!r}; known: {sorted(adders)}")
        adders[name](x, y, yaw)
    if layout.person is not None:
        _add_person(world, layout.person)
        if "wine_glass" in layout.objects:
            eq = root.find("equality")
            if eq is None:
                eq = _sub(root, "equality")
            _sub(
                eq,
                "weld",
                name="person_takes_glass",
                body1="person_right_hand",
                body2="wine_glass",
                active="false",
                solref="0.02 1",
            )
    _sub(world, "camera", name="overview", pos="-2.5 2.5 3.2", mode="targetbody", target="base", fovy="60")
    return mjcf._to_xml(root)


def build_scene_model(layout: SceneLayout, geometry: mjcf.SimRobotGeometry | None = None) -> mujoco.MjModel:
    """Compiled ``MjModel`` of :func:`build_scene_xml`."""
    return mujoco.MjModel.from_xml_string(build_scene_xml(layout, geometry))
