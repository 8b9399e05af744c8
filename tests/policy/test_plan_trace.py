"""``python -m lerobot_emma.policies.emma.plan_trace``: lerobot-eval with every re-plan of the policy traced."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.policies.emma.plan_trace import main
from tests.policy.tiny import POLICY_SIZES


@pytest.mark.slow
def test_trace_holds_one_row_per_replan_of_each_episode_and_restores_the_policy(
    trained_checkpoint: Path, tmp_path: Path
) -> None:
    methods = (EmmaPolicy.predict_action_chunk, EmmaPolicy.reset)
    steps, episodes = 12, 2
    trace = main(
        [
            f"--trace={tmp_path / 'trace.jsonl'}",
            f"--policy.path={trained_checkpoint}",
            "--policy.device=cpu",
            "--env.type=emma",
            "--env.task=handover_wine",
            f"--env.episode_length={steps}",
            f"--eval.n_episodes={episodes}",
            "--eval.batch_size=1",
            f"--output_dir={tmp_path / 'eval'}",
        ]
    )
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    per_episode = math.ceil(steps / POLICY_SIZES["n_action_steps"])
    assert [(r["episode"], r["replan"]) for r in rows] == [(e, k) for e in range(episodes) for k in range(per_episode)]
    for row in rows:
        assert all(0.0 <= p <= 1.0 for p in row["p_nav"]) and len(row["nav"]) == len(row["p_nav"])
    assert rows[0]["base_pose"] == [0.0, 0.0, 0.0]  # each episode starts at the odometry origin
    assert rows[per_episode]["base_pose"] == [0.0, 0.0, 0.0]
    assert rows[0]["waypoint_newest"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    assert trace.with_suffix(".png").stat().st_size > 0
    assert (EmmaPolicy.predict_action_chunk, EmmaPolicy.reset) == methods
