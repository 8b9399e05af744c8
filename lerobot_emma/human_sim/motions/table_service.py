"""``table_service``: utensils left of the dining mat, a croissant from the oven onto the plate, the plate to the mat.

The kitchen table (utensils, plate, open oven with croissants) and the dining table (mat, wine glass) stand 2 m
apart along y, both served facing +x, as the robot does (:class:`lerobot_emma.envs.tasks.TableService`).

1. ``pick_utensils`` (manipulation): at the kitchen table, head down, the left hand takes the utensils.
2. ``walk_to_dining`` (navigation): a back step, a turn, a walk to the dining table, a step in.
3. ``place_utensils`` (manipulation): the left hand lays them left of the mat and withdraws.
4. ``walk_to_kitchen`` (navigation): the same way back, to a stance between the oven and the plate.
5. ``pick_croissant`` / ``place_croissant`` (manipulation): the right hand takes the front-right croissant out of
   the oven and puts it on the plate.
6. ``pick_plate`` (manipulation): both hands take the plate by its rim and lift it.
7. ``carry_plate`` (navigation): to the dining table, the plate held level in front of the chest.
8. ``place_plate`` (manipulation): the plate set down on the mat's centre, the hands back to the sides.

A held object is rigid with its hand (both hands for the plate; the croissant rides on the plate once put there,
:mod:`lerobot_emma.human_sim.holding`). Every palm target of a place is the object's target plus its offset from the
palm, so each object lands where the script puts it, on the table top.
Ground truth: each object's position per frame and its holder (:data:`lerobot_emma.human_sim.holding.HOLDERS`).
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.envs import scene as task_scene
from lerobot_emma.envs.tasks import TableService
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.holding import BOTH, HOLDERS, LEFT, RIGHT, CarryingScript
from lerobot_emma.human_sim.locomotion import route, turn_in_place, walk
from lerobot_emma.human_sim.motion import (
    MANIPULATION,
    NAVIGATION,
    Keyframes,
    MotionState,
    SceneContext,
    Segment,
    TaskTruth,
    register_motion,
    rz,
    to_body_frame,
)

__all__ = ["TableServiceMotion"]

UTENSILS, PLATE = "utensils", "plate"
CROISSANT = task_scene.CROISSANTS[0]  # the oven's front-right croissant (the robot's right arm takes it too)
PALM_ABOVE = 0.045  # palm centre above a grasp point taken from above (utensils, croissant)
PALM_OUTSIDE_RIM = 0.024  # palm centre outside the plate's rim, along the palm normal
STANCE_FROM_EDGE = 0.3  # body centre to the table's near edge while serving
STEP_IN = 0.2  # the last step onto the stance, after a walk that keeps clear of the table
LIFT = 0.12  # carry height of a picked object above where it lay
PLATE_CARRY_X = 0.24  # the carried plate's palms ahead of the body centre (m): the plate's rim near the chest


@register_motion("table_service")
class TableServiceMotion(CarryingScript):
    """The scripted table_service behaviour for one scene (see the module docstring)."""

    carried = (PLATE, UTENSILS, CROISSANT)  # the plate first: the croissant rides on it

    def __init__(
        self,
        objects: dict[str, np.ndarray],  # name -> body pose (x, y, z, qw, qx, qy, qz)
        kitchen_xy: tuple[float, float],
        dining_xy: tuple[float, float],
        mat_xy: tuple[float, float],
        rng: np.random.Generator,
        config: HumanDemoConfig,
        obstacles: list[tuple[np.ndarray, np.ndarray]],
    ):
        super().__init__(config, rng)
        self._start_objects(objects)
        self.obstacles = obstacles
        edge = kitchen_xy[0] - task_scene.TABLE_HALF[0] - STANCE_FROM_EDGE
        self.utensils_target = np.array([*TableService.utensils_place_xy(mat_xy), self.start[UTENSILS][2]])
        self.plate_target = np.array([*mat_xy, self.start[PLATE][2]])
        croissant_on_plate = task_scene.PLATE_FLOOR + task_scene.CROISSANT_HALF[2] + 0.001
        self.croissant_target = self.start[PLATE] + np.array([0.0, 0.0, croissant_on_plate])
        # Stances: the utensils on the left; between the oven and the plate; the mat centre ahead.
        self.stances = {
            "utensils": np.array([edge, self.start[UTENSILS][1] - 0.18 + rng.uniform(-0.03, 0.03), 0.0]),
            "oven": np.array([edge, 0.5 * (self.start[CROISSANT][1] + self.start[PLATE][1]) + 0.08, 0.0]),
            "dining": np.array([dining_xy[0] - task_scene.TABLE_HALF[0] - STANCE_FROM_EDGE, mat_xy[1] + 0.05, 0.0]),
        }
        self._glances = rng.choice([-1.0, 1.0], 3) * rng.uniform(0.3, 0.6, 3)
        self._script()

    @classmethod
    def from_scene(cls, scene: SceneContext) -> TableServiceMotion:
        model, data = scene.model, scene.data
        objects = {
            name: np.concatenate([data.xpos[model.body(name).id], data.xquat[model.body(name).id]])
            for name in (UTENSILS, PLATE, CROISSANT)
        }
        return cls(
            objects=objects,
            kitchen_xy=scene.layout.tables["kitchen_table"],
            dining_xy=scene.layout.tables["dining_table"],
            mat_xy=scene.layout.mats["dining_mat"],
            rng=scene.rng,
            config=scene.config,
            obstacles=scene.table_obstacles,
        )

    # ------------------------------------------------------------------ script
    def _script(self) -> None:
        k = Keyframes()
        self._rest = {"rh": np.array([0.27, -0.19, 0.9]), "lh": np.array([0.26, 0.2, 0.86])}
        self._side = {"rh": np.array([0.03, -0.22, 0.84]), "lh": np.array([0.03, 0.22, 0.84])}
        self._pitch_table, self._pitch_walk = 0.85, 0.35
        utensils, oven, dining = self.stances["utensils"], self.stances["oven"], self.stances["dining"]
        t = 0.0
        k.set(t, xy=utensils[:2], yaw=0.0, head=0.0, pitch=self._pitch_table, **self._rest)

        # 1. pick_utensils (manipulation)
        grasp = self.start[UTENSILS] + np.array([0.0, 0.0, task_scene.UTENSILS_HALF[2] + PALM_ABOVE])
        t = self._pick(k, t + 0.5, "lh", UTENSILS, grasp, utensils, LEFT)
        k.set(t, **{"lh": self._carry("lh")})
        self.segments.append(Segment("pick_utensils", MANIPULATION, 0.0, t))
        # 2. walk_to_dining (navigation)
        t = self._walk(k, t, utensils, dining, "walk_to_dining", self._glances[0])
        # 3. place_utensils (manipulation)
        t0 = t
        t = self._place(k, t, "lh", UTENSILS, self.utensils_target, dining)
        self.segments.append(Segment("place_utensils", MANIPULATION, t0, t))
        # 4. walk_to_kitchen (navigation)
        t = self._walk(k, t, dining, oven, "walk_to_kitchen", self._glances[1])
        # 5. pick_croissant / place_croissant (manipulation)
        t0 = t
        grasp = self.start[CROISSANT] + np.array([0.0, 0.0, task_scene.CROISSANT_HALF[2] + PALM_ABOVE])
        t = self._pick(k, t, "rh", CROISSANT, grasp, oven, RIGHT, lift=0.05)  # low: out under the oven's top
        self.segments.append(Segment("pick_croissant", MANIPULATION, t0, t))
        t0 = t
        t = self._place(k, t, "rh", CROISSANT, self.croissant_target, oven, on=PLATE)
        self.segments.append(Segment("place_croissant", MANIPULATION, t0, t))
        # 6. pick_plate (manipulation): both palms outside the rim, facing each other
        t0 = t
        rim = task_scene.PLATE_RIM_HEIGHT
        left = rz(np.array(oven[2]))[:, 1]
        palms = {
            "lh": self.start[PLATE] + np.array([0.0, 0.0, rim]) + (task_scene.PLATE_RADIUS + PALM_OUTSIDE_RIM) * left,
            "rh": self.start[PLATE] + np.array([0.0, 0.0, rim]) - (task_scene.PLATE_RADIUS + PALM_OUTSIDE_RIM) * left,
        }
        approach = {h: to_body_frame(p + np.array([0.0, 0.0, 0.06]) - 0.04 * left * s, oven)
                    for (h, p), s in zip(palms.items(), (-1.0, 1.0), strict=True)}  # fmt: skip
        t += 0.9
        k.set(t, **approach)
        t += 0.6
        k.set(t, **{h: to_body_frame(p, oven) for h, p in palms.items()})
        self._grab(PLATE, t + 0.15, BOTH, self.start[PLATE] - 0.5 * (palms["lh"] + palms["rh"]), oven[2])
        t += 0.4
        k.set(t, **{h: to_body_frame(p, oven) for h, p in palms.items()})
        t += 0.8
        lifted = {h: to_body_frame(p + np.array([0.0, 0.0, LIFT]), oven) for h, p in palms.items()}
        k.set(t, **lifted)
        t += 0.7  # in to the chest: turning, the plate then sweeps little (and slowly: it is carried level)
        carried = {h: np.array([PLATE_CARRY_X, p[1], p[2] + 0.06]) for h, p in lifted.items()}
        k.set(t, pitch=self._pitch_walk + 0.1, **carried)
        self.segments.append(Segment("pick_plate", MANIPULATION, t0, t))
        # 7. carry_plate (navigation)
        t = self._walk(k, t, oven, dining, "carry_plate", None, hands=carried, turn_rate=0.6 * self.config.turn_rate)
        # 8. place_plate (manipulation)
        t0 = t
        offset = self.plate_target - self.start[PLATE]  # the palms move with the plate, the body faces +x as before
        down = {h: to_body_frame(p + offset, dining) for h, p in palms.items()}
        t += 0.4
        k.set(t, pitch=self._pitch_table, **carried)
        t += 0.9
        k.set(t, **{h: p + np.array([0.0, 0.0, 0.06]) for h, p in down.items()})
        t += 0.6
        k.set(t, **down)
        self._release(PLATE, t + 0.15)
        t += 0.4
        k.set(t, **down)
        t += 0.5
        k.set(t, **{h: down[h] + np.array([0.0, 0.06 * s, 0.05]) for h, s in (("lh", 1.0), ("rh", -1.0))})
        t += 0.8
        k.set(t, pitch=self._pitch_walk + 0.2, **self._side)
        self.segments.append(Segment("place_plate", MANIPULATION, t0, t))
        self._finish(k, t)

    def _carry(self, hand: str) -> np.ndarray:
        """A one-handed carry pose close to the chest (turning in place barely moves it)."""
        return np.array([0.15, 0.05 if hand == "lh" else -0.05, 1.0])

    def _pick(
        self,
        k: Keyframes,
        t: float,
        hand: str,
        name: str,
        palm_grasp: np.ndarray,
        body: np.ndarray,
        holder: int,
        lift: float = LIFT,
    ) -> float:
        """Reach above ``name``, close on it, lift it ``lift``; returns the end time."""
        fwd = rz(np.array(body[2]))[:, 0]
        look = math.atan2(palm_grasp[1] - body[1], palm_grasp[0] - body[0])
        t += 0.5
        k.set(t, head=0.6 * look, pitch=self._pitch_table, **{hand: self._rest[hand]})
        t += 0.9
        k.set(t, **{hand: to_body_frame(palm_grasp - 0.08 * fwd + np.array([0.0, 0.0, 0.04]), body)})
        t += 0.5
        k.set(t, **{hand: to_body_frame(palm_grasp, body)})
        self._grab(name, t + 0.15, holder, self.start[name] - palm_grasp, body[2])
        t += 0.35
        k.set(t, **{hand: to_body_frame(palm_grasp, body)})
        t += 0.7
        k.set(t, head=0.0, **{hand: to_body_frame(palm_grasp + np.array([0.0, 0.0, lift]), body)})
        return t

    def _place(
        self,
        k: Keyframes,
        t: float,
        hand: str,
        name: str,
        target: np.ndarray,
        body: np.ndarray,
        on: str = "",
    ) -> float:
        """Bring ``name`` above ``target``, set it down (``on`` another object), let go, withdraw; returns the end."""
        offset = self._holds[name][-1][2]  # the object's offset from the palm, body frame
        palm = target - rz(np.array(body[2])) @ offset
        look = math.atan2(palm[1] - body[1], palm[0] - body[0])
        t += 0.4
        k.set(t, head=0.6 * look, pitch=self._pitch_table, **{hand: self._carry(hand)})
        t += 0.9
        k.set(t, **{hand: to_body_frame(palm + np.array([0.0, 0.0, 0.06]), body)})
        t += 0.5
        k.set(t, **{hand: to_body_frame(palm, body)})
        self._release(name, t + 0.15, on)
        t += 0.35
        k.set(t, **{hand: to_body_frame(palm, body)})
        t += 0.5
        k.set(t, **{hand: to_body_frame(palm + np.array([-0.06, 0.0, 0.08]), body)})
        t += 0.6
        k.set(t, head=0.0, **{hand: self._rest[hand]})
        return t

    def _walk(
        self,
        k: Keyframes,
        t: float,
        start: np.ndarray,
        stance: np.ndarray,
        name: str,
        glance: float | None,
        hands: dict[str, np.ndarray] | None = None,
        turn_rate: float | None = None,
    ) -> float:
        """Back step, turn in place, walk clear of the tables to ``STEP_IN`` short of ``stance``, step in."""
        cfg, t0 = self.config, t
        hold = hands if hands is not None else {}
        back = start[:2] - 0.35 * np.array([math.cos(start[2]), math.sin(start[2])])
        pre = stance[:2] - STEP_IN * np.array([math.cos(stance[2]), math.sin(stance[2])])
        k.set(t, xy=start[:2], yaw=start[2], **hold)  # the body held still through the manipulation before
        t += 0.8
        k.set(t, xy=back, pitch=self._pitch_walk, **hold)
        path = route(back, pre, self.obstacles)
        turn = float(np.angle(np.exp(1j * (math.atan2(path[1][1] - back[1], path[1][0] - back[0]) - start[2]))))
        heading = start[2] + turn
        lead = math.copysign(min(abs(turn), 0.9), turn)
        t = turn_in_place(k, t, start[2], heading, lead, turn_rate or cfg.turn_rate, xy=back, **hold)
        t, yaw = walk(k, t, path, heading, stance[2], cfg.walk_speed, glance=glance)
        t += STEP_IN / 0.4 + 0.3
        k.set(t, xy=stance[:2], yaw=yaw, head=yaw, pitch=self._pitch_walk, **hold)
        self.segments.append(Segment(name, NAVIGATION, t0, t))
        return t

    def truth(self, state: MotionState) -> TaskTruth:
        return TaskTruth(
            scene={
                "utensils_target": self.utensils_target,
                "plate_target": self.plate_target,
            },
            frames=self.carried_truth(state),
            legends={"holders": HOLDERS},
        )
