"""Benchmark: EMMA policy training throughput and inference latency on CPU, next to LeRobot's ACT.

All policies run in this process on the same inputs, batches of synthetic data in the shapes ``lerobot-train``
hands them: three cameras (ego, two wrists) and the 14 joints. The EMMA-vs-ACT comparison is at the same input
resolution: every policy is fed 112x112 images, EMMA's default backbone resolution (``EmmaConfig.image_size``),
so EMMA's default configuration (:class:`EmmaConfig`, with all its observation keys) runs unchanged and ACT's
ResNet-18 sees the same pixels as EMMA's. (Fed the datasets' 224x224 frames, EMMA would halve them and ACT would
not, which flatters the ratio.) The baseline is LeRobot's ACT (random init, VAE on, ``chunk_size`` = EMMA's, 16-D
action = the robot command) with ``dim_feedforward`` chosen so its parameter count matches EMMA's. A third row is
the CPU preset (``EmmaConfig(preset="cpu")``: convnet stem at 64 px, small trunk, bf16 autocast as
``lerobot-train`` / ``lerobot-eval`` run it), fed the same images, which it resizes to 64 px itself; its ratio
is the preset against ACT at 112 px, not a resolution-matched comparison.

- training: samples/s of forward + backward + AdamW step, batch ``--policy-batch-size`` (EMMA: half human, half
  robot samples, as co-training does; ACT sees every camera of every sample).
- inference: ms per chunk for one robot observation through preprocessor, ``predict_action_chunk`` and
  postprocessor (EMMA's includes the phase-aware decode into 16-D commands), median of ``--policy-repeats``.

Targets from the issue: EMMA default config <= 100 ms per chunk on the 2-core dev machine, and an EMMA/ACT
latency ratio <= 1.0 at matched parameter count and input resolution. PASS/MISS is printed; the benchmark never
fails on it. The dev machine is shared by several jobs, so timings there are contended; there two OpenMP threads
spin against the other jobs (an order of magnitude slower), hence ``--policy-threads 1`` by default.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import torch
from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy
from lerobot.policies.act.processor_act import make_act_pre_post_processors

from lerobot_emma import schema
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.policies.emma.processor_emma import make_emma_pre_post_processors

NAME = "policy"
TARGET_MS = 100.0
TARGET_RATIO = 1.0
COLUMNS = ("policy", "backbone input", "params M", "train samples/s", "inference ms/chunk", "latency vs ACT")
H = W = EmmaConfig.image_size  # every policy gets images at EMMA's default backbone resolution


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy-batch-size", type=int, default=8, help="training batch size")
    parser.add_argument("--policy-train-steps", type=int, default=4, help="timed training steps per policy")
    parser.add_argument("--policy-repeats", type=int, default=15, help="timed inference calls per policy")
    parser.add_argument(
        "--policy-threads", type=int, default=1, help="torch intra-op threads (0: torch default = one per core)"
    )


def emma_features() -> tuple[dict[str, PolicyFeature], dict[str, PolicyFeature]]:
    """EMMA's input/output features as ``make_policy`` derives them from an EMMA dataset."""
    inputs = {key: PolicyFeature(FeatureType.VISUAL, (3, H, W)) for key in schema.IMAGE_KEYS}
    for key, spec in schema.emma_features().items():
        if key.startswith("observation.") and key not in schema.IMAGE_KEYS:
            inputs[key] = PolicyFeature(FeatureType.STATE, tuple(spec["shape"]))
    return inputs, {schema.ACTION: PolicyFeature(FeatureType.ACTION, (len(schema.ACTION_NAMES),))}


def n_params(policy: torch.nn.Module) -> int:
    return sum(p.numel() for p in policy.parameters())


def act_config(chunk_size: int, dim_feedforward: int) -> ACTConfig:
    """ACT on the same cameras and joints, 16-D command output, random init (nothing downloaded)."""
    inputs = {key: PolicyFeature(FeatureType.VISUAL, (3, H, W)) for key in schema.IMAGE_KEYS}
    inputs[schema.OBS_STATE] = PolicyFeature(FeatureType.STATE, (len(schema.JOINT_NAMES),))
    return ACTConfig(
        device="cpu",
        chunk_size=chunk_size,
        n_action_steps=chunk_size,
        pretrained_backbone_weights=None,
        dim_feedforward=dim_feedforward,
        input_features=inputs,
        output_features={schema.ACTION: PolicyFeature(FeatureType.ACTION, (len(schema.ROBOT_COMMAND_NAMES),))},
    )


def matched_act(target_params: int, chunk_size: int) -> ACTPolicy:
    """ACT whose ``dim_feedforward`` (bisection) brings its parameter count closest to ``target_params``."""
    lo, hi = 64, 16384
    while hi - lo > 16:
        mid = (lo + hi) // 2
        if n_params(ACTPolicy(act_config(chunk_size, mid))) < target_params:
            lo = mid
        else:
            hi = mid
    return ACTPolicy(act_config(chunk_size, hi))


def observation(batch: int, robot: bool = True, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """A raw (unnormalized) EMMA observation batch, images in [0, 1]."""
    g = generator or torch.Generator().manual_seed(0)
    obs = {key: torch.rand(batch, 3, H, W, generator=g) for key in schema.IMAGE_KEYS}
    obs[schema.OBS_STATE] = torch.randn(batch, 14, generator=g) * 0.3
    obs[schema.OBS_EE_POS] = torch.randn(batch, 6, generator=g) * 0.3
    obs[schema.OBS_WAYPOINTS] = torch.randn(batch, 3 * schema.WAYPOINT_HISTORY, generator=g)
    obs[schema.OBS_CAMERA_POSE] = torch.tensor([[0.1, 0.0, 1.6, 0.0, 0.0, 0.0, 1.0]]).repeat(batch, 1)
    obs[schema.OBS_BASE_POSE] = torch.zeros(batch, 3)
    obs[schema.OBS_EMBODIMENT] = torch.full(
        (batch,), float(schema.Embodiment.ROBOT if robot else schema.Embodiment.HUMAN)
    )
    obs[schema.OBS_VALID] = torch.ones(batch, 5)
    return obs


def emma_train_batch(config: EmmaConfig, batch: int) -> dict[str, torch.Tensor]:
    """Half human, half robot samples with K + 1 world-frame action frames, as the dataset yields them."""
    g = torch.Generator().manual_seed(1)
    obs = observation(batch, generator=g)
    human = torch.arange(batch) < batch // 2
    obs[schema.OBS_EMBODIMENT] = torch.where(human, 0.0, 1.0)
    obs[schema.OBS_VALID][human] = torch.tensor([0.0, 0.0, 1.0, 1.0, 1.0])
    action = torch.randn(batch, config.chunk_size + 1, len(schema.ACTION_NAMES), generator=g) * 0.2
    action[..., schema.ACTION_SLICES["valid"]] = 1.0
    action[human, :, schema.ACTION_SLICES["valid"].start] = 0.0
    action[..., schema.ACTION_SLICES["phase"]] = (action[..., schema.ACTION_SLICES["phase"]] > 0).float()
    obs[schema.ACTION] = action
    obs["action_is_pad"] = torch.zeros(batch, config.chunk_size + 1, dtype=torch.bool)
    return obs


def precision(policy: torch.nn.Module) -> contextlib.AbstractContextManager:
    """bf16 autocast when the policy's config asks for it (``use_amp``), as lerobot-train and lerobot-eval do."""
    if getattr(policy.config, "use_amp", False):
        return torch.autocast(device_type="cpu")
    return contextlib.nullcontext()


def train_rate(policy: torch.nn.Module, batch: dict, steps: int) -> float:
    """Samples per second of forward + backward + optimizer step (one untimed warm-up step)."""
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-5)
    policy.train()
    size = next(v for v in batch.values() if isinstance(v, torch.Tensor)).shape[0]
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        with precision(policy):
            loss, _ = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i:
            times.append(time.perf_counter() - t0)
    return size / statistics.median(times)


def latency_ms(policy, pre, post, obs: dict, repeats: int) -> float:
    """Median ms per chunk: preprocessor + predict_action_chunk + postprocessor of the first step."""
    times = []
    with torch.inference_mode(), precision(policy):
        for i in range(repeats + 2):
            t0 = time.perf_counter()
            chunk = policy.predict_action_chunk(pre(dict(obs)))
            post(chunk[:, 0])
            if i >= 2:
                times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def run(args: argparse.Namespace) -> dict:
    torch.manual_seed(0)
    threads = torch.get_num_threads()
    if args.policy_threads:
        torch.set_num_threads(args.policy_threads)
    try:
        return _run(args)
    finally:
        torch.set_num_threads(threads)


def emma_case(config: EmmaConfig, batch_size: int) -> tuple[EmmaPolicy, object, object, dict]:
    """An EMMA policy, its processors (unit per-source statistics) and a preprocessed training batch."""
    policy = EmmaPolicy(config)
    widths = {schema.OBS_STATE: 14, schema.OBS_EE_POS: 6, schema.OBS_WAYPOINTS: 3 * schema.WAYPOINT_HISTORY}
    widths[schema.ACTION] = len(schema.ACTION_NAMES)
    unit = {key: {"mean": torch.zeros(n), "std": torch.ones(n)} for key, n in widths.items()}
    pre, post = make_emma_pre_post_processors(config, source_stats={"human": unit, "robot": unit})
    return policy, pre, post, pre(emma_train_batch(config, batch_size))


def backbone_input(image_size: int | None) -> str:
    """The image size a backbone sees for the inputs (EMMA resizes them to ``image_size`` rows; None: as given)."""
    return f"{H}x{W}" if image_size is None else f"{image_size}x{round(W * image_size / H)}"


def _run(args: argparse.Namespace) -> dict:
    inputs, outputs = emma_features()
    features = {"device": "cpu", "input_features": inputs, "output_features": outputs}
    config = EmmaConfig(**features)
    preset = EmmaConfig(preset="cpu", **features)
    emma, emma_pre, emma_post, emma_batch = emma_case(config, args.policy_batch_size)
    cpu, cpu_pre, cpu_post, cpu_batch = emma_case(preset, args.policy_batch_size)
    act = matched_act(n_params(emma), config.chunk_size)
    stats = {key: {"mean": torch.zeros(3, 1, 1), "std": torch.ones(3, 1, 1)} for key in schema.IMAGE_KEYS}
    stats[schema.OBS_STATE] = {"mean": torch.zeros(14), "std": torch.ones(14)}
    stats[schema.ACTION] = {"mean": torch.zeros(16), "std": torch.ones(16)}
    act.config.normalization_mapping = {k: NormalizationMode.MEAN_STD for k in ("VISUAL", "STATE", "ACTION")}
    act_pre, act_post = make_act_pre_post_processors(act.config, stats)

    act_batch = observation(args.policy_batch_size)
    act_batch = {k: v for k, v in act_batch.items() if k in act.config.input_features}
    act_batch[schema.ACTION] = torch.randn(args.policy_batch_size, config.chunk_size, 16) * 0.2
    act_batch["action_is_pad"] = torch.zeros(args.policy_batch_size, config.chunk_size, dtype=torch.bool)
    act_batch = act_pre(act_batch)

    obs = observation(1)
    act_obs = {k: v for k, v in obs.items() if k in act.config.input_features}
    cases = (
        ("ACT (LeRobot, matched params)", None, act, act_pre, act_post, act_batch, act_obs),
        ("EMMA (default config)", config.image_size, emma, emma_pre, emma_post, emma_batch, obs),
        ("EMMA CPU preset (preset=cpu, bf16)", preset.image_size, cpu, cpu_pre, cpu_post, cpu_batch, obs),
    )
    rows, latency = [], {}
    for name, image_size, policy, pre, post, batch, inp in cases:
        rate = train_rate(policy, batch, args.policy_train_steps)
        latency[name] = latency_ms(policy, pre, post, inp, args.policy_repeats)
        rows.append(
            {
                "policy": name,
                "backbone input": backbone_input(image_size),
                "params M": f"{n_params(policy) / 1e6:.2f}",
                "train samples/s": f"{rate:.1f}",
                "inference ms/chunk": f"{latency[name]:.1f}",
            }
        )
    act_ms, emma_ms, cpu_ms = (latency[case[0]] for case in cases)
    for row in rows:
        row["latency vs ACT"] = f"{latency[row['policy']] / act_ms:.2f}"
    ratio = emma_ms / act_ms
    notes = [
        f"{'PASS' if emma_ms <= TARGET_MS else 'MISS'}: EMMA inference {emma_ms:.1f} ms/chunk at {H}x{W} "
        f"(target <= {TARGET_MS:.0f})",
        f"{'PASS' if ratio <= TARGET_RATIO else 'MISS'}: EMMA/ACT latency ratio {ratio:.2f} at the same input "
        f"resolution and parameter count (target <= {TARGET_RATIO})",
        f"CPU preset: {cpu_ms:.1f} ms/chunk, {cpu_ms / act_ms:.2f}x ACT at {H}x{W}, {cpu_ms / emma_ms:.2f}x EMMA's "
        f"default config (the preset resizes the {H}-px inputs to {preset.image_size} px itself)",
        f"chunk_size {config.chunk_size}; ACT dim_feedforward {act.config.dim_feedforward}; "
        f"batch {args.policy_batch_size}; torch threads {torch.get_num_threads()}",
    ]
    return {
        "title": f"EMMA policy vs ACT on CPU (same process, same {H}x{W} inputs, same backbone resolution)",
        "columns": COLUMNS,
        "rows": rows,
        "notes": notes,
    }


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))
