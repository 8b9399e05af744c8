"""Scripted demonstrators for the EMMA tasks: arm motions by ``mink`` IK, base by a unicycle go-to-pose.

The expert is privileged (it reads object and person poses from the simulator, as scripted ALOHA policies
do) but acts only through the 16-D robot command: joint targets for the position servos, gripper openings
and base (v, omega). Objects are grasped by finger contact and friction only.

Modes
    ``mobile``  the whole task, navigation included (Mobile ALOHA-style whole-task data).
    ``static``  the arm-only segments with the base still (static robot manipulation data), in the task's
                ``static`` layouts (``Task(static=True)``): handover_wine's pick (up to the carry pose) or
                handover (from it, with the person where a mobile approach leaves them); table_service's four
                (utensils picked, placed; croissant served and plate lifted; plate placed); grocery_shopping's two
                (everything at the shelf up to the bag lifted; the bag set down on the back table); push_chair has
                none (mobile only).

Each script is a Python generator of commands; :meth:`ScriptedExpert.act` returns the next one (and holds
the last targets, base still, once the script is over).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lerobot_emma.envs import mjcf, scene
from lerobot_emma.envs.ik import GRASP_DEPTH, GRASP_PITCH, SIDE_GRASP, default_arm_ik, pitched_grasp, rot_z
from lerobot_emma.envs.sim import READY_ARM, EmmaSimulation
from lerobot_emma.envs.tasks import (
    BAG_LIFT,
    CARRY_EE,
    CROISSANT_GRASP_DEPTH,
    GROCERY_GRASP_PITCH,
    HANDOVER_PRESENT,
    HANDOVER_RADIUS,
    IN_BAG_XY,
    PLATE_GRASP_DZ,
    PLATE_LIFT,
    TUCK_GAP,
    UTENSILS_GRASP_DZ,
    UTENSILS_LIFT,
    UTENSILS_PITCH,
    GroceryShopping,
    HandoverWine,
    PushChair,
    TableService,
    Task,
    presenting_base_xy,
)

__all__ = ["EXPERT_MODES", "ScriptedExpert"]

EXPERT_MODES = ("mobile", "static")
EE_SPEED = 0.3  # m/s of Cartesian arm moves
JOINT_SPEED = 0.6  # rad/s: the largest joint change of a move sets its duration too (servos lag faster moves)
V_MAX, OMEGA_MAX, ACCEL, ALPHA = 0.9, 0.7, 1.2, 1.2  # expert's navigation limits (m/s, rad/s, m/s^2, rad/s^2)
CHAIR_GRASP_DEPTH = 0.003  # m the gripper reaches past a push post: the gripper housing stops a deeper post
CHAIR_HOLD_X = 0.62  # base-frame x of the chair's push posts while the robot holds them
HANDOVER_WAYPOINT = (0.0, -1.0)  # clear of the table, on the way to the person area


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class ScriptedExpert:
    """Task script producing 16-D robot commands from the simulator state."""

    def __init__(self, task: Task, sim: EmmaSimulation, mode: str = "mobile"):
        if mode not in EXPERT_MODES:
            raise ValueError(f"expert mode must be one of {EXPERT_MODES}, got {mode!r}")
        self.task, self.sim, self.mode = task, sim, mode
        self.ik = default_arm_ik()
        self.reset()

    def reset(self) -> None:
        """Restart the script from the simulator's current state (call after the env reset)."""
        self.q = self.sim.commanded_joints()  # the servo targets (14): a gripper closed at reset stays squeezing
        self.v = self.omega = 0.0
        self.done = False
        if isinstance(self.task, HandoverWine):
            self._script = self._handover()
        elif isinstance(self.task, TableService):
            self._script = self._table_service()
        elif isinstance(self.task, GroceryShopping):
            self._script = self._grocery_shopping()
        elif isinstance(self.task, PushChair):
            if self.mode == "static":
                raise ValueError("push_chair has no arm-only segment: its expert runs in mobile mode only")
            self._script = self._push_chair()
        else:  # pragma: no cover - every registered task has a script
            raise ValueError(f"no expert script for task {self.task.name!r}")

    def act(self) -> np.ndarray:
        """The next 16-D command."""
        try:
            return next(self._script)
        except StopIteration:
            self.done = True
            return self._cmd()

    # ---------------------------------------------------------------- primitives
    def _cmd(self, v: float = 0.0, omega: float = 0.0) -> np.ndarray:
        self.v, self.omega = v, omega
        return np.concatenate([self.q, [v, omega]])

    def _arm(self, side: str) -> slice:
        return slice(0, 6) if side == "left" else slice(7, 13)

    def _grip_index(self, side: str) -> int:
        return 6 if side == "left" else 13

    def ee_pose(self, side: str) -> np.ndarray:
        """Base-frame pose of the commanded gripper."""
        return self.ik.ee_in_base(side, self.q[self._arm(side)])

    def to_base(self, world_point: np.ndarray) -> np.ndarray:
        """A world point in the base frame of the current odometry pose."""
        x, y, th = self.sim.base_pose()
        c, s = math.cos(th), math.sin(th)
        d = np.asarray(world_point, dtype=np.float64) - (x, y, 0.0)
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])

    def hold(self, steps: int) -> Iterator[np.ndarray]:
        for _ in range(steps):
            yield self._cmd()

    def grip(self, side: str, opening: float, steps: int = 15) -> Iterator[np.ndarray]:
        start = self.q[self._grip_index(side)]
        for k in range(1, steps + 1):
            self.q[self._grip_index(side)] = start + (opening - start) * k / steps
            yield self._cmd()

    def arm_to(
        self, side: str, position: np.ndarray, rotation: np.ndarray, speed: float = EE_SPEED, stop=None
    ) -> Iterator[np.ndarray]:
        """Straight-line Cartesian move of one gripper to a base-frame pose (IK every step)."""
        start = self.ee_pose(side)
        p0, p1 = start[:3, 3], np.asarray(position, dtype=np.float64)
        r0 = Rotation.from_matrix(start[:3, :3])
        slerp = Slerp([0.0, 1.0], Rotation.concatenate([r0, Rotation.from_matrix(rotation)]))
        angle = float((r0.inv() * Rotation.from_matrix(rotation)).magnitude())
        dist = max(float(np.linalg.norm(p1 - p0)), 0.15 * angle)
        q_end, _ = self.ik.solve(side, p1, rotation, self.q[self._arm(side)], iters=60)
        joint_dist = float(np.abs(q_end - self.q[self._arm(side)]).max())
        steps = max(8, int(math.ceil(max(dist / speed, joint_dist / JOINT_SPEED) * self.sim.fps)))
        for k in range(1, steps + 1):
            a = 0.5 - 0.5 * math.cos(math.pi * k / steps)  # smooth start and stop
            rot = slerp([a]).as_matrix()[0]
            q, _ = self.ik.solve(side, p0 + a * (p1 - p0), rot, self.q[self._arm(side)], iters=20)
            self.q[self._arm(side)] = q
            yield self._cmd()
            if stop is not None and stop():
                return

    def servo_point(self, side: str, error, tol: float, steps: int = 90) -> Iterator[np.ndarray]:
        """Closed-loop correction: shift the gripper by the measured base-frame error until it is below tol."""
        for _ in range(steps):
            e = error()
            if np.linalg.norm(e) < tol:
                return
            pose = self.ee_pose(side)
            step = e * min(1.0, 0.01 / max(np.linalg.norm(e), 1e-9)) * 0.8
            q, _ = self.ik.solve(side, pose[:3, 3] + step, pose[:3, :3], self.q[self._arm(side)], iters=10)
            self.q[self._arm(side)] = q
            yield self._cmd()

    def arm_joints_to(self, side: str, q_target: np.ndarray, steps: int = 30) -> Iterator[np.ndarray]:
        q0 = self.q[self._arm(side)].copy()
        steps = max(steps, int(math.ceil(float(np.abs(np.asarray(q_target) - q0).max()) / JOINT_SPEED * self.sim.fps)))
        for k in range(1, steps + 1):
            a = 0.5 - 0.5 * math.cos(math.pi * k / steps)
            self.q[self._arm(side)] = q0 + a * (np.asarray(q_target) - q0)
            yield self._cmd()

    def turn_to(self, heading: float, tol: float = 0.02) -> Iterator[np.ndarray]:
        w = 0.0
        for _ in range(int(10 * self.sim.fps)):
            err = _wrap(heading - self.sim.base_pose()[2])
            if abs(err) < tol and abs(w) < 0.05:
                break
            target = float(np.clip(2.0 * err, -OMEGA_MAX, OMEGA_MAX))
            w += float(np.clip(target - w, -ALPHA / self.sim.fps, ALPHA / self.sim.fps))
            yield self._cmd(0.0, w)
        yield self._cmd()

    def drive_to(self, goal_xy: tuple[float, float], tol: float = 0.02, v_max: float = V_MAX) -> Iterator[np.ndarray]:
        """Turn toward a point, then drive to it with heading correction and a speed ramp."""
        x, y, _ = self.sim.base_pose()
        if np.hypot(goal_xy[0] - x, goal_xy[1] - y) < tol:
            return
        yield from self.turn_to(math.atan2(goal_xy[1] - y, goal_xy[0] - x), tol=0.03)
        v = 0.0
        for _ in range(int(30 * self.sim.fps)):
            x, y, th = self.sim.base_pose()
            dx, dy = goal_xy[0] - x, goal_xy[1] - y
            along = math.cos(th) * dx + math.sin(th) * dy
            if along < tol:
                break
            err = _wrap(math.atan2(dy, dx) - th) if np.hypot(dx, dy) > 0.1 else 0.0
            v_target = min(v_max, math.sqrt(2 * 0.8 * ACCEL * along), 3.0 * along + 0.05)
            v += float(np.clip(v_target - v, -ACCEL / self.sim.fps, ACCEL / self.sim.fps))
            yield self._cmd(v, float(np.clip(2.0 * err, -0.6, 0.6)))
        yield self._cmd()

    # ---------------------------------------------------------------- handover_wine
    def _handover(self) -> Iterator[np.ndarray]:
        task: HandoverWine = self.task  # type: ignore[assignment]
        # The arm nearer the stem; static segments use the right arm (the handover segment starts with it holding).
        stem = self.to_base(self.sim.data.site("wine_glass_grasp").xpos)
        side = "left" if stem[1] > 0.02 and self.mode == "mobile" else "right"
        sy = 1.0 if side == "left" else -1.0
        if task.segment != "handover":
            yield from self._pick_glass(side, stem)
        if task.segment == "pick":
            yield from self.hold(15)
            return
        bowl_above_ee = scene.GLASS_STEM_TOP + scene.GLASS_BOWL[1] - scene.GLASS_GRASP_HEIGHT
        if self.mode == "mobile":
            present = np.array([HANDOVER_PRESENT[0], sy * HANDOVER_PRESENT[1]])
            hand = self.sim.data.site("person_right_hand_grasp").xpos.copy()
            waypoint = np.array(HANDOVER_WAYPOINT)
            person_x = self.sim.data.body("person").xmat.reshape(3, 3)[:2, 0]
            goal, heading = self._handover_base_pose(hand[:2], math.atan2(person_x[1], person_x[0]) + math.pi, present)
            yield from self.drive_to(tuple(waypoint))
            # Approach head-on along the final heading: the carried glass never sweeps past the person.
            back = next((d for d in np.arange(0.5, 0.0, -0.05) if self._table_clearance(goal, heading, d) > 0.55), 0.0)
            pre = np.array(goal) - back * np.array([math.cos(heading), math.sin(heading)])
            yield from self.drive_to(tuple(pre))
            yield from self.turn_to(heading)
            yield from self.drive_straight(float(back))
            yield from self.turn_to(heading, tol=0.01)
            yield from self.hold(5)
        target = self.to_base(self.sim.data.site("person_right_hand_grasp").xpos) - [0, 0, bowl_above_ee]
        yield from self.arm_to(
            side,
            target,
            SIDE_GRASP,
            speed=0.12,
            stop=lambda: np.linalg.norm(task.bowl_pos() - task.hand_grasp_pos()) < 0.7 * HANDOVER_RADIUS,
        )
        yield from self.servo_point(
            side, lambda: self.to_base(task.hand_grasp_pos()) - self.to_base(task.bowl_pos()), 0.5 * HANDOVER_RADIUS
        )
        yield from self.hold(4)
        yield from self.grip(side, 1.0, 12)
        yield from self.hold(4)
        back = self.ee_pose(side)
        retreat = back[:3, 3] - 0.12 * back[:3, 0]
        yield from self.arm_to(side, retreat, back[:3, :3], speed=0.15)
        yield from self.arm_joints_to(side, READY_ARM, 30)
        yield from self.hold(15)

    def _pick_glass(self, side: str, stem: np.ndarray) -> Iterator[np.ndarray]:
        """Side grasp of the stem (base-frame grasp point ``stem``), lift, and the carry pose (:data:`CARRY_EE`)."""
        sy = 1.0 if side == "left" else -1.0
        mount = np.array(self.ik.rig.left_mount.pos if side == "left" else self.ik.rig.right_mount.pos)
        yaw = math.atan2(stem[1] - mount[1], stem[0] - mount[0])
        rot = rot_z(yaw) @ SIDE_GRASP
        approach = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        grasp = stem + GRASP_DEPTH * approach  # the stem sits mid-pad, not at the fingertips
        yield from self.grip(side, 1.0, 3)
        yield from self.arm_to(side, grasp - 0.12 * approach + [0, 0, 0.03], rot)
        yield from self.arm_to(side, grasp - 0.12 * approach, rot, speed=0.2)
        yield from self.arm_to(side, grasp, rot, speed=0.12)
        yield from self.grip(side, 0.0, 12)
        yield from self.hold(6)
        yield from self.arm_to(side, grasp + [0, 0, 0.12], rot, speed=0.15)
        carry = np.array([CARRY_EE[0], sy * CARRY_EE[1], stem[2] + CARRY_EE[2]])
        yield from self.arm_to(side, carry, SIDE_GRASP, speed=0.15)

    def _table_clearance(self, goal: tuple[float, float], heading: float, back: float) -> float:
        """Distance from the base centre, ``back`` metres behind ``goal``, to the nearest table top."""
        p = np.array(goal) - back * np.array([math.cos(heading), math.sin(heading)])
        out = np.inf
        for name in self.task.layout_tables:
            centre = self.sim.data.body(name).xpos[:2]
            gap = np.maximum(np.abs(p - centre) - np.array(scene.TABLE_HALF), 0.0)
            out = min(out, float(np.linalg.norm(gap)))
        return out

    @staticmethod
    def _handover_base_pose(
        hand_xy: np.ndarray, heading: float, present_xy: np.ndarray
    ) -> tuple[tuple[float, float], float]:
        """Base (x, y) facing along ``heading`` (face to face with the person) that puts the presented glass
        (base-frame ``present_xy``) at the person's hand."""
        base = presenting_base_xy(hand_xy, heading, present_xy)
        return (float(base[0]), float(base[1])), float(math.atan2(math.sin(heading), math.cos(heading)))

    # ---------------------------------------------------------------- push_chair
    def _push_chair(self) -> Iterator[np.ndarray]:
        task: PushChair = self.task  # type: ignore[assignment]
        px = scene.CHAIR_POSTS[0]

        def behind_chair(chair: tuple[float, float, float], back: float) -> tuple[float, float]:
            x, y, yaw = chair  # base centre ``back`` metres behind the posts along the chair's heading
            return x + (px - back) * math.cos(yaw), y + (px - back) * math.sin(yaw)

        chair = task.chair_pose()
        yield from self.drive_to(behind_chair(chair, CHAIR_HOLD_X + 0.35))
        yield from self.turn_to(chair[2])
        yield from self.drive_straight(0.35 - 0.01, v_max=0.3)
        yield from self.turn_to(task.chair_pose()[2], tol=0.01)
        posts = {
            side: self.to_base(self.sim.data.site(f"office_chair_grasp_{side}").xpos) for side in ("left", "right")
        }
        yield from self.grip_both(1.0, 3)
        yield from self.arms_to({side: (p - [0.1, 0, 0], SIDE_GRASP) for side, p in posts.items()})
        # The chair rolls at a touch: the posts stop short of the gripper housing, the servos settle, then they close.
        yield from self.arms_to({side: (p + [CHAIR_GRASP_DEPTH, 0, 0], SIDE_GRASP) for side, p in posts.items()}, 0.1)
        yield from self.hold(10)
        yield from self.grip_both(0.0, 12)
        yield from self.hold(6)
        # Push: the base carries the held chair onto the table's centre line, then straight in, square to the edge.
        goal_x = task.edge_x - scene.CHAIR_BACK_FRONT - TUCK_GAP / 2 + px - CHAIR_HOLD_X
        yield from self.drive_to((goal_x - 0.8, task.table_y), v_max=0.4)
        yield from self.turn_to(0.0, tol=0.01)
        x, _, _ = self.sim.base_pose()
        yield from self.drive_straight(goal_x - x, v_max=0.3)
        yield from self.hold(5)
        yield from self.grip_both(1.0, 12)
        yield from self.arms_to({side: (self.ee_pose(side)[:3, 3] - [0.12, 0, 0], SIDE_GRASP) for side in posts})
        yield from self.drive_straight(-0.4)
        for side in posts:
            yield from self.arm_joints_to(side, READY_ARM, 20)

    # ---------------------------------------------------------------- table_service
    def _table_service(self) -> Iterator[np.ndarray]:
        """The whole task (mobile), or the static layout's segment (``tasks.TABLE_SERVICE_SEGMENTS``), each from
        where the mobile script stands at that table."""
        task: TableService = self.task  # type: ignore[assignment]
        segments = (
            ("utensils", self._pick_utensils, None),
            ("utensils_place", self._place_utensils, task.dining_stance),
            ("croissant", self._serve_croissant, task.kitchen_stance),
            ("plate_place", self._place_plate, task.dining_stance),
        )
        for name, script, table in segments:
            if task.segment is None and table is not None:
                yield from self.go_to_table(table)
            if task.segment in (None, name):
                yield from script()
        yield from self.hold(15)

    def _pick_utensils(self) -> Iterator[np.ndarray]:
        """Left arm, pitched grasp along the bundle at its near end, lifted to the carry height."""
        grasp = self.sim.data.site("utensils_grasp").xpos
        yield from self.pick_pitched("left", grasp, self._yaw_of("utensils"), UTENSILS_GRASP_DZ, UTENSILS_LIFT)

    def _place_utensils(self) -> Iterator[np.ndarray]:
        ux, uy = TableService.utensils_place_xy(self.sim.data.site("dining_mat").xpos[:2])
        place = (
            ux + scene.UTENSILS_GRASP_X,
            uy,
            scene.TABLE_HEIGHT + scene.UTENSILS_HALF[2] + UTENSILS_GRASP_DZ + 0.002,
        )
        yield from self.place_pitched("left", np.array(place), 0.0)

    def _serve_croissant(self) -> Iterator[np.ndarray]:
        """Right arm: the front-row croissant nearer its mount out of the oven (horizontal grasp at its near end)
        onto the plate; then the plate by its rims with both arms, lifted to the carry height."""
        sites = self.sim.data.site
        mount = np.array(self.ik.rig.right_mount.pos)
        name = min(scene.CROISSANTS[:2], key=lambda c: abs(self.to_base(sites(f"{c}_grasp").xpos)[1] - mount[1]))
        site = self.to_base(sites(f"{name}_grasp").xpos)
        yaw = math.atan2(site[1] - mount[1], site[0] - mount[0])  # straight out from the mount: no forearm roll
        axis = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        rot = rot_z(yaw) @ SIDE_GRASP
        grasp = site + CROISSANT_GRASP_DEPTH * axis
        yield from self.grip("right", 1.0, 3)
        yield from self.arm_to("right", grasp - 0.12 * axis + [0, 0, 0.02], rot)
        yield from self.arm_to("right", grasp - 0.12 * axis, rot, speed=0.2)
        yield from self.arm_to("right", grasp, rot, speed=0.1)
        yield from self.grip("right", 0.0, 12)
        yield from self.hold(6)
        yield from self.arm_to("right", grasp + [0, 0, 0.015], rot, speed=0.08)
        out = grasp + [0, 0, 0.015] - 0.15 * axis
        yield from self.arm_to("right", out, rot, speed=0.15)
        # Over the plate with the croissant's long axis along x, its centre above the plate centre, then a drop from
        # where the wrist link clears the plate's rim.
        ahead = -scene.CROISSANT_GRASP[0] - CROISSANT_GRASP_DEPTH  # croissant centre ahead of the gripper
        clear = scene.PLATE_RIM_HEIGHT - scene.PLATE_FLOOR + mjcf.GRIPPER_LINK_RADIUS + 0.002
        drop = self.to_base(sites("plate_centre").xpos) + [-ahead, 0.0, clear]
        yield from self.arm_to("right", [out[0], drop[1], drop[2] + 0.1], SIDE_GRASP, speed=0.2)  # clear of the oven
        yield from self.arm_to("right", drop + [0, 0, 0.1], SIDE_GRASP, speed=0.2)
        yield from self.arm_to("right", drop, SIDE_GRASP, speed=0.08)
        yield from self.grip("right", 1.0, 10)
        yield from self.hold(4)
        yield from self.arm_to("right", drop + [0, 0, 0.1], SIDE_GRASP, speed=0.12)
        # The plate by its rims, both arms (the right one straight from above the plate, clear of the oven).
        rims = {side: self.to_base(sites(f"plate_rim_{side}").xpos) for side in ("left", "right")}
        rot = pitched_grasp(0.0)
        back = np.array([-0.08 * math.cos(GRASP_PITCH), 0.0, 0.08 * math.sin(GRASP_PITCH)])
        yield from self.arms_to({s_: (p + back, rot) for s_, p in rims.items()})
        yield from self.arms_to({s_: (p + [0, 0, PLATE_GRASP_DZ], rot) for s_, p in rims.items()}, speed=0.08)
        yield from self.grip_both(0.0, 15)
        yield from self.hold(8)
        yield from self.arms_to({s_: (p + [0, 0, PLATE_LIFT], rot) for s_, p in rims.items()}, speed=0.1)

    def _place_plate(self) -> Iterator[np.ndarray]:
        """Both arms carry the held plate over the mat centre, lower it, release and retract."""
        sites = self.sim.data.site
        rot = pitched_grasp(0.0)
        mat_b = self.to_base(sites("dining_mat").xpos)
        shift = mat_b - self.to_base(sites("plate_centre").xpos)
        shift[2] = 0.0
        cur = {s_: self.ee_pose(s_)[:3, 3] for s_ in ("left", "right")}
        yield from self.arms_to({s_: (cur[s_] + shift, rot) for s_ in cur}, speed=0.1)
        drop = self.to_base(sites("plate_centre").xpos)[2] - (mat_b[2] + scene.PLATE_FLOOR)
        yield from self.arms_to({s_: (cur[s_] + shift - [0, 0, drop - 0.003], rot) for s_ in cur}, speed=0.06)
        yield from self.grip_both(1.0, 15)
        yield from self.hold(5)
        yield from self.arms_to({s_: (self.ee_pose(s_)[:3, 3] + [0, 0, 0.1], rot) for s_ in cur}, speed=0.12)
        for s_ in ("left", "right"):
            yield from self.arm_joints_to(s_, READY_ARM, 25)

    # ---------------------------------------------------------------- grocery_shopping
    def _grocery_shopping(self) -> Iterator[np.ndarray]:
        """The whole task (mobile): bag the groceries at the shelf, back away, turn round, drive to the back table
        and set the bag down; or the static layout's segment (``tasks.GROCERY_SEGMENTS``)."""
        task: GroceryShopping = self.task  # type: ignore[assignment]
        if task.segment in (None, "shelf"):
            yield from self._bag_groceries()
            yield from self._lift_bag()
        if task.segment is None:
            yield from self.drive_straight(-0.4)
            table = self.sim.data.body("back_table").xpos[:2]
            bag_ahead = self.to_base(self.sim.data.body("shopping_bag").xpos)[0]
            x, y, heading = GroceryShopping.table_stance(tuple(table), bag_ahead)
            yield from self.go_to_table((x, y, heading), standoff=0.4, back_off=False)
        if task.segment in (None, "bag_place"):
            yield from self._set_bag_down()
        yield from self.hold(15)

    def _bag_groceries(self) -> Iterator[np.ndarray]:
        """Juice pouch (left arm) and chip bag (right arm) at once into the bag's near half, then the popcorn bag with
        both arms by its two front seams into the far half (``tasks.IN_BAG_XY``; the bag stands about square)."""
        site = self.sim.data.site
        bag = self.to_base(site("shopping_bag_floor").xpos)
        rim = bag[2] + 2 * scene.BAG_HALF[2]
        rot = pitched_grasp(0.0, GROCERY_GRASP_PITCH)
        back = -0.08 * rot[:, 0]
        grasps = {
            "left": self.to_base(site("juice_pouch_grasp").xpos),
            "right": self.to_base(site("chip_bag_grasp").xpos),
        }
        below = {
            s_: 2 * scene.PRODUCT_HALF[n][2] - scene.PRODUCT_GRASP_BELOW_TOP
            for s_, n in (("left", "juice_pouch"), ("right", "chip_bag"))
        }  # grasp site to the product's bottom
        yield from self.grip_both(1.0, 3)
        yield from self.arms_to({s_: (p + back, rot) for s_, p in grasps.items()})
        yield from self.arms_to({s_: (p, rot) for s_, p in grasps.items()}, speed=0.08)
        yield from self.grip_both(0.0, 15)
        yield from self.hold(8)
        lifted = {s_: p + [0, 0, 0.07] for s_, p in grasps.items()}
        yield from self.arms_to({s_: (p, rot) for s_, p in lifted.items()}, speed=0.1)
        out = {s_: np.array([bag[0] + 0.08, p[1], p[2]]) for s_, p in lifted.items()}  # off the board, then in
        yield from self.arms_to({s_: (p, rot) for s_, p in out.items()}, speed=0.15)
        near = {s_: bag + [*IN_BAG_XY[name], 0.0] for s_, name in (("left", "juice_pouch"), ("right", "chip_bag"))}
        over = {s_: np.array([p[0], p[1], rim + below[s_] + 0.03]) for s_, p in near.items()}
        yield from self.arms_to({s_: (p, rot) for s_, p in over.items()}, speed=0.15)
        yield from self.grip_both(1.0, 10)
        yield from self.hold(10)
        yield from self.arms_to({s_: (p + [-0.05, 0, 0.08], rot) for s_, p in over.items()}, speed=0.15)
        # The popcorn bag: each gripper pinches one of its front seams, then it goes into the bag's near half.
        seams = {s_: self.to_base(site(f"popcorn_grasp_{s_}").xpos) for s_ in ("left", "right")}
        yield from self.arms_to({s_: (p + back, rot) for s_, p in seams.items()})
        yield from self.arms_to({s_: (p, rot) for s_, p in seams.items()}, speed=0.08)
        yield from self.grip_both(0.0, 15)
        yield from self.hold(8)
        up = {s_: p + [0, 0, 0.075] for s_, p in seams.items()}
        yield from self.arms_to({s_: (p, rot) for s_, p in up.items()}, speed=0.1)
        seam_to_centre = scene.POPCORN_HALF[0] + scene.POPCORN_TAB_HALF[0]
        seam_to_bottom = 2 * scene.POPCORN_HALF[2] - scene.POPCORN_TAB_HALF[2]
        far = {s_: np.array([bag[0] + IN_BAG_XY["popcorn"][0] - seam_to_centre, p[1], p[2]]) for s_, p in up.items()}
        yield from self.arms_to({s_: (p, rot) for s_, p in far.items()}, speed=0.12)
        low = {s_: np.array([p[0], p[1], rim - 0.03 + seam_to_bottom]) for s_, p in far.items()}
        yield from self.arms_to({s_: (p, rot) for s_, p in low.items()}, speed=0.08)
        yield from self.grip_both(1.0, 10)
        yield from self.hold(10)
        yield from self.arms_to({s_: (p + [-0.06, 0, 0.06], rot) for s_, p in low.items()}, speed=0.12)

    def _lift_bag(self) -> Iterator[np.ndarray]:
        """Both arms pinch the bag's handle straps and lift it :data:`tasks.BAG_LIFT`."""
        rot = pitched_grasp(0.0, GROCERY_GRASP_PITCH)
        grasp = {s_: self.to_base(self.sim.data.site(f"shopping_bag_handle_{s_}").xpos) for s_ in ("left", "right")}
        yield from self.arms_to({s_: (p - 0.08 * rot[:, 0], rot) for s_, p in grasp.items()})
        yield from self.arms_to({s_: (p, rot) for s_, p in grasp.items()}, speed=0.08)
        yield from self.grip_both(0.0, 15)
        yield from self.hold(8)
        yield from self.arms_to({s_: (p + [0, 0, BAG_LIFT], rot) for s_, p in grasp.items()}, speed=0.1)

    def _set_bag_down(self) -> Iterator[np.ndarray]:
        """Lower the held bag onto the table top, let go, lift the arms clear and go to the ready pose."""
        rot = pitched_grasp(0.0, GROCERY_GRASP_PITCH)
        drop = self.to_base(self.sim.data.body("shopping_bag").xpos)[2] - scene.BACK_TABLE_HEIGHT - 0.003
        cur = {s_: self.ee_pose(s_)[:3, 3] for s_ in ("left", "right")}
        yield from self.arms_to({s_: (p - [0, 0, drop], rot) for s_, p in cur.items()}, speed=0.06)
        yield from self.hold(8)  # the servos catch up: the bag stands on the table before the grippers open
        yield from self.grip_both(1.0, 15)
        yield from self.hold(5)
        yield from self.arms_to({s_: (p - [0, 0, drop - 0.1], rot) for s_, p in cur.items()}, speed=0.12)
        for s_ in ("left", "right"):
            yield from self.arm_joints_to(s_, READY_ARM, 25)

    def _yaw_of(self, body: str) -> float:
        """Yaw of an object's x axis (its long axis) in the base frame."""
        xmat = self.sim.data.body(body).xmat.reshape(3, 3)
        return _wrap(math.atan2(xmat[1, 0], xmat[0, 0]) - self.sim.base_pose()[2])

    def pick_pitched(
        self, side: str, world_pos: np.ndarray, yaw: float, dz: float, lift: float
    ) -> Iterator[np.ndarray]:
        """Pitched grasp along an object's long (x) axis at ``yaw`` in the base frame, then lift by ``lift``."""
        rot = pitched_grasp(yaw, UTENSILS_PITCH)
        target = self.to_base(world_pos) + [0, 0, dz]
        yield from self.grip(side, 1.0, 3)
        yield from self.arm_to(side, target - 0.1 * rot[:, 0], rot)
        yield from self.arm_to(side, target, rot, speed=0.1)
        yield from self.grip(side, 0.0, 12)
        yield from self.hold(6)
        yield from self.arm_to(side, target + [0, 0, lift], rot, speed=0.12)

    def place_pitched(self, side: str, world_pos: np.ndarray, yaw: float) -> Iterator[np.ndarray]:
        """Carry the held object above a world point, lower it, release, and retract the arm."""
        rot = pitched_grasp(yaw, UTENSILS_PITCH)
        target = self.to_base(world_pos)
        yield from self.arm_to(side, target + [0, 0, 0.12], rot, speed=0.2)
        yield from self.arm_to(side, target, rot, speed=0.08)
        yield from self.grip(side, 1.0, 10)
        yield from self.hold(4)
        yield from self.arm_to(side, target + [0, 0, 0.12], rot, speed=0.12)
        yield from self.arm_joints_to(side, READY_ARM, 25)

    def arms_to(self, targets: dict, speed: float = EE_SPEED) -> Iterator[np.ndarray]:
        """Synchronous Cartesian moves of several grippers: {side: (base-frame position, rotation)}."""
        starts = {s_: self.ee_pose(s_) for s_ in targets}
        dist = max(float(np.linalg.norm(np.asarray(p) - starts[s_][:3, 3])) for s_, (p, _) in targets.items())
        joint_dist = max(
            float(
                np.abs(
                    self.ik.solve(s_, np.asarray(p), r, self.q[self._arm(s_)], iters=60)[0] - self.q[self._arm(s_)]
                ).max()
            )
            for s_, (p, r) in targets.items()
        )
        steps = max(8, int(math.ceil(max(dist / speed, joint_dist / JOINT_SPEED) * self.sim.fps)))
        slerps = {
            s_: Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([starts[s_][:3, :3], r])))
            for s_, (_, r) in targets.items()
        }
        for k in range(1, steps + 1):
            a = 0.5 - 0.5 * math.cos(math.pi * k / steps)
            for s_, (p, _) in targets.items():
                p0 = starts[s_][:3, 3]
                rot = slerps[s_]([a]).as_matrix()[0]
                q, _ = self.ik.solve(s_, p0 + a * (np.asarray(p) - p0), rot, self.q[self._arm(s_)], iters=20)
                self.q[self._arm(s_)] = q
            yield self._cmd()

    def grip_both(self, opening: float, steps: int) -> Iterator[np.ndarray]:
        starts = {s_: self.q[self._grip_index(s_)] for s_ in ("left", "right")}
        for k in range(1, steps + 1):
            for s_, g in starts.items():
                self.q[self._grip_index(s_)] = g + (opening - g) * k / steps
            yield self._cmd()

    def drive_straight(self, distance: float, v_max: float = 0.5) -> Iterator[np.ndarray]:
        """Drive forward (or backward, negative) along the current heading, holding it."""
        x0, y0, th0 = self.sim.base_pose()
        sign = 1.0 if distance >= 0 else -1.0
        v = 0.0
        for _ in range(int(20 * self.sim.fps)):
            x, y, th = self.sim.base_pose()
            remaining = abs(distance) - sign * (math.cos(th0) * (x - x0) + math.sin(th0) * (y - y0))
            if remaining < 0.01:
                break
            v_target = min(v_max, math.sqrt(2 * 0.8 * ACCEL * remaining), 3.0 * remaining + 0.04)
            v += float(np.clip(v_target - v, -ACCEL / self.sim.fps, ACCEL / self.sim.fps))
            yield self._cmd(sign * v, float(np.clip(2.0 * _wrap(th0 - th), -0.5, 0.5)))
        yield self._cmd()

    def go_to_table(
        self, pose: tuple[float, float, float], standoff: float = 0.35, back_off: bool = True
    ) -> Iterator[np.ndarray]:
        """Back away from the current table (``back_off``), drive to ``standoff`` in front of ``pose``, then approach
        it."""
        if back_off:
            yield from self.drive_straight(-standoff)
        x, y, th = pose
        yield from self.drive_to((x - standoff * math.cos(th), y - standoff * math.sin(th)))
        yield from self.turn_to(th)
        yield from self.drive_straight(standoff)
        yield from self.turn_to(th, tol=0.01)
        yield from self.hold(5)
