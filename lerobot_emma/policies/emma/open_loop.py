"""Open-loop chunk error of a trained EMMA checkpoint on demonstrations, per source and head, in metric units.

Where closed-loop evaluation says *whether* a policy solves the task, this says *which head* is wrong: each
sample's predicted chunk is compared with the demonstration's own chunk (the training targets, built by the
checkpoint's own preprocessor), only where the target is valid, de-normalized with the sample's source
statistics. Run on demonstrations the checkpoint was not trained on, it is the held-out error of item (b) of
the issue "EMMA learns".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from lerobot_emma import schema

from .configuration_emma import EmmaConfig
from .processor_emma import DECODE_MEAN, DECODE_STD
from .targets import SOURCES, embodiment_index, head_masks, head_slices

_ARM = [i for i in range(len(schema.JOINT_NAMES)) if i not in schema.GRIPPER_INDICES]
#: Reported quantities: name -> (head, dims of the head's output).
QUANTITIES = {
    "arm_joints_rad": ("joints", _ARM),
    "gripper_opening": ("joints", list(schema.GRIPPER_INDICES)),
    "hands_m": ("ee", list(range(6))),
    "base_xy_m": ("nav", [0, 1]),
    "base_heading_rad": ("nav", [2]),
}


def open_loop_errors(
    checkpoint: str | Path,
    dataset_root: str | Path,
    repo_id: str,
    max_samples: int = 512,
    batch_size: int = 32,
    seed: int = 0,
) -> dict[str, dict[str, float]]:
    """Mean absolute chunk error per source (``human``, ``robot``) and quantity, and the phase accuracy.

    ``max_samples`` frames are drawn uniformly (``seed``) from the dataset; every step of their chunks counts
    where its target is valid. A source or quantity without a valid target is absent from the result.
    """
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.policies.factory import make_pre_post_processors

    from .modeling_emma import EmmaPolicy

    checkpoint = str(checkpoint)
    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.device = "cpu"
    policy = EmmaPolicy.from_pretrained(checkpoint, config=config).eval()
    pre, _ = make_pre_post_processors(
        config, pretrained_path=checkpoint, preprocessor_overrides={"device_processor": {"device": "cpu"}}
    )
    meta = LeRobotDatasetMetadata(repo_id, root=dataset_root)
    dataset = LeRobotDataset(repo_id, root=dataset_root, delta_timestamps=resolve_delta_timestamps(config, meta))
    rng = np.random.default_rng(seed)
    indices = np.sort(rng.choice(len(dataset), size=min(max_samples, len(dataset)), replace=False))

    sums: dict[tuple[str, str], list[float]] = {}  # (source, quantity) -> [sum of |error|, count]
    for start in tqdm(range(0, len(indices), batch_size), desc="open-loop chunks", unit="batch"):
        items = [dataset[int(i)] for i in indices[start : start + batch_size]]
        batch = {k: torch.stack([it[k] for it in items]) for k in items[0] if isinstance(items[0][k], torch.Tensor)}
        batch["task"] = [it["task"] for it in items]
        with torch.inference_mode():
            batch = pre(batch)
            pred = policy.head_outputs(batch)
        _accumulate(sums, pred, batch, config)
    out: dict[str, dict[str, float]] = {}
    for (source, name), (total, count) in sums.items():
        out.setdefault(source, {})[name] = total / count
        out[source][f"{name}_samples"] = count
    return out


def _accumulate(sums: dict, pred: dict[str, torch.Tensor], batch: dict, config: EmmaConfig) -> None:
    """Add one batch's metric errors to ``sums``: navigation as base poses, whatever the head regresses (a velocity
    chunk integrated as the policy executes it) against the demonstration's own future poses."""
    from .modeling_emma import navigation_poses

    targets = batch[schema.ACTION].float()
    mean, std = batch[DECODE_MEAN].float(), batch[DECODE_STD].float()
    metric = targets * std[:, None] + mean[:, None]
    cuts = head_slices()  # the targets' poses
    predicted = {
        head: pred[head].float() * std[:, None, cuts[head]] + mean[:, None, cuts[head]] for head in ("joints", "ee")
    }
    predicted["nav"] = navigation_poses(pred["nav"].float(), mean, std, config.navigation_target, config.fps)
    emb = embodiment_index(batch[schema.OBS_EMBODIMENT])
    masks = head_masks(targets, emb)  # the loss's masks: valid targets of the heads each source trains
    for s, source in enumerate(SOURCES):
        rows = emb == s
        if not bool(rows.any()):
            continue
        for name, (head, dims) in QUANTITIES.items():
            err = (predicted[head][rows] - metric[rows][..., cuts[head]]).abs()
            err, mask = err[..., dims], masks[head][rows][..., dims]
            if float(mask.sum()) > 0:
                acc = sums.setdefault((source, name), [0.0, 0.0])
                acc[0] += float((err * mask).sum())
                acc[1] += float(mask.sum())
        valid = masks["phase"][rows][..., 0]
        if float(valid.sum()) > 0:
            label = targets[rows][..., cuts["phase"]][..., 0] > 0.5
            right = ((pred["phase"].float()[rows] > 0.0) == label).float()
            acc = sums.setdefault((source, "phase_accuracy"), [0.0, 0.0])
            acc[0] += float((right * valid).sum())
            acc[1] += float(valid.sum())
