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

A held object is rigid with its hand (both hands for the plate; the croissant rides on the plate once put there):
its offset from the palm, in the body frame, is fixed at the grasp. Every palm target of a place is the object's
target plus that offset, so each object lands where the script puts it, on the table top.
Ground truth: each object's position per frame and its holder (:data:`HOLDERS`).
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.envs import scene as task_scene
from lerobot_emma.envs.tasks import TableService
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.locomotion import route, turn_in_place, walk
from lerobot_emma.human_sim.motion import (
    MANIPULATION,
    NAVIGATION,
    Keyframes,
    MotionScript,
    MotionState,
    SceneContext,
    Segment,
    TaskTruth,
    register_motion,
    rz,
    to_body_frame,
)

__all__ = ["HOLDERS", "TableServiceMotion"]

UTENSILS, PLATE = "utensils", "plate"
CROISSANT = task_scene.CROISSANTS[0]  # the oven's front-right croissant (the robot's right arm takes it too)
HOLDERS = {"0": "table", "1": "left hand", "2": "right hand", "3": "both hands", "4": "plate"}
TABLE, LEFT, RIGHT, BOTH, ON_PLATE = range(5)
PALM_ABOVE = 0.045  # palm centre above a grasp point taken from above (utensils, croissant)
PALM_OUTSIDE_RIM = 0.024  # palm centre outside the plate's rim, along the palm normal
STANCE_FROM_EDGE = 0.3  # body centre to the table's near edge while serving
STEP_IN = 0.2  # the last step onto the stance, after a walk that keeps clear of the table
LIFT = 0.12  # carry height of a picked object above where it lay
PLATE_CARRY_X = 0.24  # the carried plate's palms ahead of the body centre (m): the plate's rim near the chest


@register_motion("table_service")
class TableServiceMotion(MotionScript):
    """The scripted table_service behaviour for one scene (see the module docstring)."""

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
        self.start = {name: np.asarray(p[:3], dtype=float) for name, p in objects.items()}  # body origins
        self.start_quat = {name: np.asarray(p[3:], dtype=float) for name, p in objects.items()}  # wxyz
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
        self._holds: dict[str, list[tuple[float, int, np.ndarray]]] = {}  # object -> (from time, holder, offset)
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
        t = self._place(k, t, "rh", CROISSANT, self.croissant_target, oven, holder=ON_PLATE)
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
        holder: int = TABLE,
    ) -> float:
        """Bring ``name`` above ``target``, set it down, let go and withdraw; returns the end time."""
        offset = self._holds[name][-1][2]  # the object's offset from the palm, body frame
        palm = target - rz(np.array(body[2])) @ offset
        look = math.atan2(palm[1] - body[1], palm[0] - body[0])
        t += 0.4
        k.set(t, head=0.6 * look, pitch=self._pitch_table, **{hand: self._carry(hand)})
        t += 0.9
        k.set(t, **{hand: to_body_frame(palm + np.array([0.0, 0.0, 0.06]), body)})
        t += 0.5
        k.set(t, **{hand: to_body_frame(palm, body)})
        self._release(name, t + 0.15, holder)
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

    # ------------------------------------------------------------------ objects
    def _grab(self, name: str, t: float, holder: int, offset: np.ndarray, body_yaw: float) -> None:
        """From ``t`` on, ``name`` is held with ``offset`` (world axes, body at ``body_yaw``) from its grip: the palm,
        or both palms' midpoint for the plate."""
        holds = self._holds.setdefault(name, [(0.0, TABLE, np.zeros(3), 0.0)])
        holds.append((t, holder, rz(np.array(-body_yaw)) @ offset, body_yaw))

    def _release(self, name: str, t: float, holder: int = TABLE) -> None:
        self._holds[name].append((t, holder, np.zeros(3), 0.0))

    def _finish(self, keys: Keyframes, duration: float) -> None:
        super()._finish(keys, duration)
        # Where each object comes to rest when let go: its grip's pose at that moment (on the plate: from the plate).
        self._rest: dict[tuple[str, int], tuple[np.ndarray, float]] = {}
        for name in (PLATE, UTENSILS, CROISSANT):
            holds = self._holds[name]
            for i in range(1, len(holds)):
                if holds[i][1] in (TABLE, ON_PLATE):
                    person = self.person_at(np.array([holds[i][0]]))
                    pos, yaw = self._gripped(person, *holds[i - 1][1:])
                    if holds[i][1] == ON_PLATE:
                        pos = pos - self._poses(person, (PLATE,))[PLATE][0][0]
                    self._rest[(name, i)] = (pos[0], float(yaw[0]))

    def _gripped(
        self, person: MotionState, holder: int, offset: np.ndarray, yaw_at_grasp: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) and yaw changes (N,) of an object gripped by ``holder`` with ``offset``."""
        grip = {LEFT: person.palm[:, 0], RIGHT: person.palm[:, 1], BOTH: person.palm.mean(axis=1)}[holder]
        yaw = person.body[:, 2]
        return grip + np.einsum("nij,j->ni", rz(yaw), offset), yaw - yaw_at_grasp

    def _poses(
        self, person: MotionState, names: tuple[str, ...] = (PLATE, UTENSILS, CROISSANT)
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Objects' positions (N, 3) and yaw changes from their start (N,) at the person's times (the plate first:
        the croissant may ride on it)."""
        t, out = person.t, {}
        for name in names:
            pos, dyaw = np.repeat(self.start[name][None], len(t), axis=0), np.zeros(len(t))
            holds = self._holds[name]
            for i, (t_from, holder, offset, yaw_at_grasp) in enumerate(holds):
                span = (t >= t_from) & (t < (holds[i + 1][0] if i + 1 < len(holds) else np.inf))
                if not span.any() or i == 0:
                    continue
                if holder in (LEFT, RIGHT, BOTH):
                    p, d = self._gripped(person, holder, offset, yaw_at_grasp)
                    pos[span], dyaw[span] = p[span], d[span]
                else:
                    rest, d = self._rest[(name, i)]
                    pos[span] = rest + (out[PLATE][0][span] if holder == ON_PLATE else 0.0)
                    dyaw[span] = d + (out[PLATE][1][span] if holder == ON_PLATE else 0.0)
            out[name] = (pos, dyaw)
        return out

    def holder_at(self, name: str, t: np.ndarray) -> np.ndarray:
        """Who holds ``name`` at times ``t`` (keys of :data:`HOLDERS`)."""
        times = np.array([h[0] for h in self._holds[name]])
        holders = np.array([h[1] for h in self._holds[name]])
        return holders[np.searchsorted(times, np.asarray(t, dtype=float), side="right") - 1]

    def objects_at(self, person: MotionState) -> dict[str, np.ndarray]:
        out = {}
        for name, (pos, dyaw) in self._poses(person).items():
            w, x, y, z = self.start_quat[name]
            c, s = np.cos(dyaw / 2), np.sin(dyaw / 2)  # a turn about z, then the start orientation
            quat = np.column_stack([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])
            out[name] = np.column_stack([pos, quat])
        return out

    def truth(self, state: MotionState) -> TaskTruth:
        return TaskTruth(
            scene={
                "utensils_target": self.utensils_target,
                "plate_target": self.plate_target,
            },
            frames={
                **{f"{name}_position": state.objects[name][:, :3] for name in (UTENSILS, PLATE, CROISSANT)},
                **{f"{name}_holder": self.holder_at(name, state.t) for name in (UTENSILS, PLATE, CROISSANT)},
            },
            legends={"holders": HOLDERS},
        )
