"""``push_chair``: walk up behind the office chair, grasp its two push posts, push it in at the table.

1. ``walk_to_chair`` (navigation): from the robot's start pose of the layout, a turn in place and a walk to the
   stance behind the chair's posts, then a turn into the chair's heading.
2. ``grasp_chair`` (manipulation): both hands to the posts, the head pitched down at them.
3. ``push_in`` (navigation): walking with the chair held (it moves rigidly with the body), onto the table's centre
   line and square to its edge, then straight in until the backrest is at the edge.
4. ``release`` (manipulation): both hands back to the sides and a step back.

The chair is a free body: its pose is ``(x, y, yaw)`` on the floor, (N, 7) position + quaternion to the renderer.
Ground truth: the chair's pose per frame, its start pose, and the table's near edge.
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.envs import scene as task_scene
from lerobot_emma.envs.tasks import TUCK_GAP
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.locomotion import turn_in_place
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
from lerobot_emma.human_sim.motions.handover_wine import PALM_TO_STEM

__all__ = ["CHAIR", "PushChairMotion"]

CHAIR = "office_chair"
STANCE_BEHIND_POSTS = 0.35  # body centre to the posts while pushing (m)
PUSH_SPEED = 0.5  # walking speed with the chair (m/s)


@register_motion("push_chair")
class PushChairMotion(MotionScript):
    """The scripted push_chair behaviour for one scene (see the module docstring)."""

    def __init__(
        self,
        start: tuple[float, float, float],
        chair_start: tuple[float, float, float],
        table_xy: tuple[float, float],
        rng: np.random.Generator,
        config: HumanDemoConfig,
    ):
        super().__init__(config, rng)
        self.start = np.asarray(start, dtype=float)
        self.chair_start = np.asarray(chair_start, dtype=float)
        self.edge_x = float(table_xy[0] - task_scene.TABLE_HALF[0])
        self.table_y = float(table_xy[1])
        self._hold = -task_scene.CHAIR_POSTS[0] + STANCE_BEHIND_POSTS  # chair centre ahead of the body centre
        self._glance = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.45))
        self._script()
        self._chair_left = self._chair_ahead(self.person_at(np.array([self._t_release])).body)[0]  # where it stays

    @classmethod
    def from_scene(cls, scene: SceneContext) -> PushChairMotion:
        return cls(
            start=scene.layout.robot,
            chair_start=scene.layout.objects[CHAIR],
            table_xy=scene.layout.tables["table"],
            rng=scene.rng,
            config=scene.config,
        )

    def _chair_ahead(self, body: np.ndarray) -> np.ndarray:
        """Chair poses (N, 3) held by bodies at ``body`` (N, 3) (x, y, yaw): the inverse of :meth:`_body_behind`."""
        x, y, yaw = body[:, 0], body[:, 1], body[:, 2]
        return np.column_stack([x + self._hold * np.cos(yaw), y + self._hold * np.sin(yaw), yaw])

    def _body_behind(self, chair: np.ndarray) -> np.ndarray:
        """Body pose (x, y, yaw) holding the posts of a chair at ``chair`` (x, y, yaw)."""
        x, y, yaw = chair
        return np.array([x - self._hold * math.cos(yaw), y - self._hold * math.sin(yaw), yaw])

    def _script(self) -> None:
        cfg = self.config
        k = Keyframes()
        r_rest, l_rest = np.array([0.27, -0.19, 0.9]), np.array([0.26, 0.2, 0.86])
        pitch_walk, pitch_grasp, pitch_push = 0.35, 0.8, 0.65  # pushing, the hands stay in view
        stance = self._body_behind(self.chair_start)
        chair_end = np.array([self.edge_x - task_scene.CHAIR_BACK_FRONT - TUCK_GAP / 2, self.table_y, 0.0])
        end = self._body_behind(chair_end)
        # Hands on the posts, in the body frame (constant while pushing: the chair moves with the body).
        left = rz(np.array(stance[2]))[:, 1]
        px, py, _, _ = task_scene.CHAIR_POSTS
        hands = {}
        for side, sy, palm_side in (("rh", -1.0, -1.0), ("lh", 1.0, 1.0)):
            post = np.array([px, sy * py, task_scene.CHAIR_GRASP_HEIGHT])
            world = rz(np.array(self.chair_start[2])) @ post + np.array([*self.chair_start[:2], 0.0])
            hands[side] = to_body_frame(world + palm_side * PALM_TO_STEM * left, stance)

        # 1. walk_to_chair (navigation) --------------------------------------------------------
        x0, y0, yaw0 = self.start
        t = 0.3
        k.set(t, xy=(x0, y0), yaw=yaw0, head=yaw0, pitch=pitch_walk, rh=r_rest, lh=l_rest)
        heading = math.atan2(stance[1] - y0, stance[0] - x0)
        heading = yaw0 + float(np.angle(np.exp(1j * (heading - yaw0))))
        t = turn_in_place(k, t, yaw0, heading, 0.5 * (heading - yaw0), cfg.turn_rate, xy=(x0, y0))
        distance = float(np.hypot(stance[0] - x0, stance[1] - y0))
        t_walk = distance / cfg.walk_speed + 0.6
        for frac_t, frac_d in ((0.2, 0.1), (0.5, 0.5), (0.8, 0.9)):
            xy = (x0 + frac_d * (stance[0] - x0), y0 + frac_d * (stance[1] - y0))
            k.set(t + frac_t * t_walk, xy=xy, head=heading + (self._glance if frac_t == 0.5 else 0.0))
        t += t_walk
        k.set(t, xy=stance[:2], head=heading)
        chair_yaw = heading + float(np.angle(np.exp(1j * (stance[2] - heading))))
        t = turn_in_place(k, t, heading, chair_yaw, 0.5 * (chair_yaw - heading), cfg.turn_rate, xy=stance[:2])
        self.segments.append(Segment("walk_to_chair", NAVIGATION, 0.0, t))

        # 2. grasp_chair (manipulation) --------------------------------------------------------
        t0 = t
        t += 0.3
        k.set(t, pitch=pitch_grasp, rh=r_rest, lh=l_rest)
        t += 1.0
        k.set(t, **hands)
        self._t_grasp = t + 0.1
        t += 0.3
        k.set(t, pitch=pitch_push, **hands)
        self.segments.append(Segment("grasp_chair", MANIPULATION, t0, t))

        # 3. push_in (navigation) --------------------------------------------------------------
        t0 = t
        line = np.array([end[0] - 0.8, self.table_y])  # on the centre line, square to the edge from here
        mid = (stance[:2] + line) / 2
        travel = math.atan2(line[1] - stance[1], line[0] - stance[0])
        for target, yaw in ((mid, travel), (line, 0.0), (end[:2], 0.0)):
            previous = k.keys["xy"][-1][1]
            t += float(np.linalg.norm(target - previous)) / PUSH_SPEED + 0.4
            unwrapped = chair_yaw + float(np.angle(np.exp(1j * (yaw - chair_yaw))))
            k.set(t, xy=target, yaw=unwrapped, head=unwrapped, **hands)
        self._t_release = t + 0.2
        t += 0.3
        k.set(t, **hands)
        self.segments.append(Segment("push_in", NAVIGATION, t0, t))

        # 4. release (manipulation) ------------------------------------------------------------
        t0 = t
        t += 0.6
        k.set(t, rh=r_rest, lh=l_rest, pitch=pitch_walk)
        t += 0.9
        k.set(t, xy=end[:2] - 0.3 * np.array([1.0, 0.0]))
        self.segments.append(Segment("release", MANIPULATION, t0, t))
        self._finish(k, t)

    def chair_at(self, person: MotionState) -> np.ndarray:
        """The chair's pose (x, y, yaw) at the person's times: at its start, pushed (rigid with the body), left."""
        t = person.t
        held = self._chair_ahead(person.body)
        return np.where(
            (t < self._t_grasp)[:, None],
            self.chair_start,
            np.where((t < self._t_release)[:, None], held, self._chair_left),
        )

    def objects_at(self, person: MotionState) -> dict[str, np.ndarray]:
        chair = self.chair_at(person)
        half = chair[:, 2] / 2
        pose = np.column_stack(
            [chair[:, :2], np.zeros(len(chair)), np.cos(half), np.zeros((len(chair), 2)), np.sin(half)]
        )
        return {CHAIR: pose}

    def truth(self, state: MotionState) -> TaskTruth:
        return TaskTruth(
            scene={"chair_start": self.chair_start, "table_edge_x": np.float64(self.edge_x)},
            frames={"chair_pose": self.chair_at(state)},
        )
