"""The scripted expert solves the tasks by friction grasps only, in both modes; its IK goes through mink.

The 50-seed success rates are measured by ``benchmarks/bench_expert.py``; CI runs a few seeds here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lerobot_emma.embodiment import rig
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.envs.env import EmmaEnv
from lerobot_emma.envs.expert import ScriptedExpert
from lerobot_emma.envs.ik import ArmIK, pitched_grasp
from lerobot_emma.envs.sim import READY_ARM, _subtree_bodies
from lerobot_emma.envs.tasks import GROCERY_SEGMENTS, TABLE_SERVICE_SEGMENTS


def _episode(env: EmmaEnv, seed: int, mode: str) -> tuple[dict, np.ndarray, np.ndarray]:
    env.reset(seed=seed)
    expert = ScriptedExpert(env.task_def, env.sim, mode)
    bases, object_z = [], []  # the base pose and the height of the task's first object, every step
    info: dict = {}
    for _ in range(int(env.task_def.episode_seconds * env.fps)):
        _, _, terminated, _, info = env.step(expert.act())
        bases.append(env.sim.base_pose())
        object_z.append(env.sim.data.body(env.task_def.objects[0]).xpos[2])
        if terminated or expert.done:
            break
    return info, np.array(bases), np.array(object_z)


def test_robot_grasps_by_friction_only() -> None:
    """No weld, connect or mocap ties the robot to an object; only the person's hand may carry the glass."""
    env = EmmaEnv("handover_wine", render_cameras=False)
    m = env.sim.model
    robot = set(_subtree_bodies(m, m.body("base").id))
    for i in range(m.neq):
        if m.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT:
            assert m.equality(i).name.endswith("finger_coupling")
        else:
            assert m.equality(i).name == "person_takes_glass"
            assert not ({m.eq_obj1id[i], m.eq_obj2id[i]} & robot)
    assert all(m.body_mocapid[b] < 0 for b in robot)
    assert m.jnt_type[m.joint("wine_glass_joint").id] == mujoco.mjtJoint.mjJNT_FREE
    env.close()


@pytest.mark.parametrize("seed", [10, 11])
def test_mobile_expert_hands_over_the_glass(seed: int) -> None:
    env = EmmaEnv("handover_wine", render_cameras=False)
    info, bases, glass_z = _episode(env, seed, "mobile")
    assert info["is_success"], info
    assert np.linalg.norm(bases[-1, :2] - bases[0, :2]) > 1.0  # it navigated
    assert glass_z.max() > 0.85  # carried by friction, never teleported
    assert env.sim.data.eq_active[env.sim.model.equality("person_takes_glass").id]  # the person holds it now
    env.close()


@pytest.mark.parametrize("seed", [3, 4])
def test_mobile_expert_pushes_the_chair_in(seed: int) -> None:
    env = EmmaEnv("push_chair", render_cameras=False)
    env.reset(seed=seed)
    start = env.task_def.chair_pose()
    info, bases, chair_z = _episode(env, seed, "mobile")
    assert info["is_success"], info
    assert np.ptp(chair_z) < 0.01  # rolled, never lifted
    x, _, yaw = env.task_def.chair_pose()
    assert x - start[0] > 1.0 and abs(yaw) < math.radians(10)  # rolled on its casters, square to the table
    assert np.linalg.norm(bases[-1, :2] - bases[0, :2]) > 1.5
    env.close()


@pytest.mark.parametrize("seed", [20])
def test_mobile_expert_shops_groceries(seed: int) -> None:
    env = EmmaEnv("grocery_shopping", render_cameras=False)
    info, bases, _ = _episode(env, seed, "mobile")
    assert info["is_success"], info
    assert np.linalg.norm(bases[-1, :2] - bases[0, :2]) > 0.8 and abs(abs(bases[-1, 2]) - math.pi) < 0.1  # turned round
    env.close()


TABLE_SERVICE_SEGMENT_SEEDS = (0, 4, 2, 5)  # static layouts: utensils, utensils_place, croissant, plate_place


def test_static_expert_keeps_the_base_still() -> None:
    env = EmmaEnv("handover_wine", static=True, render_cameras=False)
    segments = []
    for seed in (1000, 1004):  # handover_wine's two static segments: pick, handover
        info, bases, _ = _episode(env, seed, "static")
        segments.append(env.task_def.segment)
        assert info["is_success"], info
        assert np.abs(bases - bases[0]).max() < 1e-9
    assert segments == ["pick", "handover"]
    env.close()
    # grocery_shopping's seeds 0, 1: its segments shelf and bag_place (the bag starts held)
    for task, seeds, names in (
        ("table_service", TABLE_SERVICE_SEGMENT_SEEDS, TABLE_SERVICE_SEGMENTS),
        ("grocery_shopping", (0, 1), GROCERY_SEGMENTS),
    ):
        env = EmmaEnv(task, static=True, render_cameras=False)
        segments = []
        for seed in seeds:
            info, bases, _ = _episode(env, seed, "static")
            segments.append(env.task_def.segment)
            assert info["is_success"], (task, seed, info)
            assert np.abs(bases - bases[0]).max() < 1e-9
        assert segments == list(names)
        env.close()


def test_static_expert_picks_with_the_right_arm_when_the_glass_is_left() -> None:
    """Static segments use the right arm (the handover segment starts with it holding the glass): a glass left of
    the centre line (seed 1005: 0.13 m) is still picked and carried with the right arm, the left arm at ready."""
    env = EmmaEnv("handover_wine", static=True, render_cameras=False)
    env.reset(seed=1005)
    assert env.task_def.segment == "pick"
    assert ScriptedExpert(env.task_def, env.sim, "static").to_base(env.sim.data.site("wine_glass_grasp").xpos)[1] > 0.1
    info, _, _ = _episode(env, 1005, "static")
    assert info["is_success"] and env.task_def.held("wine_glass") == "right", info
    np.testing.assert_allclose(env.sim.joints()[:6], READY_ARM, atol=0.02)
    env.close()


@pytest.mark.slow
def test_mobile_expert_serves_the_table() -> None:
    env = EmmaEnv("table_service", render_cameras=False)
    info, bases, _ = _episode(env, 3, "mobile")
    assert info["is_success"], info
    assert bases[:, 1].min() < -1.8  # went to the dining table 2 m away
    env.close()


def test_mink_ik_matches_table_forward_kinematics() -> None:
    """mink solves a reachable pose; the ViperX table FK (independent of MuJoCo) confirms the solution."""
    ik = ArmIK()
    rng = np.random.default_rng(0)
    for side in ("left", "right"):
        target_q = READY_ARM + rng.uniform(-0.3, 0.3, 6)
        target = rig.mount_transform(rig.RigGeometry().left_mount if side == "left" else rig.RigGeometry().right_mount)
        target = target @ vx.forward_kinematics(target_q)
        q, err = ik.solve(side, target[:3, 3], target[:3, :3], READY_ARM, iters=200)
        assert err < 2e-3
        np.testing.assert_allclose(ik.ee_in_base(side, q)[:3, 3], target[:3, 3], atol=3e-3)
        assert vx.check_limits(q)
    q, err = ik.solve("left", np.array([0.6, 0.3, 0.78]), pitched_grasp(0.0), READY_ARM, iters=200)
    assert err < 2e-3  # the table-top grasp is within the wrist limits
    with pytest.raises(ValueError, match="side"):
        ik.solve("middle", np.zeros(3), np.eye(3), READY_ARM)
