"""Each success stage of the EMMA tasks fails when its condition is violated (paper Fig. 5 staged success).

Violations are produced through the robot command only (a gripper opened too early, a base driven into the
table), except where the test itself plays the world (the person stepping too close, the glass knocked).
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
import pytest

from lerobot_emma.envs import scene
from lerobot_emma.envs.env import COLLISION_LOG, EmmaEnv
from lerobot_emma.envs.expert import ScriptedExpert
from lerobot_emma.envs.sim import READY_ARM
from lerobot_emma.envs.tasks import (
    CARRY_EE,
    HANDOVER_PRESENT,
    HANDOVER_RADIUS,
    HANDOVER_STANCE_NOISE,
    TABLE_SERVICE_SEGMENTS,
    make_task,
)


def _run_expert_until(env: EmmaEnv, expert: ScriptedExpert, reached: int, limit: int = 3000) -> dict:
    info: dict = {}
    for _ in range(limit):
        _, _, terminated, _, info = env.step(expert.act())
        assert not terminated or info["stages_reached"] >= reached, info
        if info["stages_reached"] >= reached:
            return info
    raise AssertionError(f"expert never reached stage {reached}: {info}")


def _open_grippers_and_wait(env: EmmaEnv, expert: ScriptedExpert, steps: int = 40) -> dict:
    command = expert.act()
    command[[6, 13]] = 1.0
    info: dict = {}
    for _ in range(steps):
        _, _, terminated, _, info = env.step(command)
        if terminated:
            break
    return info


def test_holding_still_reaches_no_stage(physics_env: EmmaEnv, hold_command: np.ndarray) -> None:
    physics_env.reset(seed=0)
    for _ in range(60):
        _, reward, terminated, _, info = physics_env.step(hold_command)
    assert not terminated and info["stages_reached"] == 0 and reward == 0.0 and not info["is_success"]


def test_chassis_collision_fails_current_subtask(
    physics_env: EmmaEnv, hold_command: np.ndarray, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="lerobot_emma.envs.env")
    physics_env.reset(seed=0)
    command = hold_command
    command[14] = 0.5  # straight into the table: the raised arms reach it first
    for _ in range(60):
        _, _, terminated, _, info = physics_env.step(command)
        if terminated:
            break
    assert terminated and info["failure"] == "collision" and info["stage"] == "pick_glass"
    assert not info["is_success"]
    robot_geom, world_geom = physics_env.task_def.status.info["collision"]
    assert world_geom.startswith("table_") and physics_env.sim.model.geom(robot_geom).id >= 0  # the table it hit
    assert COLLISION_LOG % (0, robot_geom, world_geom) in caplog.text  # named in the evaluation report


def test_dropped_glass_fails_navigation_stage(physics_env: EmmaEnv) -> None:
    physics_env.reset(seed=1)
    expert = ScriptedExpert(physics_env.task_def, physics_env.sim)
    _run_expert_until(physics_env, expert, 1)  # glass picked
    info = _open_grippers_and_wait(physics_env, expert)
    assert info["failure"] == "dropped" and info["stage"] == "reach_person" and info["stages_reached"] == 1


def test_handover_outside_zone_fails(physics_env: EmmaEnv) -> None:
    physics_env.reset(seed=2)
    expert = ScriptedExpert(physics_env.task_def, physics_env.sim)
    info = _run_expert_until(physics_env, expert, 2)  # at the person, glass still in hand
    assert physics_env.task_def.status.info["handover_distance"] > HANDOVER_RADIUS
    info = _open_grippers_and_wait(physics_env, expert)
    assert info["failure"] == "dropped" and info["stage"] == "handover" and not info["is_success"]
    assert not physics_env.sim.data.eq_active[physics_env.sim.model.equality("person_takes_glass").id]


def test_person_too_close_is_unsafe(physics_env: EmmaEnv, hold_command: np.ndarray) -> None:
    physics_env.reset(seed=3)
    m, d = physics_env.sim.model, physics_env.sim.data
    d.mocap_pos[m.body("person").mocapid[0]] = (-0.55, 0.0, 0.0)  # 0.2 m behind the chassis
    _, _, terminated, _, info = physics_env.step(hold_command)
    assert terminated and info["failure"] == "unsafe"


def test_table_service_glass_disturbed_and_dropped_utensils(hold_command: np.ndarray) -> None:
    env = EmmaEnv("table_service", render_cameras=False)
    try:
        env.reset(seed=0)
        adr = env.sim.model.joint("wine_glass_joint").qposadr[0]
        env.sim.data.qpos[adr] += 0.05  # the glass knocked 5 cm
        _, _, terminated, _, info = env.step(hold_command)
        assert terminated and info["failure"] == "glass_disturbed" and info["stage"] == "pick_utensils"

        env.reset(seed=1)
        expert = ScriptedExpert(env.task_def, env.sim)
        _run_expert_until(env, expert, 1)  # utensils picked
        info = _open_grippers_and_wait(env, expert)
        assert info["failure"] == "dropped" and info["stage"] == "place_utensils"
    finally:
        env.close()


def test_table_service_croissants_lie_in_the_open_oven() -> None:
    """Four croissants on the oven's rack, two rows of two, inside its walls; the oven is part of the world."""
    env = EmmaEnv("table_service", render_cameras=False)
    try:
        env.reset(seed=2)
        d, m = env.sim.data, env.sim.model
        opening = d.site("oven_opening").xpos
        for name in scene.CROISSANTS:
            rel = env.task_def.obj_pos(name) - opening
            assert 0.0 < rel[0] - scene.CROISSANT_HALF[0] and rel[0] + scene.CROISSANT_HALF[0] < scene.OVEN_INNER[0]
            assert abs(rel[1]) + scene.CROISSANT_HALF[1] < scene.OVEN_INNER[1] / 2
            assert rel[2] == pytest.approx(scene.CROISSANT_HALF[2], abs=2e-3)  # resting on the rack
        assert m.geom("oven_roof").id in env.task_def._static_geoms  # touching the oven is a collision
    finally:
        env.close()


@pytest.mark.parametrize(("seed", "segment"), [(4, "utensils_place"), (5, "plate_place")])
def test_table_service_held_starts_hold_until_the_grippers_open(seed: int, segment: str, hold_command) -> None:
    """A held start holds its objects as the mobile expert carries them; holding still keeps them, opening drops."""
    env = EmmaEnv("table_service", static=True, render_cameras=False)
    try:
        env.reset(seed=seed)
        task = env.task_def
        assert task.segment == segment and task.status.stages == TABLE_SERVICE_SEGMENTS[segment][1]
        held = "utensils" if segment == "utensils_place" else "plate"
        hold = np.concatenate([env.sim.commanded_joints(), [0.0, 0.0]])
        for _ in range(30):
            _, _, terminated, _, info = env.step(hold)
        assert not terminated, info
        if held == "utensils":
            assert task.held("utensils") == "left"
        else:
            assert task._held_plate_bimanual() and task.croissant_on_plate()
        lifted = task.obj_pos(held)[2] - scene.TABLE_HEIGHT
        assert lifted > 0.05  # carried, clear of the table
        hold[[6, 13]] = 1.0  # let go from the carry height: dropped (a placement is set down), wherever it lands
        for _ in range(40):
            _, _, terminated, _, info = env.step(hold)
            if terminated:
                break
        assert info["failure"] == "dropped", info
    finally:
        env.close()


# The static layouts' segments of these seeds (drawn from the seed's RNG).
PICK_SEED, HANDOVER_SEED = 1000, 1004


def test_static_handover_segment_starts_where_a_mobile_approach_ends() -> None:
    """The right gripper holds the glass at the carry pose; the robot faces the person with the hand's grasp site
    where the mobile expert presents the glass (within the stance noise); holding still keeps it, opening drops it."""
    env = EmmaEnv("handover_wine", static=True, render_cameras=False)
    try:
        env.reset(seed=HANDOVER_SEED)
        task = env.task_def
        assert task.segment == "handover" and task.status.reached == 2 and task.status.stage == "handover"
        assert task.held("wine_glass") == "right" and task.obj_upright("wine_glass")
        np.testing.assert_allclose(env.sim.joints()[:6], READY_ARM, atol=0.02)  # the left arm at ready
        expert = ScriptedExpert(task, env.sim, "static")
        hand = expert.to_base(task.hand_grasp_pos())
        offset = hand[:2] - (HANDOVER_PRESENT[0], -HANDOVER_PRESENT[1])
        assert np.linalg.norm(offset) <= np.linalg.norm(HANDOVER_STANCE_NOISE[:2]) + 1e-3
        facing = (env.sim.base_pose()[2] - env._layout.person[2]) % (2 * np.pi) - np.pi  # 0: face to face
        assert abs(facing) <= HANDOVER_STANCE_NOISE[2] + 1e-9
        bowl = expert.to_base(task.bowl_pos())
        assert abs(bowl[0] - CARRY_EE[0]) < 0.03 and abs(bowl[1] + CARRY_EE[1]) < 0.03
        hold = np.concatenate([env.sim.joints(), [0.0, 0.0]])
        for _ in range(30):
            _, _, terminated, _, info = env.step(hold)
        assert not terminated and task.held("wine_glass") == "right", info
        info = _open_grippers_and_wait(env, expert)
        assert info["failure"] == "dropped" and info["stage"] == "handover"
    finally:
        env.close()


def test_static_pick_segment_completes_only_when_the_glass_is_carried() -> None:
    env = EmmaEnv("handover_wine", static=True, render_cameras=False)
    try:
        env.reset(seed=PICK_SEED)
        task = env.task_def
        assert task.segment == "pick" and task.status.stages == ("pick_glass", "carry_glass")
        assert env._layout.robot == (0.0, 0.0, 0.0) and task.held("wine_glass") is None
        expert = ScriptedExpert(task, env.sim, "static")
        info = _run_expert_until(env, expert, 1)  # lifted above the mat: not yet carried
        assert not info["is_success"] and not task.carried()
        info = _run_expert_until(env, expert, 2)
        assert info["is_success"] and task.carried()
        info = _open_grippers_and_wait(env, expert)  # a finished segment stays finished
        assert info["is_success"] and not info["failure"]
    finally:
        env.close()


def test_unknown_task_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown EMMA task 'grocery'"):
        make_task("grocery")


def _chair_expert_at(env: EmmaEnv, seed: int, reached: int) -> ScriptedExpert:
    env.reset(seed=seed)
    expert = ScriptedExpert(env.task_def, env.sim)
    _run_expert_until(env, expert, reached)
    return expert


def test_push_chair_stages_fail_when_violated(hold_command: np.ndarray) -> None:
    env = EmmaEnv("push_chair", render_cameras=False)
    try:
        for _ in range(2):  # holding still reaches no stage; the chair is not grasped
            env.reset(seed=0)
            for _ in range(60):
                _, reward, terminated, _, info = env.step(hold_command)
            assert not terminated and info["stages_reached"] == 0 and reward == 0.0

        # Pushed in 14 deg off the edge's normal (the expert squares it first).
        expert = _chair_expert_at(env, 0, 1)
        expert.q[[6, 13]] = 0.0
        task = env.task_def
        push = itertools.chain(
            expert.hold(20),  # the grippers closed on the posts
            expert.drive_to((task.edge_x - 1.7, task.table_y), v_max=0.4),
            expert.turn_to(0.25),
            expert.drive_straight(2.0, v_max=0.3),
        )
        for command in push:
            _, _, terminated, _, info = env.step(command)
            if terminated:
                break
        assert info["failure"] == "misaligned" and info["stage"] == "reach_table", (info, task.status.info)

        # The chair knocked over (the test plays the world: a sideways twist of the chair for one control step).
        env.reset(seed=1)
        chair = env.sim.model.body("office_chair").id
        env.sim.data.xfrc_applied[chair, 3:] = (400.0, 0.0, 0.0)
        for _ in range(60):
            _, _, terminated, _, info = env.step(hold_command)
            env.sim.data.xfrc_applied[chair, 3:] = 0.0
            if terminated:
                break
        assert info["failure"] == "tipped" and info["stage"] == "grasp_chair", info
    finally:
        env.close()


def test_push_chair_has_no_static_segment() -> None:
    with pytest.raises(ValueError, match="push_chair has no arm-only segment"):
        make_task("push_chair", static=True)
    env = EmmaEnv("push_chair", render_cameras=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="push_chair has no arm-only segment: its expert runs in mobile mode only"):
        ScriptedExpert(env.task_def, env.sim, "static")
    env.close()


def _run_until_done(env: EmmaEnv, commands) -> dict:
    info: dict = {}
    for command in commands:
        _, _, terminated, _, info = env.step(command)
        if terminated:
            break
    return info


def test_grocery_stages_fail_when_violated(hold_command: np.ndarray) -> None:
    env = EmmaEnv("grocery_shopping", render_cameras=False)
    try:
        env.reset(seed=0)
        info = _run_until_done(env, itertools.repeat(hold_command, 60))
        assert info["stages_reached"] == 0 and not info["failure"]

        # One product at a time is not the simultaneous grab: the right gripper never closes, the pouch is lifted.
        env.reset(seed=0)
        expert = ScriptedExpert(env.task_def, env.sim)
        lifted = 0.0
        for _ in range(200):
            command = expert.act()
            command[13] = 1.0
            _, _, terminated, _, info = env.step(command)
            lifted = max(lifted, env.task_def.obj_pos("juice_pouch")[2] - env.task_def._start["juice_pouch"][2])
            assert not terminated and info["stages_reached"] == 0, info
        assert lifted > 0.04

        # A bagged product taken out of the bag again (the test plays the world) is spilled.
        env.reset(seed=0)
        expert = ScriptedExpert(env.task_def, env.sim)
        _run_expert_until(env, expert, 2)
        adr = env.sim.model.jnt_qposadr[env.sim.model.joint("chip_bag_joint").id]
        bag = env.task_def.obj_pos("shopping_bag")  # onto the lower board beside the bag
        env.sim.data.qpos[adr : adr + 3] = (bag[0], bag[1] - 0.35, scene.SHELF_LOW_Z + scene.CHIPS_HALF[2] + 0.01)
        info = _run_until_done(env, itertools.repeat(expert.act(), 30))
        assert (info["failure"], env.task_def.status.info) == ("spilled", {"spilled": "chip_bag"}), info

        # The bag knocked over (a twist of one control step), and a product knocked to the floor.
        for body, wrench, failure in (
            ("shopping_bag", (0.0, 0.0, 0.0, 0.0, 40.0, 0.0), "tipped"),
            ("popcorn", (-20.0, 0.0, 0.0, 0.0, 0.0, 0.0), "dropped"),  # off the board's front edge
        ):
            env.reset(seed=1)
            bid = env.sim.model.body(body).id
            env.sim.data.xfrc_applied[bid] = wrench
            env.step(hold_command)
            env.sim.data.xfrc_applied[bid] = 0.0
            info = _run_until_done(env, itertools.repeat(hold_command, 90))
            assert info["failure"] == failure and info["stages_reached"] == 0, (body, info)
    finally:
        env.close()


def test_grocery_bag_counts_as_placed_only_on_the_back_table() -> None:
    """The expert's episode is a success only once the bag stands on the back table with everything in it."""
    env = EmmaEnv("grocery_shopping", render_cameras=False)
    try:
        env.reset(seed=2)
        expert = ScriptedExpert(env.task_def, env.sim)
        info = _run_expert_until(env, expert, 5)
        assert not info["is_success"] and not env.task_def.bag_on_table()
        info = _run_expert_until(env, expert, 6)
        task = env.task_def
        assert info["is_success"] and task.bag_on_table() and all(task.in_bag(n) for n in scene.PRODUCTS)
        assert task.obj_pos("shopping_bag")[2] == pytest.approx(scene.BACK_TABLE_HEIGHT, abs=0.01)
    finally:
        env.close()
    # Dropped from the carry height (the static held start, grippers opened at once), it is not set down.
    env = EmmaEnv("grocery_shopping", static=True, render_cameras=False)
    try:
        env.reset(seed=1)
        assert env.task_def.segment == "bag_place"
        info = _open_grippers_and_wait(env, ScriptedExpert(env.task_def, env.sim, "static"), steps=60)
        assert not info["is_success"] and env.task_def.obj_pos("shopping_bag")[2] < scene.BACK_TABLE_HEIGHT + 0.01
    finally:
        env.close()
