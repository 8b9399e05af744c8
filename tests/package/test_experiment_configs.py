"""``lerobot-emma-experiment``'s protocols, budgets and statistics, without running a stage."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import draccus
import pytest

from lerobot_emma.datasets.outcomes import OUTCOMES_FILE
from lerobot_emma.experiments import collect as collect_module
from lerobot_emma.experiments.collect import collect
from lerobot_emma.experiments.configs import (
    MOBILE_ALOHA_FLAGS,
    RECIPES,
    SCALES,
    Comparison,
    ExperimentConfig,
    H3Config,
    Source,
    Variant,
)
from lerobot_emma.experiments.report import comparison_summary, plot_scaling
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.scripts import experiment

PROTOCOLS = (
    "h1_handover",
    "h1_table_service",
    "h1_grocery",
    "h2_ablations",
    "h3_scaling",
    "unseen_scene",
    "push_chair",
)


def test_every_protocol_of_the_paper_is_registered_with_consistent_variants() -> None:
    assert set(ExperimentConfig.get_known_choices()) == set(PROTOCOLS)
    for name in PROTOCOLS:
        config = ExperimentConfig.get_choice_class(name)()
        variants = config.variants()
        names = [v.name for v in variants]
        assert len(set(names)) == len(names), name
        for v in variants:
            if v.checkpoint_of is not None:  # an inference ablation reuses a variant trained before it
                assert v.checkpoint_of in names[: names.index(v.name)]
        for c in config.comparisons():
            assert {c.a, c.b} <= set(names), name


def test_h1_pairs_emma_and_mobile_aloha_on_the_same_static_demonstrations_and_minutes() -> None:
    config = ExperimentConfig.get_choice_class("h1_handover")(minutes=30.0)
    emma, baseline = config.variants()
    static = Source("static", 50, "handover_wine")
    assert set(emma.sources) == {Source("human", 30.0, "handover_wine"), static}
    assert set(baseline.sources) == {static, Source("mobile", 30.0, "handover_wine")}
    assert RECIPES[baseline.recipe] == MOBILE_ALOHA_FLAGS and RECIPES[emma.recipe] == ()
    [comparison] = config.comparisons()
    assert (comparison.paper_a, comparison.paper_b) == (0.82, 0.52)


def test_h3_points_and_the_scales_factor() -> None:
    variants = H3Config().variants()
    assert [v.name for v in variants[::2]] == ["emma_15min", "emma_30min", "emma_45min", "emma_60min"]
    human = [s for v in variants[::2] for s in v.sources if s.kind == "human"]
    assert [SCALES["cpu"].budget(s) for s in human] == [3.75, 7.5, 11.25, 15.0]  # one stated factor for all four
    assert SCALES["cpu"].budget(Source("static", 50, "handover_wine")) == 50
    assert SCALES["tiny"].budget(Source("static", 50, "handover_wine")) == 1  # rounded up


def test_unseen_scene_tests_both_in_the_new_scene_without_robot_data_from_it() -> None:
    config = ExperimentConfig.get_choice_class("unseen_scene")()
    for v in config.variants():
        assert v.eval_task == "handover_wine_scene_gen"
        assert all(s.task == "handover_wine" for s in v.sources if s.kind != "human")
    emma = config.variants()[0]
    assert Source("human", 30.0, "handover_wine_scene_gen") in emma.sources


def test_bad_sources_and_variants_are_errors() -> None:
    with pytest.raises(ValueError, match="kind must be one of"):
        Source("teleop", 10, "handover_wine")
    with pytest.raises(ValueError, match="retarget=False applies to human recordings only"):
        Source("mobile", 10, "handover_wine", retarget=False)
    with pytest.raises(ValueError, match="either sources to train on or checkpoint_of"):
        Variant("x")
    with pytest.raises(ValueError, match="recipe must be one of"):
        Variant("x", (Source("human", 1, "handover_wine"),), recipe="act")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scale=huge"], "--scale must be one of paper, cpu, tiny, got 'huge'"),
        (["--validation_trials=11"], "at most 10 validation seeds"),
        (["--steps=10"], "a multiple of the scale's 3 checkpoints"),
        (["--experiment.type=h3_scaling", "--experiment.points=[15,-1]"], "the amount must be > 0, got -1.0"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv, message) -> None:
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-experiment", f"--out={tmp_path / 'out'}", *argv])
    with pytest.raises(SystemExit, match=message):
        experiment.cli()
    assert not (tmp_path / "out").exists()


class FakePipeline:
    """Writes what the recorders would (episode index, outcomes) with known durations and successes."""

    def __init__(self, work: Path, seconds: dict[int, float], failed: set[int] = frozenset()):
        self.work, self.seconds, self.failed, self.rounds = work, seconds, failed, []

    def record_human(self, seed: int, episodes: int, name: str, task: str) -> Path:
        folder = self.work / f"raw_{name}"
        folder.mkdir(parents=True, exist_ok=True)
        rows = [{"episode": i, "seed": seed + i, "duration_s": self.seconds[seed + i]} for i in range(episodes)]
        (folder / "episodes.json").write_text(json.dumps({"task": task, "episodes": rows}))
        self.rounds.append(seed)
        return folder

    def record_sim(self, mode: str, n: int, episode_s: float, *, seed: int, name: str, noise: float, task: str) -> Path:
        root = self.work / f"raw_robot_{name}"
        (root / "meta").mkdir(parents=True, exist_ok=True)
        rows = [
            {
                "episode_index": i,
                "seed": seed + i,
                "success": seed + i not in self.failed,
                "frames": int(self.seconds[seed + i] * 30),
                "failure": "dropped" if seed + i in self.failed else None,
            }
            for i in range(n)
        ]
        (root / OUTCOMES_FILE).write_text(json.dumps(rows))
        self.rounds.append(seed)
        return root


def test_collect_records_rounds_until_the_minutes_are_met_and_keeps_the_shortest_prefix(tmp_path: Path) -> None:
    scale = SCALES["cpu"]  # rounds of 10 episodes, minutes x 0.25
    seconds = {seed: 30.0 for seed in range(0, 40)}  # half a minute each
    pipe = FakePipeline(tmp_path, seconds)
    got = collect(pipe, scale, Source("human", 28.0, "handover_wine"))  # 7 minutes: 14 recordings
    assert pipe.rounds == [0, 10] and got.episodes == 14 and got.minutes == pytest.approx(7.0)
    assert got.rounds[0][1] == list(range(10)) and got.rounds[1][1] == [0, 1, 2, 3]
    assert got.label == "human_handover_wine_14ep"


def test_collect_counts_kept_robot_episodes_only(tmp_path: Path) -> None:
    scale = SCALES["cpu"]
    seconds = {seed: 6.0 for seed in range(1000, 1040)}
    pipe = FakePipeline(tmp_path, seconds, failed={1001, 1004, 1012})
    got = collect(pipe, scale, Source("static", 12, "handover_wine"))
    assert got.episodes == 12 and got.recorded == 15  # three the expert did not complete, on seeds 1000..1014
    assert got.not_kept == {1001: "dropped", 1004: "dropped", 1012: "dropped"}
    assert got.rounds[1][1] == [0, 1, 3, 4]
    # mobile: minutes of kept episodes, seeds from 3000
    pipe = FakePipeline(tmp_path, {seed: 30.0 for seed in range(3000, 3020)}, failed={3000})
    got = collect(pipe, scale, Source("mobile", 4.0, "handover_wine"))  # 1 minute: 2 kept episodes
    assert got.episodes == 2 and got.rounds[0][1] == [1, 2] and got.minutes == pytest.approx(1.0)


def test_collect_stops_at_the_next_kinds_seeds_and_when_the_expert_keeps_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scale = SCALES["cpu"]
    monkeypatch.setitem(collect_module.SEED_LIMIT, "human", 20)
    pipe = FakePipeline(tmp_path, {seed: 30.0 for seed in range(0, 40)})
    with pytest.raises(SystemExit, match="human demonstrations of handover_wine need seeds past 20"):
        collect(pipe, scale, Source("human", 60.0, "handover_wine"))
    pipe = FakePipeline(tmp_path, {seed: 6.0 for seed in range(1000, 1010)}, failed=set(range(1000, 1010)))
    with pytest.raises(SystemExit, match="the expert completed none of the 10 episodes"):
        collect(pipe, scale, Source("static", 5, "handover_wine"))


def test_comparison_statistics_on_the_papers_h1_numbers() -> None:
    """41/50 against 26/50 (the paper's 82% vs 52%): the z-test the paper uses gives p = 0.0014 (z = 3.19)."""
    pairs = [(True, True)] * 24 + [(True, False)] * 17 + [(False, True)] * 2 + [(False, False)] * 7
    variants = {
        name: {"test": [{"result": "success" if pair[i] else "timeout"} for pair in pairs]}
        for i, name in enumerate(("emma", "mobile_aloha"))
    }
    row = comparison_summary(Comparison("emma", "mobile_aloha", 0.82, 0.52), variants)
    assert (row["successes_a"], row["successes_b"], row["trials"]) == (41, 26, 50)
    assert row["z"] == pytest.approx(3.19, abs=0.005) and row["p_value"] == pytest.approx(0.0014, abs=1e-4)
    assert (row["mcnemar_only_a"], row["mcnemar_only_b"]) == (17, 2)
    assert row["mcnemar_p_value"] == pytest.approx(0.00073, abs=2e-5)  # 2 * P(X <= 2), X ~ Binomial(19, 1/2)
    assert 0.85 < row["power_at_paper_rates"] < 0.95


def _summary(recipe: str, budget: float, kept: float, rate: float) -> dict:
    data = [{"kind": "static"}, {"kind": "human" if recipe == "emma" else "mobile", "budget_minutes": budget,
                                 "minutes_kept": kept}]  # fmt: skip
    return {"recipe": recipe, "data": data, "stage_success": [{"rate": 1.0}, {"rate": rate}]}


def test_scaling_figure_only_where_a_recipe_has_several_budgets(tmp_path: Path) -> None:
    h3 = [_summary(r, m, m + 0.1, m / 100) for m in (15.0, 60.0) for r in ("emma", "mobile_aloha")]
    assert plot_scaling(h3, tmp_path / "scaling.png").stat().st_size > 1000
    h2 = [_summary("emma", 60.0, 60.2, 0.5), _summary("emma", 60.0, 60.2, 0.3)]  # w/o retargeting: same minutes
    assert plot_scaling(h2, tmp_path / "h2.png") is None and not (tmp_path / "h2.png").exists()


@pytest.mark.parametrize("scale", sorted(SCALES))
@pytest.mark.parametrize("recipe", sorted(RECIPES))
def test_every_recipe_is_a_valid_policy_config_at_every_scale(scale: str, recipe: str) -> None:
    """The flags lerobot-train gets (the scale's policy flags, then the recipe's) build an EmmaConfig."""
    flags = [*SCALES[scale].policy_args, *RECIPES[recipe], "--policy.device=cpu"]
    config = draccus.parse(EmmaConfig, args=[f"--{flag.removeprefix('--policy.')}" for flag in flags])
    assert config.use_phase_modulation == (recipe == "emma")
