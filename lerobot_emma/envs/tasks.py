"""EMMA tasks (paper Sec. V): seeded scene layouts and staged subtask success (paper Fig. 5).

A task samples a :class:`~lerobot_emma.envs.scene.SceneLayout` from the episode's RNG and, every control
step, :meth:`Task.update` advances a :class:`TaskStatus`: the subtask stages reached so far, in order, and
whether the current subtask failed. Failures (any of them ends the episode; the stages reached so far are
kept, which is what the cumulative success curves of Fig. 5 count):

* ``collision``: a robot geom touches a static world geom (table, person, floor); objects may be touched.
* ``dropped``: an object the robot had picked is neither held by both finger pads nor placed where the
  current subtask wants it (or it tipped over / fell off the table).
* ``unsafe``: the chassis came closer to the person than :data:`PERSON_SAFE_DISTANCE`.
* ``glass_disturbed`` (table_service): the wine glass on the dining mat moved or tipped.

The person takes the glass (weld ``person_takes_glass``) only when the robot presents it with the bowl
within :data:`HANDOVER_RADIUS` of the ``person_right_hand_grasp`` site: opening the gripper elsewhere drops it.

A task's ``static`` layouts are its arm-only segments, for static robot demonstrations (the base never moves):
each seed is one segment, in the scene and at the robot pose where the mobile task performs it, so static data
shows the arms exactly the situations a mobile episode meets (handover_wine: :data:`HANDOVER_SEGMENTS`, table_service:
:data:`TABLE_SERVICE_SEGMENTS`). A segment that starts holding an object (:meth:`Task.arrange`) closes the gripper on
it at reset; placements count only when the object is set down, not dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_emma.envs import scene
from lerobot_emma.envs.ik import GRASP_DEPTH, SIDE_GRASP, default_arm_ik, pitched_grasp, rot_z
from lerobot_emma.envs.sim import READY_ARM, READY_JOINTS, EmmaSimulation, _subtree_bodies
from lerobot_emma.geometry import se2_relative

__all__ = [
    "CARRY_EE",
    "HANDOVER_PRESENT",
    "HANDOVER_RADIUS",
    "HANDOVER_SEGMENTS",
    "PERSON_SAFE_DISTANCE",
    "TABLE_SERVICE_SEGMENTS",
    "TASKS",
    "HandoverWine",
    "TableService",
    "Task",
    "TaskStatus",
    "make_task",
]

HANDOVER_RADIUS = 0.06  # bowl centre to the hand's grasp site (m)
PERSON_SAFE_DISTANCE = 0.3  # person axis to the chassis footprint (m); the torso radius is 0.17
LIFT_HEIGHT = 0.04  # an object counts as picked when held this far above its start
DROP_GRACE_STEPS = 6  # an object may be out of both pads this many steps before it counts as dropped
TIP_COS = math.cos(math.radians(35))
# handover_wine geometry in the robot base frame, (x, |y|, ...) mirrored to the arm's side.
CARRY_EE = (0.42, 0.2, 0.12)  # gripper while carrying the glass: x, |y|, height above the stem's grasp on the table
HANDOVER_PRESENT = (0.6, 0.1)  # where the glass is presented to the person's hand (x, |y|)
# handover_wine's static segments: ``pick`` the glass at the table up to the carry pose (the person away in their
# area, as in the mobile task), or ``handover``: the right gripper holds the glass at the carry pose and the robot
# stands where a mobile approach ends, facing the person (robot pose sampled around it).
HANDOVER_SEGMENTS = ("pick", "handover")
HANDOVER_STANCE_NOISE = (0.08, 0.08, 0.15)  # uniform half ranges of the handover segment's robot pose (m, m, rad)
# table_service: how the expert grasps and carries (shared with the held starts of the static segments).
UTENSILS_PITCH = math.radians(45.0)  # the utensils' grasp pitch: it can still lift them UTENSILS_LIFT
UTENSILS_GRASP_DZ = 0.01  # gripper above the utensils' grasp site when it closes (m)
UTENSILS_LIFT = 0.08  # carry height of the utensils above where they were picked
PLATE_GRASP_DZ = -0.006  # grippers relative to the plate's rim sites when they close
PLATE_LIFT = 0.08  # grippers above the rim sites while carrying the plate
CROISSANT_GRASP_DEPTH = 0.005  # gripper past the croissant's grasp site (its finger bar clears the near end)
CARRY_FRACTION = 0.75  # carry_plate: lifted this fraction of the carry height
SET_DOWN_HEIGHT = 0.03  # utensils and plate count as placed only if released this close above their resting height
# The arm-only segments: name -> (stages of the whole task done before it, the segment's stages).
TABLE_SERVICE_SEGMENTS: dict[str, tuple[int, tuple[str, ...]]] = {
    "utensils": (0, ("pick_utensils",)),
    "utensils_place": (1, ("place_utensils",)),
    "croissant": (2, ("pick_croissant", "place_croissant", "pick_plate", "carry_plate")),
    "plate_place": (5, ("place_plate",)),
}
TABLE_STANCE_NOISE = (0.05, 0.05, 0.1)  # uniform half ranges of a table_service segment's robot pose (m, m, rad)


@dataclass
class TaskStatus:
    """Progress of an episode: stages reached (in order), failure reason, success."""

    stages: tuple[str, ...]
    reached: int = 0
    failure: str | None = None
    info: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.reached == len(self.stages) and self.failure is None

    @property
    def done(self) -> bool:
        return self.success or self.failure is not None

    @property
    def stage(self) -> str:
        """The current subtask (the next one to reach), or ``"done"``."""
        return self.stages[self.reached] if self.reached < len(self.stages) else "done"


class Task:
    """Base class: layout sampling, per-step success/failure update."""

    name: str = ""
    description: str = ""
    stages: tuple[str, ...] = ()
    episode_seconds: float = 120.0  # the paper's 2-minute trial limit
    objects: tuple[str, ...] = ()

    def __init__(self, static: bool = False):
        self.static = static
        self.layout: scene.SceneLayout | None = None

    layout_tables: tuple[str, ...] = ()  # table bodies of the scene

    def sample_layout(self, rng: np.random.Generator) -> scene.SceneLayout:
        raise NotImplementedError

    def arrange(self, sim: EmmaSimulation) -> np.ndarray:
        """Set up the episode's start state (called after :meth:`reset` has bound the sim to the applied layout);
        returns the 14 joint targets the servos hold from there."""
        return READY_JOINTS.copy()

    # --------------------------------------------------------------- episode
    def reset(self, sim: EmmaSimulation) -> TaskStatus:
        """Bind to a freshly reset sim; returns the initial status."""
        m = sim.model
        self.sim = sim
        self._obj_geoms = {name: _body_geoms(m, name) for name in self.objects}
        self._obj_body = {name: m.body(name).id for name in self.objects}
        self._start = {name: sim.data.xpos[self._obj_body[name]].copy() for name in self.objects}
        object_geoms = set().union(*self._obj_geoms.values())
        self._static_geoms = {g for g in range(m.ngeom) if not sim.robot_geoms[g] and g not in object_geoms}
        self._carried: dict[str, int] = {}  # object -> steps since it was last held
        self.status = TaskStatus(self.stages)
        return self.status

    def held(self, name: str) -> str | None:
        """The arm whose two finger pads both touch the object, if any."""
        for side in ("left", "right"):
            if all(self.sim.pad_contact(side, self._obj_geoms[name])):
                return side
        return None

    def obj_pos(self, name: str) -> np.ndarray:
        return self.sim.data.xpos[self._obj_body[name]].copy()

    def obj_upright(self, name: str) -> bool:
        return bool(self.sim.data.xmat[self._obj_body[name]].reshape(3, 3)[2, 2] > TIP_COS)

    def update(self) -> TaskStatus:
        """Advance the stages and check failures after a control step."""
        st = self.status
        if st.done:
            return st
        collisions = self.sim.robot_world_contacts(set(range(self.sim.model.ngeom)) - self._static_geoms)
        if collisions:
            st.failure, st.info["collision"] = "collision", collisions[0]
            return st
        self._check(st)
        return st

    def _check(self, st: TaskStatus) -> None:
        raise NotImplementedError

    def _track_carry(self, name: str, placed_ok: bool) -> bool:
        """Drop detection for a picked object; returns False (and fails) when it is dropped."""
        if name not in self._carried:
            return True
        if self.held(name) is not None or placed_ok:
            self._carried[name] = 0
            return True
        self._carried[name] += 1
        if self._carried[name] > DROP_GRACE_STEPS:
            self.status.failure, self.status.info["dropped"] = "dropped", name
            return False
        return True

    def _picked(self, name: str) -> bool:
        if self.held(name) is not None and self.obj_pos(name)[2] > self._start[name][2] + LIFT_HEIGHT:
            self._carried[name] = 0
            return True
        return False

    def _fallen(self, name: str) -> bool:
        pos = self.obj_pos(name)
        if pos[2] < scene.TABLE_HEIGHT - 0.1 or not self.obj_upright(name):
            self.status.failure, self.status.info["dropped"] = "dropped", name
            return True
        return False


def _body_geoms(model: mujoco.MjModel, body: str) -> set[int]:
    """Geoms of a body and of the bodies attached below it (the office chair's casters)."""
    bodies = set(_subtree_bodies(model, model.body(body).id))
    return {g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies}


# ------------------------------------------------------------------------------------------ handover
def presenting_base_xy(hand_xy: np.ndarray, heading: float, present_xy: np.ndarray) -> np.ndarray:
    """World (x, y) of a base facing along ``heading`` that puts base-frame point ``present_xy`` at ``hand_xy``."""
    c, s = math.cos(heading), math.sin(heading)
    return np.asarray(hand_xy) - np.array(
        [c * present_xy[0] - s * present_xy[1], s * present_xy[0] + c * present_xy[1]]
    )


class HandoverWine(Task):
    """Pick the glass from the mat, turn, navigate to the person, hand it to their right hand.

    Static layouts (:data:`HANDOVER_SEGMENTS`, one per seed, drawn from its RNG): ``pick`` has stages
    ``pick_glass`` and ``carry_glass`` (held close to the body, :meth:`carried`); ``handover`` starts with
    ``pick_glass`` and ``reach_person`` reached and the glass in the right gripper (:meth:`arrange`).
    """

    name = "handover_wine"
    description = "Pick up the wine glass and hand it to the person's right hand."
    stages = ("pick_glass", "reach_person", "handover")
    objects = ("wine_glass",)
    layout_tables = ("table",)
    person_area = ((-2.6, 0.4), (-4.9, -1.9))  # x range, y range: 3 m x 3 m to the robot's right
    segment: str | None = None  # the static layout's segment of this episode; None: the whole task

    def sample_layout(self, rng: np.random.Generator) -> scene.SceneLayout:
        gx, gy = 0.78 + rng.uniform(-0.05, 0.05), rng.uniform(-0.15, 0.15)
        (x0, x1), (y0, y1) = self.person_area
        px, py = rng.uniform(x0, x1), rng.uniform(y0, y1)
        # The person faces roughly toward the table area the robot comes from.
        yaw = math.atan2(-0.3 - py, -0.2 - px) + rng.uniform(-0.4, 0.4)
        robot = (0.0, 0.0, 0.0)
        self.segment = HANDOVER_SEGMENTS[int(rng.integers(len(HANDOVER_SEGMENTS)))] if self.static else None
        if self.segment == "handover":
            robot = self._handover_stance(rng, (px, py, yaw))
        return scene.SceneLayout(
            tables={"table": (1.0, 0.0)},
            mats={"mat": (0.78, 0.0)},
            objects={"wine_glass": (gx, gy, 0.0)},
            person=(px, py, yaw),
            robot=robot,
        )

    @staticmethod
    def _handover_stance(rng: np.random.Generator, person: tuple[float, float, float]) -> tuple[float, float, float]:
        """A robot pose facing the person with :data:`HANDOVER_PRESENT` (right arm) near their hand's grasp site,
        as the mobile expert stops, perturbed by :data:`HANDOVER_STANCE_NOISE` and clear of the table."""
        palm, _ = scene.person_hand_pose(person)
        c, s = math.cos(person[2]), math.sin(person[2])
        hand = palm[:2] + scene.PERSON_GRASP_AHEAD * np.array([c, s])
        heading = person[2] + math.pi
        present = np.array([HANDOVER_PRESENT[0], -HANDOVER_PRESENT[1]])
        for _ in range(100):
            th = heading + rng.uniform(-1, 1) * HANDOVER_STANCE_NOISE[2]
            xy = presenting_base_xy(hand, th, present) + rng.uniform(-1, 1, 2) * np.array(HANDOVER_STANCE_NOISE[:2])
            gap = np.maximum(np.abs(xy - (1.0, 0.0)) - np.array(scene.TABLE_HALF), 0.0)
            if np.linalg.norm(gap) > 0.5:  # the chassis' half diagonal plus a margin from the table top
                return float(xy[0]), float(xy[1]), float(th)
        raise RuntimeError(f"no handover stance clear of the table for the person at {person}")

    def arrange(self, sim: EmmaSimulation) -> np.ndarray:
        """Handover segment: the right gripper closes on the glass's stem at :data:`CARRY_EE` (the glass weightless
        until both pads hold it), the left arm at ready."""
        joints = READY_JOINTS.copy()
        if self.segment != "handover":
            return joints
        ee = np.array([CARRY_EE[0], -CARRY_EE[1], scene.TABLE_HEIGHT + scene.GLASS_GRASP_HEIGHT + CARRY_EE[2]])
        joints[7:13] = _carry_ik("right", ee, SIDE_GRASP)
        stem = ee - (GRASP_DEPTH, 0.0, scene.GLASS_GRASP_HEIGHT)  # the glass body's origin is its foot
        return _close_on(sim, joints, ("right",), {"wine_glass": _pose(stem, 0.0)})

    def reset(self, sim: EmmaSimulation) -> TaskStatus:
        st = super().reset(sim)
        m = sim.model
        self._weld = m.equality("person_takes_glass").id
        self._hand = m.body("person_right_hand").id
        self._grasp_site = m.site("person_right_hand_grasp").id
        self._bowl_site = m.site("wine_glass_bowl").id
        self._taken = False
        sim.data.eq_active[self._weld] = 0
        if self.segment == "pick":
            st = self.status = TaskStatus(("pick_glass", "carry_glass"))
        elif self.segment == "handover":
            st.reached = 2
            self._carried["wine_glass"] = 0
        return st

    def carried(self) -> bool:
        """The glass held upright close to the body: within 0.12 m of the carry pose's height and forward distance."""
        held = self.held("wine_glass") is not None
        x, y, th = self.sim.base_pose()
        g = self.obj_pos("wine_glass") + (0.0, 0.0, scene.GLASS_GRASP_HEIGHT)
        c, s = math.cos(th), math.sin(th)
        gx = c * (g[0] - x) + s * (g[1] - y)
        carry_z = scene.TABLE_HEIGHT + scene.GLASS_GRASP_HEIGHT + CARRY_EE[2]
        return held and self.obj_upright("wine_glass") and abs(gx - CARRY_EE[0]) < 0.12 and abs(g[2] - carry_z) < 0.12

    def hand_grasp_pos(self) -> np.ndarray:
        return self.sim.data.site_xpos[self._grasp_site].copy()

    def bowl_pos(self) -> np.ndarray:
        return self.sim.data.site_xpos[self._bowl_site].copy()

    def _person_distance(self) -> float:
        """Distance from the person's axis to the chassis footprint."""
        d = self.sim.data
        person = d.xpos[self.sim.model.body("person").id][:2]
        x, y, th = self.sim.base_pose()
        c, s = math.cos(th), math.sin(th)
        rel = np.array([c * (person[0] - x) + s * (person[1] - y), -s * (person[0] - x) + c * (person[1] - y)])
        half = np.array([0.35, 0.3])
        return float(np.linalg.norm(np.maximum(np.abs(rel) - half, 0.0)))

    def _take(self) -> None:
        """The person closes the hand on the presented glass: weld it at its current relative pose."""
        d, m = self.sim.data, self.sim.model
        hand_pos, hand_quat = d.xpos[self._hand], d.xquat[self._hand]
        glass = self._obj_body["wine_glass"]
        neg = np.zeros(4)
        mujoco.mju_negQuat(neg, hand_quat)
        rel_pos = np.zeros(3)
        mujoco.mju_rotVecQuat(rel_pos, d.xpos[glass] - hand_pos, neg)
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, neg, d.xquat[glass])
        m.eq_data[self._weld, :3] = 0.0
        m.eq_data[self._weld, 3:6] = rel_pos
        m.eq_data[self._weld, 6:10] = rel_quat
        d.eq_active[self._weld] = 1
        self._taken = True

    def _check(self, st: TaskStatus) -> None:
        if self._person_distance() < PERSON_SAFE_DISTANCE:
            st.failure = "unsafe"
            return
        if self._fallen("wine_glass"):
            return
        near = float(np.linalg.norm(self.bowl_pos() - self.hand_grasp_pos()))
        st.info["handover_distance"] = near
        held = self.held("wine_glass")
        if not self._taken and held is not None and near < HANDOVER_RADIUS:
            self._take()
        if not self._track_carry("wine_glass", self._taken):
            return
        if st.reached == 0 and self._picked("wine_glass"):
            st.reached = 1
        if self.segment == "pick":
            if st.reached == 1 and self.carried():
                st.reached = 2
            return
        if st.reached == 1 and held is not None and near < 0.3:
            st.reached = 2
        if st.reached == 2 and self._taken and held is None:
            gap = min(
                np.linalg.norm(self.sim.data.site(f"{side}_ee").xpos - self.obj_pos("wine_glass"))
                for side in ("left", "right")
            )
            if gap > 0.06:
                st.reached = 3


# ------------------------------------------------------------------------------------------ table service


class TableService(Task):
    """Utensils left of the dining mat, a croissant from the oven onto the plate, the plate to the mat centre.

    Static layouts (:data:`TABLE_SERVICE_SEGMENTS`, one per seed, drawn from its RNG) are the four arm-only
    segments between the mobile task's drives, the robot where the mobile expert stands at that table, perturbed
    by :data:`TABLE_STANCE_NOISE`:

    * ``utensils``: stage ``pick_utensils``;
    * ``utensils_place``: the utensils start in the left gripper at the dining table; ``place_utensils``;
    * ``croissant``: the utensils already served; ``pick_croissant``, ``place_croissant``, ``pick_plate``,
      ``carry_plate`` (held :data:`PLATE_LIFT` up by both grippers);
    * ``plate_place``: the plate, a croissant on it, starts held by both grippers at the dining table; ``place_plate``.
    """

    name = "table_service"
    description = (
        "Set the dining table: utensils left of the mat, a croissant from the oven on the plate, plate on the mat."
    )
    stages = ("pick_utensils", "place_utensils", "pick_croissant", "place_croissant", "pick_plate", "place_plate")
    objects = ("utensils", "plate", "wine_glass", *scene.CROISSANTS)
    layout_tables = ("kitchen_table", "dining_table")
    kitchen = (1.0, 0.0)
    dining = (1.0, -2.0)
    kitchen_stance = (0.1, 0.0, 0.0)  # the robot's start, where it serves the kitchen table from
    dining_stance = (0.1, -2.0, 0.0)  # the same place relative to the dining table
    segment: str | None = None  # the static layout's segment of this episode; None: the whole task

    def sample_layout(self, rng: np.random.Generator) -> scene.SceneLayout:
        mat = (0.8, self.dining[1])
        corner = (mat[0] + 0.09 + rng.uniform(-0.01, 0.01), mat[1] - 0.16 + rng.uniform(-0.01, 0.01))
        # The oven's left front croissant sits about in front of the right arm's mount.
        oven = (0.7 + rng.uniform(-0.02, 0.02), -0.34 + rng.uniform(-0.01, 0.01))
        objects = {
            "plate": (0.8 + rng.uniform(-0.03, 0.03), 0.1 + rng.uniform(-0.02, 0.02), 0.0),
            "utensils": (0.7 + rng.uniform(-0.03, 0.03), 0.33 + rng.uniform(-0.03, 0.03), rng.uniform(-0.2, 0.2)),
            "wine_glass": (*corner, 0.0),
        }
        for name, (sx, sy) in zip(scene.CROISSANTS, scene.OVEN_SLOTS, strict=True):
            jx, jy = rng.uniform(-0.005, 0.005, 2)
            objects[name] = (oven[0] + sx + jx, oven[1] + sy + jy, rng.uniform(-0.1, 0.1))
        self._kitchen_objects = dict(objects)  # where a held start's objects were picked from
        robot = self.kitchen_stance
        self.segment = None
        if self.static:
            self.segment = list(TABLE_SERVICE_SEGMENTS)[int(rng.integers(len(TABLE_SERVICE_SEGMENTS)))]
            stance = self.dining_stance if self.segment.endswith("_place") else self.kitchen_stance
            robot = tuple(float(v) for v in np.add(stance, rng.uniform(-1, 1, 3) * TABLE_STANCE_NOISE))
            if self.segment in ("croissant", "plate_place"):  # the utensils were served on the first trip
                objects["utensils"] = (*self.utensils_place_xy(mat), 0.0)
        return scene.SceneLayout(
            tables={"kitchen_table": self.kitchen, "dining_table": self.dining},
            mats={"dining_mat": mat},
            objects=objects,
            oven=oven,
            robot=robot,
        )

    @staticmethod
    def utensils_place_xy(mat: tuple[float, float]) -> tuple[float, float]:
        """Where the expert lays the utensils down: left of the mat, along the robot's x."""
        return mat[0] - 0.05, mat[1] + scene.MAT_HALF[1] + 0.08

    # ------------------------------------------------------------------ held starts
    def arrange(self, sim: EmmaSimulation) -> np.ndarray:
        """Held starts: the objects in the gripper(s) where the mobile expert's grasp and lift at the kitchen table
        leave them (same base-frame poses), each gripper closed on them while they are weightless."""
        joints = READY_JOINTS.copy()
        if self.segment == "utensils_place":
            x, y, yaw = self._kitchen_objects["utensils"]
            body = se2_relative(self.kitchen_stance, (x, y, 0.0))[:2]
            grasp = body + np.array([math.cos(yaw), math.sin(yaw)]) * scene.UTENSILS_GRASP_X
            z = scene.TABLE_HEIGHT + scene.UTENSILS_HALF[2]
            on_table = _pose(np.array([*body, z]), yaw)
            joints[0:6], carry = _grasp_and_lift(
                "left",
                _pose(np.array([*grasp, z + UTENSILS_GRASP_DZ]), yaw, pitched_grasp(yaw, UTENSILS_PITCH)),
                on_table,
                UTENSILS_LIFT,
            )
            return _close_on(sim, joints, ("left",), {"utensils": carry})
        if self.segment == "plate_place":
            x, y, _ = self._kitchen_objects["plate"]
            plate = np.array([*se2_relative(self.kitchen_stance, (x, y, 0.0))[:2], scene.TABLE_HEIGHT])
            on_table = _pose(plate, 0.0)
            for side, sy in (("left", 1.0), ("right", -1.0)):
                rim = plate + (0.0, sy * scene.PLATE_RADIUS, scene.PLATE_RIM_HEIGHT + PLATE_GRASP_DZ)
                arm = slice(0, 6) if side == "left" else slice(7, 13)
                joints[arm], carry = _grasp_and_lift(
                    side, _pose(rim, 0.0, pitched_grasp(0.0)), on_table, PLATE_LIFT - PLATE_GRASP_DZ
                )
            croissant = carry @ _pose(np.array([0.0, 0.0, scene.PLATE_FLOOR + scene.CROISSANT_HALF[2] + 0.001]), 0.0)
            return _close_on(sim, joints, ("left", "right"), {"plate": carry, scene.CROISSANTS[0]: croissant})
        return joints

    # ------------------------------------------------------------------ episode
    def reset(self, sim: EmmaSimulation) -> TaskStatus:
        super().reset(sim)
        self._mat = sim.data.site("dining_mat").xpos.copy()
        self._progress = 0  # stages of the whole task reached
        self._croissant: str | None = None  # the croissant being served
        self._released = {name: self.obj_pos(name)[2] for name in ("utensils", "plate")}  # height last held at
        if self.segment is not None:
            first, stages = TABLE_SERVICE_SEGMENTS[self.segment]
            self._progress = first
            self.status = TaskStatus(stages)
            if self.segment == "utensils_place":
                self._carried["utensils"] = 0
            if self.segment == "plate_place":
                self._croissant = scene.CROISSANTS[0]
                self._carried["plate"] = 0
        return self.status

    def utensils_placed(self) -> bool:
        p = self.obj_pos("utensils")
        dx, dy = p[0] - self._mat[0], p[1] - self._mat[1]
        return (
            abs(dx) < scene.MAT_HALF[0] + 0.02
            and scene.MAT_HALF[1] - 0.02 < dy < scene.MAT_HALF[1] + 0.2
            and abs(p[2] - scene.TABLE_HEIGHT) < 0.04
            and self.held("utensils") is None
            and self._released["utensils"] < scene.TABLE_HEIGHT + scene.UTENSILS_HALF[2] + SET_DOWN_HEIGHT
        )

    def croissant_on_plate(self) -> bool:
        if self._croissant is None:
            return False
        c, p = self.obj_pos(self._croissant), self.obj_pos("plate")
        return bool(np.hypot(*(c[:2] - p[:2])) < scene.PLATE_RADIUS - 0.01 and 0.0 < c[2] - p[2] < 0.06)

    def plate_placed(self) -> bool:
        p = self.obj_pos("plate")
        return bool(
            np.hypot(*(p[:2] - self._mat[:2])) < 0.06
            and abs(p[2] - scene.TABLE_HEIGHT) < 0.02
            and self.held("plate") is None
            and self.croissant_on_plate()
            and self._released["plate"] < scene.TABLE_HEIGHT + SET_DOWN_HEIGHT
        )

    def _check(self, st: TaskStatus) -> None:
        for name in ("utensils", "plate", *scene.CROISSANTS):
            if self._fallen(name):
                return
        glass = self.obj_pos("wine_glass")
        if not self.obj_upright("wine_glass") or np.hypot(*(glass[:2] - self._start["wine_glass"][:2])) > 0.03:
            st.failure = "glass_disturbed"
            return
        for name in self._released:
            if self.held(name) is not None or (name == "plate" and self._held_plate_bimanual()):
                self._released[name] = self.obj_pos(name)[2]
        k = self._progress
        on_table = {
            "utensils": k >= 2 or self.utensils_placed(),
            "plate": k >= 6 or self.plate_placed() or self._held_plate_bimanual(),
        }
        if self._croissant is not None:
            on_table[self._croissant] = self.croissant_on_plate()
        for name, ok in on_table.items():
            if not self._track_carry(name, ok):
                return
        if k == 0 and self._picked("utensils"):
            k = 1
        if k == 1 and self.utensils_placed():
            k = 2
        if k == 2:
            self._croissant = next((c for c in scene.CROISSANTS if self._picked(c)), None)
            k = 3 if self._croissant is not None else 2
        if k == 3 and self.croissant_on_plate() and self.held(self._croissant) is None:
            k = 4
            self._carried.pop(self._croissant, None)
        if k == 4 and self._held_plate_bimanual() and self.obj_pos("plate")[2] > self._start["plate"][2] + LIFT_HEIGHT:
            k = 5
            self._carried["plate"] = 0
        if k in (4, 5) and not self.croissant_on_plate():
            st.failure, st.info["dropped"] = "dropped", self._croissant
            return
        if k == 5 and self.plate_placed():
            k = 6
        self._progress = k
        self._set_reached(st)

    def _set_reached(self, st: TaskStatus) -> None:
        """The status's stages from the whole task's progress (a segment's share of it, then ``carry_plate``)."""
        if self.segment is None:
            st.reached = self._progress
            return
        first, stages = TABLE_SERVICE_SEGMENTS[self.segment]
        carry = stages[-1] == "carry_plate"
        done = min(self._progress - first, len(stages) - carry)
        if carry and done == len(stages) - 1:
            lifted = self.obj_pos("plate")[2] - self._start["plate"][2]
            done += self._held_plate_bimanual() and lifted > CARRY_FRACTION * PLATE_LIFT
        st.reached = max(st.reached, int(done))

    def _held_plate_bimanual(self) -> bool:
        geoms = self._obj_geoms["plate"]
        return any(self.sim.pad_contact("left", geoms)) and any(self.sim.pad_contact("right", geoms))


def _pose(position: np.ndarray, yaw: float, rotation: np.ndarray | None = None) -> np.ndarray:
    """4x4 base-frame pose: at ``position``, rotated by ``rotation`` (default: ``yaw`` about z)."""
    pose = np.eye(4)
    pose[:3, :3] = rot_z(yaw) if rotation is None else rotation
    pose[:3, 3] = position
    return pose


def _carry_ik(side: str, ee: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Arm joints of a held start's carry pose (base frame)."""
    q, err = default_arm_ik().solve(side, ee, rotation, READY_ARM, iters=200)
    if err > 2e-3:
        raise RuntimeError(f"held start: IK of the {side} arm at {np.round(ee, 3)} missed by {err:.4f} m")
    return q


def _grasp_and_lift(side: str, grasp: np.ndarray, obj: np.ndarray, lift: float) -> tuple[np.ndarray, np.ndarray]:
    """The arm at ``grasp`` (a gripper pose), then lifted by ``lift`` in small IK steps as the expert's straight
    move does; returns (arm joints, the held object's pose), the object rigid with the gripper from ``obj``."""
    ik = default_arm_ik()
    q = _carry_ik(side, grasp[:3, 3], grasp[:3, :3])
    in_gripper = np.linalg.inv(ik.ee_in_base(side, q)) @ obj
    for k in range(1, 21):
        q, _ = ik.solve(side, grasp[:3, 3] + (0.0, 0.0, lift * k / 20), grasp[:3, :3], q, iters=20)
    return q, ik.ee_in_base(side, q) @ in_gripper


def _close_on(
    sim: EmmaSimulation, joints: np.ndarray, sides: tuple[str, ...], poses: dict[str, np.ndarray]
) -> np.ndarray:
    """A held start: the arms at ``joints`` (grippers open), objects put at base-frame poses (4x4) between the
    fingers, ``sides`` closed on the first object while the objects are weightless; returns the joint targets that
    keep holding it."""
    m, d = sim.model, sim.data
    sim.set_joints(joints)
    base = _pose(np.array([*sim.base_pose()[:2], 0.0]), float(sim.base_pose()[2]))
    for name, pose in poses.items():
        world = base @ pose
        joint = m.joint(f"{name}_joint")
        qpos, dof = joint.qposadr[0], joint.dofadr[0]
        d.qpos[qpos : qpos + 3] = world[:3, 3]
        mujoco.mju_mat2Quat(d.qpos[qpos + 3 : qpos + 7], world[:3, :3].flatten())
        d.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(m, d)
    joints = joints.copy()
    for side in sides:
        joints[6 if side == "left" else 13] = 0.0
    gravity = m.opt.gravity.copy()
    m.opt.gravity[:] = 0.0  # weightless while the fingers close (body_gravcomp acts only if compiled with some)
    try:
        for _ in range(15):
            sim.apply(np.concatenate([joints, [0.0, 0.0]]))
    finally:
        m.opt.gravity[:] = gravity
    held = next(iter(poses))
    geoms = _body_geoms(m, held)
    for side in sides:
        if not all(sim.pad_contact(side, geoms)):
            raise RuntimeError(f"held start: the {side} gripper did not close on the {held}")
    return joints


# ------------------------------------------------------------------------------------------ push chair
TUCK_GAP = 0.06  # backrest front face to the table edge (m) when the chair counts as pushed in
TUCK_YAW_TOL = math.radians(10)  # chair heading vs the table edge's normal
TUCK_LATERAL_TOL = 0.15  # chair centre to the table's centre line, along the edge (m)


class PushChair(Task):
    """Grasp the office chair's backrest with both arms and push it in at the table, square to its edge.

    The table's near edge faces the chair (-x side of the table). ``reach_table``: the seat's front is under the
    table; ``push_in``: the backrest is within :data:`TUCK_GAP` of the edge. A seat under the table crooked (heading
    off the edge's normal by more than :data:`TUCK_YAW_TOL`, or :data:`TUCK_LATERAL_TOL` off the table's centre
    line) fails as ``misaligned``; a chair tilted over fails as ``tipped``. There is no arm-only segment: the robot
    data of this task is mobile teleoperation.
    """

    name = "push_chair"
    description = "Push the office chair in at the table, square to its edge."
    stages = ("grasp_chair", "reach_table", "push_in")
    objects = ("office_chair",)
    layout_tables = ("table",)

    def __init__(self, static: bool = False):
        if static:
            raise ValueError(
                "push_chair has no arm-only segment: its robot data is mobile teleoperation (static=False)"
            )
        super().__init__(static)

    def sample_layout(self, rng: np.random.Generator) -> scene.SceneLayout:
        chair = (1.6 + rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4))
        return scene.SceneLayout(
            tables={"table": (3.6 + rng.uniform(-0.2, 0.2), rng.uniform(-0.6, 0.6))},
            objects={"office_chair": chair},
            robot=(0.0, 0.0, 0.0),
        )

    def reset(self, sim: EmmaSimulation) -> TaskStatus:
        st = super().reset(sim)
        m = sim.model
        self._posts = {side: {m.geom(f"office_chair_post_{side}").id} for side in ("left", "right")}
        table = sim.data.body("table").xpos
        self.edge_x, self.table_y = float(table[0] - scene.TABLE_HALF[0]), float(table[1])
        return st

    def chair_pose(self) -> tuple[float, float, float]:
        """World (x, y, yaw) of the chair."""
        d = self.sim.data
        bid = self._obj_body["office_chair"]
        xmat = d.xmat[bid].reshape(3, 3)
        return float(d.xpos[bid][0]), float(d.xpos[bid][1]), math.atan2(xmat[1, 0], xmat[0, 0])

    def gripped_by_both(self) -> bool:
        """Both arms hold a push post, each between both of its finger pads."""
        return all(all(self.sim.pad_contact(side, self._posts[side])) for side in ("left", "right"))

    def _check(self, st: TaskStatus) -> None:
        bid = self._obj_body["office_chair"]
        if self.sim.data.xmat[bid].reshape(3, 3)[2, 2] < TIP_COS:
            st.failure = "tipped"
            return
        x, y, yaw = self.chair_pose()
        c, s = math.cos(yaw), math.sin(yaw)
        seat_front = x + c * scene.CHAIR_SEAT[0]
        back_gap = self.edge_x - (
            x + c * scene.CHAIR_BACK_FRONT + abs(s) * scene.CHAIR_BACK_HALF_WIDTH
        )  # nearer corner
        st.info["chair_back_gap"] = back_gap
        if st.reached == 0 and self.gripped_by_both():
            st.reached = 1
        if seat_front > self.edge_x:  # under the table: it must go in square to the edge
            if abs(yaw) > TUCK_YAW_TOL or abs(y - self.table_y) > TUCK_LATERAL_TOL:
                st.failure = "misaligned"
                return
            if st.reached == 1:
                st.reached = 2
        if st.reached == 2 and back_gap < TUCK_GAP:
            st.reached = 3


# ------------------------------------------------------------------------------------------ grocery
BAG_LIFT = 0.14  # grocery_shopping: the shopping bag carried this high above the shelf's lower board (m)
BACK_TABLE_MARGIN = 0.03  # the placed bag's footprint stays this far inside the back table's top
GROCERY_GRASP_PITCH = math.radians(20.0)  # the grocery grasps: shallower than the table tops', in reach at the shelf
BAG_ON_TABLE = 0.3  # the expert sets the bag's centre down this far inside the back table's near edge
# The arm-only segments: name -> (stages of the whole task done before it, the segment's stages). ``shelf``: all of
# the shelf work, the bag lifted; ``bag_place``: the bag, everything in it, starts held by both grippers where the
# mobile expert stops at the back table.
GROCERY_SEGMENTS: dict[str, tuple[int, tuple[str, ...]]] = {
    "shelf": (0, ("grab_pouch_and_chips", "bag_pouch_and_chips", "pick_popcorn", "bag_popcorn", "lift_bag")),
    "bag_place": (5, ("place_bag",)),
}
GROCERY_STANCE_NOISE = (0.05, 0.05, 0.1)  # uniform half ranges of a grocery segment's robot pose (m, m, rad)
# Where the expert leaves each product in the bag (bag frame, x toward the shelf): the pouch and the chip bag in the
# near half, the popcorn bag in the far half.
IN_BAG_XY = {"juice_pouch": (-0.075, 0.09), "chip_bag": (-0.075, -0.09), "popcorn": (0.075, 0.0)}


class GroceryShopping(Task):
    """Bag the groceries from a shelf, then carry the bag to the table behind the robot and set it down there.

    The robot faces the shelf: the juice pouch (left) and the chip bag (right) on the main board, the large popcorn
    bag in its centre, the open shopping bag on the lower board in front; the back table is a low one
    (:data:`scene.BACK_TABLE_HEIGHT`). Stages: ``grab_pouch_and_chips`` (held by one arm each and lifted at the same
    time), ``bag_pouch_and_chips`` (both let go inside the bag), ``pick_popcorn`` (held by both arms, lifted),
    ``bag_popcorn``, ``lift_bag`` (by both handle straps, every product inside, :data:`LIFT_HEIGHT` up),
    ``place_bag`` (standing on the back table, let go at most :data:`SET_DOWN_HEIGHT` above it, every product
    inside). A product that leaves the bag after it was bagged fails as ``spilled``; one off the main board other
    than into the bag, or anything on the floor, as ``dropped``; a bag on its side as ``tipped``. Static layouts
    (:data:`GROCERY_SEGMENTS`): ``shelf`` and ``bag_place``, each from where the mobile expert stands.
    """

    name = "grocery_shopping"
    description = "Put the juice pouch, chip bag and popcorn into the shopping bag and take it to the table behind."
    stages = ("grab_pouch_and_chips", "bag_pouch_and_chips", "pick_popcorn", "bag_popcorn", "lift_bag", "place_bag")
    objects = (*scene.PRODUCTS, "shopping_bag")
    layout_tables = ("back_table",)

    segment: str | None = None  # the static layout's segment of this episode; None: the whole task

    def sample_layout(self, rng: np.random.Generator) -> scene.SceneLayout:
        sx, sy = 0.75 + rng.uniform(-0.02, 0.02), rng.uniform(-0.03, 0.03)

        def jitter(x: float, y: float, d: float = 0.01, yaw: float = 0.08) -> tuple[float, float, float]:
            return (x + rng.uniform(-d, d), y + rng.uniform(-d, d), rng.uniform(-yaw, yaw))

        objects = {
            "juice_pouch": jitter(sx + 0.07, sy + 0.3),
            "chip_bag": jitter(sx + 0.08, sy - 0.3),
            "popcorn": jitter(sx + 0.09, sy, yaw=0.05),
            "shopping_bag": jitter(sx - scene.SHELF_LOW_AHEAD / 2, sy, d=0.005, yaw=0.03),  # on the lower board
        }
        table = (-2.2 + rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2))
        self._bag_at_shelf = objects["shopping_bag"]  # where a held start's bag was lifted from (base frame there)
        robot = (0.0, 0.0, 0.0)
        self.segment = None
        if self.static:
            self.segment = list(GROCERY_SEGMENTS)[int(rng.integers(len(GROCERY_SEGMENTS)))]
            stance = self.table_stance(table, objects["shopping_bag"][0]) if self.segment == "bag_place" else robot
            robot = tuple(float(v) for v in np.add(stance, rng.uniform(-1, 1, 3) * GROCERY_STANCE_NOISE))
        return scene.SceneLayout(
            tables={"back_table": table},
            table_heights={"back_table": scene.BACK_TABLE_HEIGHT},
            objects=objects,
            shelf=(sx, sy),
            robot=robot,
        )

    @staticmethod
    def table_stance(table: tuple[float, float], bag_ahead: float) -> tuple[float, float, float]:
        """Where the expert stops at the back table, facing it (-x): the bag, ``bag_ahead`` in front of the base,
        :data:`BAG_ON_TABLE` inside the table's near edge."""
        return (table[0] + scene.TABLE_HALF[0] - BAG_ON_TABLE + bag_ahead, table[1], math.pi)

    def arrange(self, sim: EmmaSimulation) -> np.ndarray:
        """``bag_place``: the bag, the products standing in it where the expert put them, held by both grippers at
        the carry pose the expert lifts it to (the same base-frame poses), closed on its straps while weightless."""
        if self.segment != "bag_place":
            return READY_JOINTS.copy()
        x, y, yaw = self._bag_at_shelf
        bag = _pose(np.array([x, y, scene.SHELF_LOW_Z]), yaw)  # base frame at the shelf: the robot at the origin
        joints, lifted = READY_JOINTS.copy(), None
        for side, sy in (("left", 1.0), ("right", -1.0)):
            gx, gz = scene.BAG_HANDLE_GRASP  # the strap's grasp site, where the expert pinches it
            strap_y = sy * (scene.BAG_HALF[1] - scene.BAG_WALL / 2)
            site = bag @ (gx, strap_y, 2 * scene.BAG_HALF[2] + scene.BAG_HANDLE_HALF[2] + gz, 1.0)
            grasp = _pose(site[:3], 0.0, pitched_grasp(0.0, GROCERY_GRASP_PITCH))
            joints[slice(0, 6) if side == "left" else slice(7, 13)], lifted = _grasp_and_lift(
                side, grasp, bag, BAG_LIFT
            )
        poses = {"shopping_bag": lifted}
        for name, (bx, by) in IN_BAG_XY.items():
            poses[name] = lifted @ _pose(np.array([bx, by, scene.BAG_WALL + scene.PRODUCT_HALF[name][2] + 0.002]), 0.0)
        return _close_on(sim, joints, ("left", "right"), poses)

    def reset(self, sim: EmmaSimulation) -> TaskStatus:
        super().reset(sim)
        self._bagged: set[str] = set()  # products let go inside the bag
        self._outside = dict.fromkeys(scene.PRODUCTS, 0)  # steps a bagged product has been out of the bag
        self._table = sim.data.body("back_table").xpos[:2].copy()
        self._progress = 0  # stages of the whole task reached
        self._bag_let_go_at = self.obj_pos("shopping_bag")[2]  # the bag's height when last held
        if self.segment is not None:
            self._progress, stages = GROCERY_SEGMENTS[self.segment]
            self.status = TaskStatus(stages)
            if self.segment == "bag_place":
                self._bagged = set(scene.PRODUCTS)
        return self.status

    def bag_frame(self, point: np.ndarray) -> np.ndarray:
        """A world point in the shopping bag's body frame (origin at the centre of its bottom)."""
        bid = self._obj_body["shopping_bag"]
        return self.sim.data.xmat[bid].reshape(3, 3).T @ (np.asarray(point) - self.sim.data.xpos[bid])

    def in_bag(self, name: str, above: bool = False) -> bool:
        """The product's centre within the bag's inner walls, between its floor and its rim (+ 2 cm); ``above``:
        anywhere over the floor (a product let go over the opening falls in)."""
        x, y, z = self.bag_frame(self.obj_pos(name))
        (hx, hy, hz), w = scene.BAG_HALF, scene.BAG_WALL
        return bool(abs(x) < hx - w and abs(y) < hy - w and w < z and (above or z < 2 * hz + 0.02))

    def held_by_both(self, name: str) -> bool:
        """Both arms hold the object, each between both of its finger pads."""
        return all(all(self.sim.pad_contact(side, self._obj_geoms[name])) for side in ("left", "right"))

    def bag_on_table(self) -> bool:
        p = self.obj_pos("shopping_bag")
        inside = np.abs(p[:2] - self._table) < np.subtract(
            scene.TABLE_HALF, max(scene.BAG_HALF[:2]) + BACK_TABLE_MARGIN
        )
        return bool(inside.all() and abs(p[2] - scene.BACK_TABLE_HEIGHT) < 0.005)  # standing on it, not above it

    def _check(self, st: TaskStatus) -> None:
        if not self.obj_upright("shopping_bag"):
            st.failure = "tipped"
            return
        for name in self.objects:  # on the floor, or a product off the main board other than into the bag
            z, off_board = self.obj_pos(name)[2], False
            if name in scene.PRODUCTS and name not in self._bagged:
                loose = self.held(name) is None and not self.held_by_both(name) and not self.in_bag(name, above=True)
                off_board = loose and z < scene.SHELF_MAIN_Z - 0.05
            if z < scene.SHELF_LOW_Z - 0.1 or off_board:
                st.failure, st.info["dropped"] = "dropped", name
                return
        for name in scene.PRODUCTS:
            if name in self._bagged:  # out of the bag and not held back in it: spilled
                out = not self.in_bag(name) and self.held(name) is None and not self.held_by_both(name)
                self._outside[name] = self._outside[name] + 1 if out else 0
                if self._outside[name] > DROP_GRACE_STEPS:
                    st.failure, st.info["spilled"] = "spilled", name
                    return
            elif not self._track_carry(name, self.in_bag(name, above=True) or self.held_by_both(name)):
                return
        k = self._progress
        if k == 0:
            pouch, chips = self.held("juice_pouch"), self.held("chip_bag")
            if pouch and chips and pouch != chips and self._picked("juice_pouch") and self._picked("chip_bag"):
                k = 1
        if k == 1 and all(self._let_go_in_bag(n) for n in ("juice_pouch", "chip_bag")):
            k = 2
        lifted = self.obj_pos("popcorn")[2] > self._start["popcorn"][2] + LIFT_HEIGHT
        if k == 2 and self.held_by_both("popcorn") and lifted:
            k = 3
            self._carried["popcorn"] = 0
        if k == 3 and self._let_go_in_bag("popcorn"):
            k = 4
        bag_up = self.obj_pos("shopping_bag")[2] > scene.SHELF_LOW_Z + LIFT_HEIGHT
        if k == 4 and self.held_by_both("shopping_bag") and bag_up and self._all_in_bag():
            k = 5
        if self.held("shopping_bag") is not None:
            self._bag_let_go_at = self.obj_pos("shopping_bag")[2]
        set_down = self._bag_let_go_at < scene.BACK_TABLE_HEIGHT + SET_DOWN_HEIGHT  # not dropped onto the table
        if k == 5 and self.bag_on_table() and set_down and self.held("shopping_bag") is None and self._all_in_bag():
            k = 6
        self._progress = k
        first = GROCERY_SEGMENTS[self.segment][0] if self.segment is not None else 0
        st.reached = min(k - first, len(st.stages))

    def _let_go_in_bag(self, name: str) -> bool:
        if self.in_bag(name) and self.held(name) is None and not self.held_by_both(name):
            self._bagged.add(name)
            self._carried.pop(name, None)
        return name in self._bagged

    def _all_in_bag(self) -> bool:
        return all(self.in_bag(n) for n in scene.PRODUCTS)


TASKS: dict[str, type[Task]] = {
    "handover_wine": HandoverWine,
    "table_service": TableService,
    "push_chair": PushChair,
    "grocery_shopping": GroceryShopping,
}


class HandoverWineSceneGen(HandoverWine):
    """``handover_wine`` with the person anywhere in a larger 5 m x 2 m area (the paper's unseen scene)."""

    name = "handover_wine_scene_gen"
    person_area = ((-3.0, 2.0), (-4.5, -2.5))


TASKS["handover_wine_scene_gen"] = HandoverWineSceneGen


def make_task(name: str, static: bool = False) -> Task:
    """The task called ``name`` (one of :data:`TASKS`)."""
    if name not in TASKS:
        raise ValueError(f"unknown EMMA task {name!r}; choose one of {sorted(TASKS)}")
    return TASKS[name](static=static)
