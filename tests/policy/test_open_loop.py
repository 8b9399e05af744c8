"""Open-loop chunk errors: de-normalized with each source's statistics, masked by validity, per quantity."""

from __future__ import annotations

from pathlib import Path

import pytest

from lerobot_emma import schema
from lerobot_emma.policies.emma import modeling_emma
from lerobot_emma.policies.emma.open_loop import QUANTITIES, open_loop_errors
from lerobot_emma.policies.emma.processor_emma import EmmaSourceNormalizerStep
from tests.policy.tiny import REPO_ID

_S = schema.ACTION_SLICES
SLICES = {"joints": _S["joints"], "ee": _S["ee_world"], "nav": _S["base_pose"]}


def test_a_prediction_one_std_off_has_the_sources_std_as_error(
    trained_checkpoint: Path, tiny_dataset: tuple[Path, list], monkeypatch: pytest.MonkeyPatch
) -> None:
    def one_std_off(self, batch):  # noqa: ANN001, ANN202  (normalized targets + 1, phase logits right)
        targets = batch[schema.ACTION].float()
        out = {head: targets[..., s] + 1.0 for head, s in SLICES.items()}
        out["phase"] = (targets[..., _S["phase"]][..., 0] * 2 - 1) * 10
        return out

    monkeypatch.setattr(modeling_emma.EmmaModel, "forward", one_std_off)
    errors = open_loop_errors(trained_checkpoint, tiny_dataset[0], REPO_ID, max_samples=40, batch_size=16)

    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_pre_post_processors

    pre, _ = make_pre_post_processors(PreTrainedConfig.from_pretrained(trained_checkpoint), str(trained_checkpoint))
    step = next(s for s in pre.steps if isinstance(s, EmmaSourceNormalizerStep))
    assert set(errors) == {"human", "robot"}
    assert set(errors["robot"]) >= {"arm_joints_rad_samples", "gripper_opening"} and "hands_m" not in errors["robot"]
    assert "hands_m" in errors["human"] and "arm_joints_rad" not in errors["human"]  # each head on its own source
    for source, quantities in errors.items():
        std = step.state_dict()[f"{source}.{schema.ACTION}.std"]
        for name, (head, dims) in QUANTITIES.items():
            if name not in quantities:
                continue
            head_std = std[SLICES[head]][dims]
            if name == "hands_m":  # left and right valid on different frames: a weighted mean of their stds
                assert float(head_std.min()) - 1e-6 <= quantities[name] <= float(head_std.max()) + 1e-6
            else:
                assert quantities[name] == pytest.approx(float(head_std.mean()), rel=1e-5), (source, name)
        if "phase_accuracy" in quantities:
            assert quantities["phase_accuracy"] == 1.0
