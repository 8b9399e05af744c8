"""``handover_wine``: pick the wine glass from the table, walk to the seated person, hand it over, walk away.

1. ``pick_glass`` (manipulation): standing at the table, head pitched down at the glass, the right hand
   reaches, grasps the stem, lifts the glass and brings it close to the chest.
2. ``walk_to_person`` (navigation): a back step, a turn in place toward the recipient led by the head,
   a forward walk (around the table's corner when the straight line would pass it) with a sideways
   head glance, a turn while walking, and a side step into the handover stance facing the recipient.
   Head yaw is decoupled from the walking direction throughout (back step 180 deg, side step 90 deg).
3. ``handover`` (manipulation): the right hand presents the glass with the bowl at the recipient's
   ``person_right_hand_grasp`` site; the recipient takes it (the glass then stays in their hand); the
   hand withdraws to the side.
4. ``walk_away`` (navigation): a turn in place (head first) and a short walk.

Ground truth: the glass position (body origin, base centre) and holder (0 table, 1 demonstrator,
2 recipient) per frame; the glass start, the recipient's grasp site, the glass bowl and grasp heights.
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.geometry import wrap_angle
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.locomotion import CLEARANCE, clearance, route, turn_in_place, walk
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

__all__ = ["GLASS", "PALM_TO_STEM", "HandoverWineMotion"]

GLASS = "wine_glass"  # the free body the demonstrator carries
PALM_TO_STEM = 0.024  # stem axis from the palm centre along the palm normal (m)
TABLE, DEMONSTRATOR, RECIPIENT = 0, 1, 2  # glass holders


@register_motion("handover_wine", "handover_wine_scene_gen")
class HandoverWineMotion(MotionScript):
    """The scripted handover_wine behaviour for one scene (see the module docstring)."""

    implements_work_variation = True

    def __init__(
        self,
        glass_start: np.ndarray,
        recipient_grasp: np.ndarray,
        recipient_pose: tuple[float, float, float],
        glass_bowl_height: float,
        glass_grasp_height: float,
        rng: np.random.Generator,
        config: HumanDemoConfig,
        obstacles: list[tuple[np.ndarray, np.ndarray]] | None = None,
    ):
        super().__init__(config, rng)
        self.obstacles = [(np.asarray(c, dtype=float), np.asarray(h, dtype=float)) for c, h in (obstacles or [])]
        self.glass_start = np.asarray(glass_start, dtype=float)
        self.recipient_grasp = np.asarray(recipient_grasp, dtype=float)
        self.recipient_pose = tuple(float(v) for v in recipient_pose)
        self.bowl_h, self.grasp_h = float(glass_bowl_height), float(glass_grasp_height)
        self._glance = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.45, 0.7))
        self._side = float(rng.choice([-1.0, 1.0]))
        self._away_turn = float(rng.choice([-1.0, 1.0]) * rng.uniform(2.3, 2.9))
        # The stance at the table (offset in the glass's frame, heading) and the back step: drawn only when the config
        # varies them, so that the default person's seeds stay as they were.
        self._stance_offset, self._stance_yaw, self._back_step = np.zeros(2), 0.0, config.back_step_m[0]
        if config.varies_work:
            self._stance_offset = rng.uniform(-1.0, 1.0, 2) * config.stance_jitter_m
            self._stance_yaw = float(rng.uniform(-1.0, 1.0) * config.stance_jitter_rad)
            self._back_step = float(rng.uniform(*config.back_step_m))
        self._script()

    @classmethod
    def from_scene(cls, scene: SceneContext) -> HandoverWineMotion:
        model, data = scene.model, scene.data
        return cls(
            glass_start=data.xpos[model.body(GLASS).id].copy(),
            recipient_grasp=data.site("person_right_hand_grasp").xpos.copy(),
            recipient_pose=scene.layout.person,
            glass_bowl_height=float(model.site_pos[model.site("wine_glass_bowl").id][2]),
            glass_grasp_height=float(model.site_pos[model.site("wine_glass_grasp").id][2]),
            rng=scene.rng,
            config=scene.config,
            obstacles=scene.table_obstacles,
        )

    def _script(self) -> None:
        cfg = self.config
        k = Keyframes()
        g = self.glass_start
        stem = g + np.array([0.0, 0.0, self.grasp_h])
        # Handover stance first (fixed by the recipient), then the table stance.
        rx, ry, ryaw = self.recipient_pose
        yaw_h = ryaw + math.pi
        to_rec = rz(np.array(ryaw))[:2, :2]
        rec_local = to_body_frame(self.recipient_grasp, np.array([rx, ry, ryaw]))[:2]  # grasp site, recipient frame
        want = np.array([0.44, -0.12])  # where our right palm-ish point should meet it, our frame
        stance_h = np.array([rx, ry]) + to_rec @ (rec_local + want)  # recipient-frame offset, facing each other
        yaw0 = self._stance_yaw
        body0 = np.array(
            [*(g[:2] + rz(np.array(yaw0))[:2, :2] @ (np.array([-0.45, 0.12]) + self._stance_offset)), yaw0]
        )
        # palm for grasping the stem: palm normal (+y body for the right hand) points to the stem
        left0 = rz(np.array(yaw0))[:, 1]
        palm_grasp = stem - PALM_TO_STEM * left0
        fwd0 = rz(np.array(yaw0))[:, 0]
        look = wrap_angle(math.atan2(g[1] - body0[1], g[0] - body0[0]) - yaw0)  # the glass's bearing from the body

        r_rest = np.array([0.27, -0.19, 0.9])
        l_rest = np.array([0.26, 0.2, 0.86])
        r_carry = np.array([0.15, -0.05, 1.0])  # close to the chest: turning in place barely moves it
        r_side, l_side = np.array([0.03, -0.22, 0.84]), np.array([0.03, 0.22, 0.84])
        pitch_table, pitch_walk, pitch_hand = 0.85, 0.35, 0.62

        # 1. pick_glass (manipulation) ---------------------------------------------------------
        t = 0.0
        k.set(t, xy=body0[:2], yaw=yaw0, head=yaw0 + look * 0.7, pitch=pitch_table, rh=r_rest, lh=l_rest)
        t = 0.6
        k.set(t, rh=r_rest)
        t = 1.5
        k.set(t, rh=to_body_frame(palm_grasp - 0.08 * fwd0 + np.array([0, 0, 0.03]), body0))
        t = 2.0
        k.set(t, rh=to_body_frame(palm_grasp, body0), head=yaw0 + look * 0.8)
        self._t_grasp = 2.3
        t = 2.3
        k.set(t, rh=to_body_frame(palm_grasp, body0), pitch=pitch_table)
        t = 3.0
        k.set(t, rh=to_body_frame(palm_grasp + np.array([0, 0, 0.15]), body0))
        t = 3.7
        k.set(t, rh=r_carry, head=yaw0, pitch=pitch_walk, lh=l_rest, xy=body0[:2], yaw=yaw0)
        self.segments.append(Segment("pick_glass", MANIPULATION, 0.0, t))

        # 2. walk_to_person (navigation) -------------------------------------------------------
        t0 = t
        back = body0[:2] - self._back_step * fwd0[:2]
        t += 2.0 * self._back_step  # 0.5 m/s
        k.set(t, xy=back, lh=l_side)
        # turn in place toward the first walking waypoint, the head leading
        side_dir = rz(np.array(yaw_h))[:2, 1] * self._side  # side step from stance_h + side offset
        pre = stance_h + 0.5 * side_dir
        path = route(back, pre, self.obstacles)
        yaw_w = math.atan2(path[1][1] - back[1], path[1][0] - back[0])
        turn = float(np.angle(np.exp(1j * (yaw_w - yaw0))))
        yaw_w = yaw0 + turn
        t = turn_in_place(k, t, yaw0, yaw_w, math.copysign(min(abs(turn), 0.9), turn), cfg.turn_rate, xy=back)
        k.set(t, pitch=pitch_walk)
        # forward walk (around the table if needed), a head glance, a turn while walking into the handover heading
        t, yaw_hh = walk(k, t, path, yaw_w, yaw_h, cfg.walk_speed, glance=self._glance)
        k.set(t, pitch=pitch_walk)
        # side step into the stance
        t += 0.5 / 0.45 + 0.3
        k.set(t, xy=stance_h, yaw=yaw_hh, head=yaw_hh, pitch=pitch_hand, rh=r_carry)
        self.segments.append(Segment("walk_to_person", NAVIGATION, t0, t))

        # 3. handover (manipulation) -----------------------------------------------------------
        t0 = t
        body_h = np.array([*stance_h, yaw_hh])
        left_h = rz(np.array(yaw_hh))[:, 1]
        base_h = self.recipient_grasp - np.array([0.0, 0.0, self.bowl_h])
        palm_h = base_h + np.array([0.0, 0.0, self.grasp_h]) - PALM_TO_STEM * left_h
        t += 0.3
        k.set(t, rh=r_carry)
        t += 1.0
        k.set(t, rh=to_body_frame(palm_h, body_h))
        self._t_release = t + 0.25
        t += 0.45
        k.set(t, rh=to_body_frame(palm_h, body_h))
        t += 0.4
        k.set(t, rh=to_body_frame(palm_h - 0.06 * left_h, body_h) - np.array([0.1, 0.0, 0.0]))
        t += 0.7
        k.set(t, rh=r_side, xy=stance_h, yaw=yaw_hh, head=yaw_hh, pitch=pitch_hand)
        self.segments.append(Segment("handover", MANIPULATION, t0, t))

        # 4. walk_away (navigation) ------------------------------------------------------------
        t0 = t
        yaw_a = yaw_hh + self._away_turn
        lead = math.copysign(0.8, self._away_turn)
        t = turn_in_place(k, t, yaw_hh, yaw_a, lead, cfg.turn_rate, xy=stance_h, pitch=pitch_walk)
        away = stance_h + 1.2 * np.array([math.cos(yaw_a), math.sin(yaw_a)])
        for _ in range(6):  # stop short of the table rather than walk into it
            if clearance(stance_h, away, self.obstacles) >= CLEARANCE - 0.05:
                break
            away = stance_h + 0.7 * (away - stance_h)
        t_walk = float(np.linalg.norm(away - stance_h)) / cfg.walk_speed + 0.6
        for frac_t, frac_d in ((0.2, 0.1), (0.5, 0.5), (0.8, 0.9)):
            k.set(t + frac_t * t_walk, xy=stance_h + frac_d * (away - stance_h))
        t += t_walk
        k.set(t, xy=away)
        t += 0.2
        self.segments.append(Segment("walk_away", NAVIGATION, t0, t))
        self._finish(k, t)

    def _carried(self, palm_right: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """The glass origin held by the right palm (N, 3) of a body facing ``yaw`` (N,)."""
        left = rz(yaw)[..., :, 1]
        return palm_right + PALM_TO_STEM * left - np.array([0.0, 0.0, self.grasp_h])

    def holder_at(self, t: np.ndarray) -> np.ndarray:
        """Who holds the glass at times ``t``: 0 the table, 1 the demonstrator, 2 the recipient."""
        t = np.asarray(t, dtype=float)
        return np.where(t < self._t_grasp, TABLE, np.where(t < self._t_release, DEMONSTRATOR, RECIPIENT))

    def objects_at(self, person: MotionState) -> dict[str, np.ndarray]:
        holder = self.holder_at(person.t)
        carried = self._carried(person.palm[:, 1], person.hand_yaw)
        sp = self.channels_at(np.array([self._t_release]), "xy", "yaw", "rh")
        palm = rz(sp["yaw"][0, 0]) @ sp["rh"][0] + np.array([*sp["xy"][0], 0.0])
        released = self._carried(palm, sp["yaw"][0, 0])
        glass = np.where(
            (holder == TABLE)[:, None],
            self.glass_start,
            np.where((holder == DEMONSTRATOR)[:, None], carried, released),
        )
        return {GLASS: glass}

    def truth(self, state: MotionState) -> TaskTruth:
        return TaskTruth(
            scene={
                "glass_start": self.glass_start,
                "recipient_grasp": self.recipient_grasp,
                "glass_bowl_height": np.float64(self.bowl_h),
                "glass_grasp_height": np.float64(self.grasp_h),
            },
            frames={"glass_position": state.objects[GLASS], "glass_holder": self.holder_at(state.t)},
            legends={"glass_holders": {"0": "table", "1": "demonstrator", "2": "recipient"}},
        )
