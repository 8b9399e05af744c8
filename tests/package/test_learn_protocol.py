"""The learn scale's rules and parsers on hand-made inputs: seed lists, demonstration filter, checkpoint choice,
lerobot-eval outcome lines, checkpoint training times and the wall-time split."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from lerobot_emma.envs.env import COLLISION_LOG, OUTCOME_LOG
from lerobot_emma.learn_protocol import (
    MOBILE_SEED,
    STATIC_SEED,
    TEST_SEED,
    VALIDATION_SEED,
    CheckpointScore,
    SeedPlan,
    choose_checkpoint,
    successful_episodes,
)
from lerobot_emma.learn_report import time_split
from lerobot_emma.policies.emma.modeling_emma import HELD_LOG
from lerobot_emma.report import (
    checkpoint_train_seconds,
    collision_counts,
    comparison_rows,
    episode_outcomes,
    failure_counts,
    held_commands,
)

STAGES = ("pick_glass", "reach_person", "handover")


def test_seed_plan_of_the_learn_scale_is_disjoint_and_starts_at_the_named_seeds() -> None:
    plan = SeedPlan.for_counts(40, 50, 50, 10, 50)
    assert plan.static == range(STATIC_SEED, STATIC_SEED + 50) and plan.mobile.start == MOBILE_SEED
    assert plan.validation == range(VALIDATION_SEED, VALIDATION_SEED + 10) and plan.test == range(TEST_SEED, 9050)
    assert plan.as_dict()["test"] == {"start": 9000, "stop": 9050, "count": 50}
    with pytest.raises(ValueError, match=r"mobile seeds \[3000, 5001\) overlap validation seeds"):
        SeedPlan.for_counts(1, 1, 2001, 1, 1)
    with pytest.raises(ValueError, match="at most 10 validation seeds"):
        SeedPlan.for_counts(1, 1, 1, 11, 1)


def test_only_completed_demonstrations_are_kept() -> None:
    outcomes = [
        {"episode_index": 0, "seed": 1000, "success": False, "failure": "dropped"},
        {"episode_index": 1, "seed": 1001, "success": True, "failure": ""},
        {"episode_index": 2, "seed": 1002, "success": True, "failure": ""},
    ]
    assert successful_episodes(outcomes) == [1, 2]


def test_checkpoint_rule_success_then_stages_then_later_step() -> None:
    a, b, c = CheckpointScore(2, 3, 10, 2.0), CheckpointScore(4, 3, 10, 2.5), CheckpointScore(6, 3, 10, 2.5)
    assert choose_checkpoint([a, b, c]) == c
    assert choose_checkpoint([a, b]) == b
    assert choose_checkpoint([CheckpointScore(8, 4, 10, 1.0), c]).step == 8
    wait = ("--policy.phase_switch=wait",)  # inference settings compete like checkpoints; full ties keep the default
    assert choose_checkpoint([c, CheckpointScore(6, 3, 10, 2.5, wait)]) == c
    assert choose_checkpoint([c, CheckpointScore(4, 3, 10, 2.6, wait)]).eval_flags == wait
    with pytest.raises(ValueError, match="different numbers of seeds"):
        choose_checkpoint([a, CheckpointScore(4, 1, 5, 1.0)])


def _eval_info(max_rewards: list[float]) -> dict:
    return {"per_task": [{"metrics": {"max_rewards": max_rewards}}]}


def test_episode_outcomes_join_eval_info_and_the_env_log() -> None:
    log = "\n".join(
        [
            "INFO 2026-01-01 10:00:00 env.py:150 " + OUTCOME_LOG % (5000, "dropped", "reach_person"),
            "progress\rINFO 2026-01-01 10:00:09 env.py:150 " + OUTCOME_LOG % (5002, "success", "done"),
            "INFO 2026-01-01 10:00:09 env.py:150 " + OUTCOME_LOG % (None, "collision", "pick_glass"),  # autoreset
            "INFO 2026-01-01 10:00:10 env.py:150 " + OUTCOME_LOG % (5003, "collision", "reach_person"),
            "INFO 2026-01-01 10:00:10 env.py:152 " + COLLISION_LOG % (5003, "left/gripper", "table_top"),
            "INFO 2026-01-01 10:00:11 env.py:150 " + OUTCOME_LOG % (5004, "collision", "reach_person"),
            "INFO 2026-01-01 10:00:11 env.py:152 " + COLLISION_LOG % (5004, "left/gripper", "table_top"),
        ]
    )
    outcomes = episode_outcomes(_eval_info([1 / 3, 0.0, 1.0, 1 / 3, 1 / 3]), log, 5000, STAGES)
    assert [(o["seed"], o["result"], o["stage"]) for o in outcomes] == [
        (5000, "dropped", "reach_person"),
        (5001, "timeout", "pick_glass"),
        (5002, "success", "done"),
        (5003, "collision", "reach_person"),
        (5004, "collision", "reach_person"),
    ]
    assert outcomes[3]["touched"] == ["left/gripper", "table_top"] and "touched" not in outcomes[0]
    assert failure_counts(outcomes, STAGES) == {
        "pick_glass": {"timeout": 1},
        "reach_person": {"dropped": 1, "collision": 2},
        "handover": {},
    }
    assert collision_counts(outcomes) == [
        {"stage": "reach_person", "robot_geom": "left/gripper", "world_geom": "table_top", "episodes": 2}
    ]
    with pytest.raises(ValueError, match="outside 5000..5002"):
        episode_outcomes(_eval_info([0.0, 0.0, 0.0]), OUTCOME_LOG % (9000, "dropped", "pick_glass"), 5000, STAGES)
    with pytest.raises(ValueError, match="seed 5001: the log says 'timeout' but eval_info.json has 3 stages"):
        episode_outcomes(_eval_info([0.0, 1.0]), "", 5000, STAGES)


def test_held_commands_add_up_the_policy_lines_of_an_evaluation_log() -> None:
    log = "\n".join(
        [
            "WARNING 2026-01-01 10:00:00 emma.py:330 " + HELD_LOG % (12, 300),
            "INFO 2026-01-01 10:00:09 env.py:150 " + OUTCOME_LOG % (5002, "success", "done"),
            "progress\rWARNING 2026-01-01 10:00:20 emma.py:330 " + HELD_LOG % (3, 1200),
        ]
    )
    assert held_commands(log) == {"held_steps": 15, "episodes": 2}
    assert held_commands(OUTCOME_LOG % (5000, "dropped", "pick_glass")) == {"held_steps": 0, "episodes": 0}


def test_comparison_pairs_the_variants_by_seed() -> None:
    # emma solves seeds 0, 1, 2; control seed 2 only: discordant 2 vs 0, exact p = 2 * (1/2)^2.
    paired = {"emma": [True, True, True, False], "control": [False, False, True, False]}
    (row,) = comparison_rows({"emma": (3, 4), "control": (1, 4)}, "emma", paired)
    assert (row["variant"], row["mcnemar_only_reference"], row["mcnemar_only_variant"]) == ("control", 2, 0)
    assert row["mcnemar_p_value"] == pytest.approx(0.5)
    assert 0.0 < row["power_at_paper_rates"] < 0.2  # 4 trials each cannot resolve 82% vs 52%
    assert "mcnemar_p_value" not in comparison_rows({"emma": (3, 4), "control": (1, 4)}, "emma")[0]


def test_checkpoint_training_times_add_up_over_a_resumed_run() -> None:
    first = (
        "INFO 2026-01-01 10:00:00 ain.py:600 Start offline training on a fixed dataset\n"
        "INFO 2026-01-01 10:01:40 ain.py:688 Checkpoint policy after step 100\n"
        "INFO 2026-01-01 10:02:00 ain.py:640 step:110 loss:0.5\n"  # killed here: steps 101-110 are redone
    )
    resumed = (
        "INFO 2026-01-01 11:00:00 ain.py:600 Start offline training on a fixed dataset\n"
        "INFO 2026-01-01 11:01:30 ain.py:688 Checkpoint policy after step 200\n"
    )
    assert checkpoint_train_seconds([first, resumed]) == {100: 100.0, 200: 190.0}


def test_time_split_by_stage_title() -> None:
    timings = {"record x": 1.0, "convert y": 2.0, "merge": 3.0, "resize z": 4.0, "train a x": 10.0, "validate a": 5.0}
    assert time_split({**timings, "test a": 6.0}) == {"data": 10.0, "training": 10.0, "evaluation": 11.0, "total": 31.0}
    with pytest.raises(ValueError, match="no part of the wall-time split"):
        time_split({"report": 1.0})
    # Side by side, the wall total is the data stages plus the longest configuration.
    side_by_side = {**timings, "train b x": 12.0, "validate b x": 1.0, "test a": 6.0}
    assert time_split(side_by_side, ("a", "b")) == {
        "data": 10.0, "training": 22.0, "evaluation": 12.0, "total": 10.0 + 21.0
    }  # fmt: skip


def test_the_env_logs_how_an_episode_ended_once(caplog: pytest.LogCaptureFixture) -> None:
    """The expert completes static seed 1001: one outcome line with that seed, none for the steps after the end."""
    from lerobot_emma.envs.env import EmmaEnv
    from lerobot_emma.envs.expert import ScriptedExpert

    env = EmmaEnv("handover_wine", static=True, render_cameras=False)
    try:
        env.reset(seed=1001)
        expert = ScriptedExpert(env.task_def, env.sim, "static")
        with caplog.at_level(logging.INFO, logger="lerobot_emma.envs.env"):
            for _ in range(20 * env.fps):
                *_, terminated, _, info = env.step(expert.act())
                if terminated:
                    break
            env.step(expert.act())  # after the end: no second line
    finally:
        env.close()
    assert info["is_success"]
    assert caplog.messages == [OUTCOME_LOG % (1001, "success", "done")]


def test_the_sim_recorder_writes_each_episodes_outcome(tmp_path: Path) -> None:
    from lerobot.configs.dataset import DatasetRecordConfig

    from lerobot_emma.datasets.outcomes import read_outcomes
    from lerobot_emma.recording.sim_recorder import SimRecordConfig, record_sim
    from lerobot_emma.robots.emma_sim import EmmaSimConfig
    from lerobot_emma.teleoperators.emma_expert import EmmaExpertConfig

    cfg = SimRecordConfig(
        robot=EmmaSimConfig(static=True, image_size=32, seed=1000, calibration_dir=tmp_path / "calibration"),
        teleop=EmmaExpertConfig(mode="static"),
        dataset=DatasetRecordConfig(
            repo_id="local/x",
            root=tmp_path / "ds",
            num_episodes=1,
            episode_time_s=0.2,
            push_to_hub=False,
            no_stamp=True,
            streaming_encoding=True,
        ),
        num_workers=1,
    )
    summary = record_sim(cfg)
    expected = [
        {
            "episode_index": 0,
            "seed": 1000,
            "success": False,
            "stages_reached": 0,
            "failure": "timeout",
            "frames": 6,
            "done_frame": None,
        }
    ]
    assert read_outcomes(tmp_path / "ds") == list(summary.outcomes) == expected and summary.successes == 0
    with pytest.raises(FileNotFoundError, match="no episode outcomes"):
        read_outcomes(tmp_path)
