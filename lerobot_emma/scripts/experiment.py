"""``lerobot-emma-experiment``: one of the paper's experiments (Sec. V) end to end, from data collection to its report.

Protocols (``--experiment.type``, :mod:`lerobot_emma.experiments.configs`): ``h1_handover``, ``h1_table_service``,
``h1_grocery``, ``h2_ablations``, ``h3_scaling``, ``unseen_scene``, ``push_chair``; every field of one is an option
(``--experiment.minutes=30``, ``--experiment.static_episodes=100``, ``--experiment.points='[15,60]'``). Scales
(``--scale``): ``paper`` (the paper's budgets and 50 test trials: a GPU's work), ``cpu`` (a quarter of every minutes
budget, the CPU preset: this 2-core machine), ``tiny`` (the tests'). Every stage is a stock command, echoed, and reused
when its output exists: an interrupted run resumes, and protocols run into the same ``--out`` share their common
stages. The report goes to ``<results_dir>/<experiment>_<scale>.md`` / ``.json`` / figures. Example::

    lerobot-emma-experiment --experiment.type=h1_handover --scale=cpu --out=outputs/experiments
"""

import shlex
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from lerobot.configs import parser

from lerobot_emma.experiments.configs import SCALES, ExperimentConfig, ExperimentScale, H1Config
from lerobot_emma.experiments.report import write_experiment_results
from lerobot_emma.experiments.run import run_experiment, seed_plan
from lerobot_emma.scripts import console_entry


@dataclass
class ExperimentCommandConfig:
    """Which protocol at which scale, where its stages and results go."""

    # The protocol and its data budgets: --experiment.type=h1_handover|h1_table_service|h1_grocery|h2_ablations|
    # h3_scaling|unseen_scene|push_chair, then its fields (--experiment.minutes=..., --experiment.static_episodes=...).
    experiment: ExperimentConfig = field(default_factory=H1Config)
    # paper | cpu | tiny: training and evaluation every variant shares, and the factor on the minutes budgets.
    scale: str = "cpu"
    # Override the scale's training steps.
    steps: int | None = None
    # Override the scale's test trials per variant (seeds from 9000).
    test_trials: int | None = None
    # Override the scale's validation trials per checkpoint (seeds from 5000, at most 10).
    validation_trials: int | None = None
    # Stage outputs (work_<scale>/): protocols run into the same folder share their common stages.
    out: Path = Path("outputs/experiments")
    # Where the report goes (<experiment>_<scale>.md, .json and <experiment>_<scale>/ with the figures).
    results_dir: Path = Path("outputs/experiments/results")
    # Torch device (default: cuda if available, else cpu).
    device: str | None = None

    def __post_init__(self) -> None:
        self.out, self.results_dir = Path(self.out), Path(self.results_dir)
        if self.scale not in SCALES:
            raise ValueError(f"--scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        s = self.resolved_scale()
        if min(s.steps, s.test_trials, s.validation_trials) < 1 or s.steps % s.checkpoints:
            raise ValueError(
                f"--steps, --test_trials and --validation_trials must be >= 1, --steps a multiple of the scale's "
                f"{s.checkpoints} checkpoints; got {s.steps}, {s.test_trials}, {s.validation_trials}"
            )
        seed_plan(s)  # disjoint seed lists, at most 10 validation seeds, or a clear error
        self.experiment.variants()  # a config whose variants cannot be built fails here, naming the value

    def resolved_scale(self) -> ExperimentScale:
        """``SCALES[scale]`` with the overrides applied."""
        overrides = {"steps": self.steps, "test_trials": self.test_trials, "validation_trials": self.validation_trials}
        return replace(SCALES[self.scale], **{k: v for k, v in overrides.items() if v is not None})


@parser.wrap()
def main(cfg: ExperimentCommandConfig) -> Path:
    """Run the protocol; returns the report's path."""
    device = cfg.device
    if device is None:
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    start = time.perf_counter()
    scale = cfg.resolved_scale()
    pipe, runs = run_experiment(cfg.experiment, cfg.scale, scale, cfg.out, device)
    print(f"[{pipe.step + 1}] report into {cfg.results_dir}", flush=True)
    command = shlex.join(["lerobot-emma-experiment", *sys.argv[1:]])
    name = f"{cfg.experiment.type}_{cfg.scale}"
    report = write_experiment_results(
        cfg.experiment, name, cfg.scale, scale, runs, pipe.stage_timings(), seed_plan(scale), cfg.results_dir, command,
        device,
    )  # fmt: skip
    print(f"experiment finished in {time.perf_counter() - start:.0f} s: open {report.resolve()}")
    return report


cli = console_entry(main)

if __name__ == "__main__":
    cli()
