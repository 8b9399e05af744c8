"""Demonstrations collected up to a budget: rounds of recordings on consecutive seeds until a source's minutes (or
static episodes) are met, then the shortest prefix of whole kept episodes that meets it.

A stream (one kind of demonstration in one task) is recorded in rounds of ``round_episodes`` episodes, round ``r``
on seeds ``first + r * round_episodes ..``, each round its own stage (``raw_<kind>_<task>_s<seed>``, robot ones
``raw_robot_...``): every budget of the same stream takes a prefix of the same episodes, so a larger budget later
(another protocol in the same ``--out``, H3's next point) records only the rounds it adds. Robot demonstrations the
expert did not complete are not kept; the budget counts kept ones only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_emma import schema
from lerobot_emma.datasets.outcomes import read_outcomes
from lerobot_emma.envs.tasks import make_task
from lerobot_emma.experiments.configs import ExperimentScale, Source
from lerobot_emma.learn_protocol import HUMAN_SEED, MOBILE_SEED, STATIC_SEED, VALIDATION_SEED
from lerobot_emma.pipeline import Pipeline

# Each kind's seeds start at the learn protocol's first seed and must stay below the next kind's.
FIRST_SEED = {"human": HUMAN_SEED, "static": STATIC_SEED, "mobile": MOBILE_SEED}
SEED_LIMIT = {"human": STATIC_SEED, "static": MOBILE_SEED, "mobile": VALIDATION_SEED}


@dataclass
class Collected:
    """A source's kept demonstrations: per round, the raw folder and the episode indices kept, in seed order."""

    source: Source
    budget: float  # minutes, or static episodes, at the run's scale
    rounds: list[tuple[Path, list[int]]] = field(default_factory=list)
    minutes: float = 0.0  # of the kept episodes
    recorded: int = 0  # episodes recorded in the rounds used (kept or not)
    not_kept: dict[int, str] = field(default_factory=dict)  # seed -> the expert's failure

    @property
    def episodes(self) -> int:
        return sum(len(kept) for _, kept in self.rounds)

    @property
    def label(self) -> str:
        """Names the kept data in stage folders: kind, task, episodes and conversion."""
        raw = "" if self.source.retarget else "_no_retarget"
        return f"{self.source.kind}_{self.source.task}_{self.episodes}ep{raw}"

    def as_dict(self) -> dict:
        unit = self.source.unit
        return {
            "kind": self.source.kind,
            "task": self.source.task,
            "retarget": self.source.retarget,
            f"budget_{unit}": self.budget,
            "episodes_kept": self.episodes,
            "episodes_recorded": self.recorded,
            "minutes_kept": self.minutes,
            "not_kept": self.not_kept,
        }


def _round(pipe: Pipeline, scale: ExperimentScale, source: Source, seed: int) -> tuple[Path, list[dict]]:
    """Record (or reuse) the round starting at ``seed``; returns its folder and per-episode records in seed order
    (``kept``, ``minutes``, ``seed``, ``failure``, ``index``)."""
    n = scale.round_episodes
    stream = f"{source.kind}_{source.task}_s{seed}"
    if source.kind == "human":
        raw = pipe.record_human(seed=seed, episodes=n, name=stream, task=source.task)
        index = json.loads((raw / "episodes.json").read_text())["episodes"]
        rows = [
            {"index": e["episode"], "seed": e["seed"], "kept": True, "minutes": e["duration_s"] / 60, "failure": None}
            for e in index
        ]
        return raw, rows
    episode_s = make_task(source.task).episode_seconds  # the trial limit; recordings end soon after the task is done
    noise = scale.static_joint_noise_rad if source.kind == "static" else 0.0
    raw = pipe.record_sim(source.kind, n, episode_s, seed=seed, name=stream, noise=noise, task=source.task)
    rows = [
        {
            "index": int(o["episode_index"]),
            "seed": int(o["seed"]),
            "kept": bool(o["success"]),
            "minutes": o["frames"] / schema.FPS / 60,
            "failure": o["failure"],
        }
        for o in read_outcomes(raw)
    ]
    return raw, rows


def collect(pipe: Pipeline, scale: ExperimentScale, source: Source) -> Collected:
    """Record rounds until ``source``'s budget at ``scale`` is met by kept episodes; an error names the stream when
    its seeds would run into the next kind's or the expert kept none of a round's episodes."""
    budget = scale.budget(source)
    result = Collected(source, budget)
    seed = FIRST_SEED[source.kind]
    have = 0.0
    while have < budget:
        if seed + scale.round_episodes > SEED_LIMIT[source.kind]:
            raise SystemExit(
                f"experiment: {source.kind} demonstrations of {source.task} need seeds past "
                f"{SEED_LIMIT[source.kind]} (the next range) for a budget of {budget:g} {source.unit}"
            )
        raw, rows = _round(pipe, scale, source, seed)
        if not any(r["kept"] for r in rows) and not result.rounds:
            raise SystemExit(f"experiment: the expert completed none of the {len(rows)} episodes in {raw}")
        kept = []
        for row in rows:
            if have >= budget:
                break
            result.recorded += 1
            if not row["kept"]:
                result.not_kept[row["seed"]] = row["failure"]
                continue
            kept.append(row["index"])
            result.minutes += row["minutes"]
            have = result.minutes if source.unit == "minutes" else float(len(kept) + result.episodes)
        result.rounds.append((raw, kept))
        seed += scale.round_episodes
    return result


def convert(pipe: Pipeline, collected: Collected) -> list[Path]:
    """The kept episodes as converted datasets: one for human recordings, one per round for robot episodes (their
    base velocity from odometry, the velocity the robot measured; static ones phase-labelled by their outcomes)."""
    source = collected.source
    if source.kind == "human":
        folders = sorted(raw / f"episode_{i:06d}" for raw, kept in collected.rounds for i in kept)
        human_name = f"human_{source.task}_{collected.episodes}ep"
        return [pipe.convert_human(folders, retarget=source.retarget, task=source.task, name=human_name)]
    parts = []
    for raw, kept in collected.rounds:
        if kept:
            name = f"{raw.name.removeprefix('raw_robot_')}_k{len(kept)}"
            parts.append(
                pipe.convert_robot(
                    raw,
                    kept,
                    static_phase_from_outcomes=source.kind == "static",
                    base_velocity="odometry",
                    task=source.task,
                    name=name,
                )
            )
    return parts
