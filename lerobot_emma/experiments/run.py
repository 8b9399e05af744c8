"""One protocol end to end: collect every source's budget, convert, merge per variant, train, validate every
checkpoint, test the chosen one, test the inference ablations on their parent's checkpoint, write the report.

Stages are :class:`lerobot_emma.pipeline.Pipeline`'s (stock commands, reused when their output exists), in
``<out>/work_<scale>``: protocols run into the same ``--out`` share what they have in common (H2's and H3's largest
point reuse H1's EMMA training, the unseen scene reuses H1's Mobile ALOHA), since a training run is named by its
recipe and its data, and an evaluation by its training, checkpoint, task and seeds.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from lerobot_emma.experiments.collect import Collected, collect, convert
from lerobot_emma.experiments.configs import RECIPES, ExperimentConfig, ExperimentScale, Source, Variant
from lerobot_emma.learn_protocol import SeedPlan
from lerobot_emma.learn_report import VariantResult
from lerobot_emma.pipeline import Pipeline, Scale, evaluated_as, evaluation_name, learn_variant


@dataclass
class VariantRun:
    """A variant's data and result: its training (shared with any variant of the same recipe and data) and test."""

    variant: Variant
    training: str  # the training run's name (``train_<training>``)
    data: list[Collected]
    result: VariantResult | None = None  # trained variants
    test: list[dict] | None = None  # the test outcomes (an ablation's own; a trained variant's = result.test)
    checkpoint: Path | None = None


def pipeline_scale(scale: ExperimentScale) -> Scale:
    """The :class:`~lerobot_emma.pipeline.Scale` the pipeline's stages read (recording, training, evaluation)."""
    return Scale(
        human_episodes=scale.round_episodes,
        robot_episodes=scale.round_episodes,
        mobile_episodes=scale.round_episodes,
        robot_episode_s=0.0,  # robot recordings last up to their task's trial limit (:mod:`.collect`)
        mobile_episode_s=0.0,
        steps=scale.steps,
        batch_size=scale.batch_size,
        eval_episodes=scale.test_trials,
        eval_episode_length=scale.eval_episode_length,
        policy_args=scale.policy_args,
        variants=(),
        checkpoints=scale.checkpoints,
        validation_episodes=scale.validation_trials,
        workers=scale.workers,
        image_size=scale.image_size,
        stop_after_done_s=scale.stop_after_done_s,
        lossless_video=scale.lossless_video,
        static_joint_noise_rad=scale.static_joint_noise_rad,
        human_sim_args=scale.human_sim_args,
    )


def seed_plan(scale: ExperimentScale) -> SeedPlan:
    """Validation and test seeds (the learn protocol's ranges; the data's are checked by :mod:`.collect`)."""
    return SeedPlan.for_counts(0, 0, 0, scale.validation_trials, scale.test_trials)


def run_experiment(
    config: ExperimentConfig, scale_name: str, scale: ExperimentScale, out: Path, device: str
) -> tuple[Pipeline, list[VariantRun]]:
    """Every stage of ``config`` at ``scale`` in ``out``; returns the pipeline (its timings) and the variants."""
    pipe = Pipeline(out, scale_name, pipeline_scale(scale), device, task=config.task)
    variants = config.variants()
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ValueError(f"{config.type}: variant names repeat: {names}")
    collected: dict[Source, Collected] = {}
    for source in dict.fromkeys(s for v in variants for s in v.sources):  # record each source once, in order
        collected[source] = collect(pipe, scale, source)
    datasets: dict[Source, list[Path]] = {}
    for source, data in collected.items():
        parts = convert(pipe, data)
        datasets[source] = [pipe.resize(p, scale.resize) for p in parts] if scale.resize else parts
    runs: dict[str, VariantRun] = {}
    trainings: dict[str, tuple[Path, tuple[str, ...]]] = {}  # training name -> its dataset and recipe's flags
    for v in variants:
        if v.checkpoint_of is not None:
            parent = runs.get(v.checkpoint_of)
            if parent is None:
                raise ValueError(f"{config.type}: {v.name} reuses {v.checkpoint_of!r}, not a trained variant before it")
            runs[v.name] = VariantRun(v, parent.training, parent.data)
            continue
        data = [collected[s] for s in v.sources]
        mix = "__".join(d.label for d in data)
        parts = [p for s in v.sources for p in datasets[s]]
        dataset = pipe.merge(f"mix_{mix}", parts) if len(parts) > 1 else parts[0]
        trainings[f"{v.recipe}__{mix}"] = (dataset, RECIPES[v.recipe])
        runs[v.name] = VariantRun(v, f"{v.recipe}__{mix}", data)
    seeds = seed_plan(scale)
    trained = [r for r in runs.values() if r.variant.checkpoint_of is None]
    # Training runs side by side, one core each (the learn protocol's measured choice on 2 cores), then the
    # validations and tests of each (training, evaluation task) pair the same way.
    concurrent = max(1, min(len(trainings), os.cpu_count() or 1))
    if concurrent > 1:
        pipe.threads, pipe.echo = max(1, (os.cpu_count() or 1) // concurrent), False
    with ThreadPoolExecutor(max_workers=concurrent) as pool:
        list(pool.map(lambda item: pipe.train(item[0], *item[1]), trainings.items()))
        evaluations = {(r.training, r.variant.eval_task or config.task) for r in trained}

        def evaluate(key: tuple[str, str]) -> VariantResult:
            training, task = key
            dataset, flags = trainings[training]
            return learn_variant(pipe, training, dataset, training, flags, seeds, ((),), task)

        results = dict(zip(sorted(evaluations), pool.map(evaluate, sorted(evaluations)), strict=True))
    pipe.threads, pipe.echo = None, True
    for r in trained:
        r.result = results[r.training, r.variant.eval_task or config.task]
        r.test, r.checkpoint = r.result.test, r.result.checkpoint
    for r in runs.values():
        if r.variant.checkpoint_of is None:
            continue
        parent = runs[r.variant.checkpoint_of]
        task = r.variant.eval_task or config.task
        flags = r.variant.eval_flags
        folder = pipe.evaluate(
            evaluation_name(evaluated_as(pipe, r.training, task), "test", parent.checkpoint, flags),
            parent.checkpoint,
            flags,
            seed=seeds.test.start,
            episodes=len(seeds.test),
            title=f"test {r.variant.name} ({r.variant.checkpoint_of}'s checkpoint {' '.join(flags)}) with lerobot-eval",
            task=task,
        )
        r.test, r.checkpoint = pipe.outcomes(folder, seeds.test.start, task), parent.checkpoint
    return pipe, [runs[n] for n in names]
