"""``make demo``: the whole EMMA pipeline end to end in simulation, ending in ``<out>/report.md``.

Stages (each prints the command it runs, so a user can rerun it by hand; finished stages are reused):
  1. simulated-person Aria recordings of ``handover_wine`` and static robot episodes recorded with
     ``lerobot-record --robot.type=emma_sim --teleop.type=emma_expert``;
  2. ``lerobot-emma-convert-human``, ``lerobot-emma-convert-robot``, merged by ``lerobot-edit-dataset``;
  3. ``lerobot-train --policy.type=emma`` on the merged dataset;
  4. ``lerobot-eval --env.type=emma --env.task=handover_wine``;
  5. the report: retargeting, phase labels, training loss per head, staged evaluation success with 95%
     Clopper-Pearson intervals, evaluation frames.

The paper's experiments (EMMA against Mobile ALOHA, the ablations, scaling, ...) at paper scale are
``lerobot-emma-experiment`` (:mod:`lerobot_emma.experiments`).

``--scale=learn`` is the protocol that makes EMMA learn the task on a 2-core CPU in at most 3 hours
(:mod:`lerobot_emma.learn_protocol`: fixed, disjoint seed lists): simulated-person recordings and static robot
demonstrations recorded by the fast sim recorder, only the successful ones converted, resized to the CPU preset's 64
px and merged; ``lerobot-train --policy.preset=cpu`` keeping several checkpoints; each checkpoint evaluated on the
validation seeds, the best (by validation only) once on the 50 test seeds; the same for a control trained on static +
mobile robot demonstrations (no human data). Its results go to ``--results_dir`` (``docs/results``:
``handover_wine_learn.md`` / ``.json`` / figures and the chosen checkpoint, :mod:`lerobot_emma.learn_report`).
An interrupted run resumes: finished stages are reused and ``lerobot-train`` resumes from its last checkpoint (a
larger ``--steps`` extends a finished training run the same way, its earlier checkpoints kept).
Example::

    lerobot-emma-demo --out=outputs/demo --scale=tiny --clean=true
"""

import json
import os
import shlex
import shutil
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from lerobot.configs import parser

from lerobot_emma import schema
from lerobot_emma.aria import AriaRecording
from lerobot_emma.datasets.ego import recording_phases
from lerobot_emma.datasets.outcomes import read_outcomes
from lerobot_emma.envs.tasks import make_task
from lerobot_emma.geometry import ground_project
from lerobot_emma.human_sim import GROUND_TRUTH, ground_truth_phases
from lerobot_emma.learn_protocol import (
    INFERENCE_CANDIDATES,
    TEST_SEEDS,
    SeedPlan,
    successful_episodes,
)
from lerobot_emma.learn_report import LearnRun, ego_pair, write_learn_results
from lerobot_emma.phase import mean_over_frames, plot_phases
from lerobot_emma.pipeline import (
    BIN,
    VARIED_PERSON_ARGS,
    Pipeline,
    Scale,
    dataset_minutes,
    learn_variant,
)
from lerobot_emma.policies.emma.configuration_emma import PRESETS
from lerobot_emma.report import (
    load_json,
    parse_train_log,
    plot_losses,
    plot_stage_success,
    stage_success_table,
    stages_reached,
    video_frames,
)
from lerobot_emma.retarget import plot_retargeting, retarget_navigation
from lerobot_emma.scripts import console_entry

REAL_SAMPLE = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "aria_mps_sample"
TASK = "handover_wine"


_SMALL_POLICY = ("--policy.dim_model=128", "--policy.n_layers=2", "--policy.dim_feedforward=256")
SCALES = {
    "tiny": Scale(1, 1, 0, 8.0, 30.0, 2, 2, 1, 30, (*_SMALL_POLICY, "--policy.image_size=64"), ("emma",)),
    "default": Scale(3, 2, 0, 20.0, 40.0, 300, 8, 2, 450, _SMALL_POLICY, ("emma",)),
    # eval_episodes: the test seeds; "control": trained on static + mobile robot data, no human data.
    # Cameras at the CPU preset's 64 px from the start: rendering three 224-px cameras was the recorder's and the
    # evaluation's largest cost, and the policy resizes to 64 px anyway. Robot episodes end 0.5 s after the task is
    # done: the expert's retreat to its ready pose after a handover (a quarter of a static episode) looks like an
    # episode's start to the policy, with the opposite motion to follow, and fixed-length idle tails taught standing.
    # 100 static episodes: with 50, EMMA's closed-loop reach stopped centimetres short even on its own training
    # scenes. LeRobot's sampler draws frames uniformly, so 100 static episodes once make EMMA's batches about half
    # robot, half human (the joints head learns from robot samples only). Lossless video: at 64 px, lossy 4:2:0
    # encoding made every training image differ visibly from the live camera's. DART noise on the static
    # demonstrations: closed loop, EMMA left its demonstrations within 10 steps and, a little off them, re-planned
    # back to an earlier pose and hovered; demonstrations that start off the path and return to it show what to do
    # there. 0.015 rad (about 1 cm at the gripper): at 0.02 the expert collided in 10 of 24 episodes; 130 recorded
    # keep about as many as 100 clean ones did. The simulated person varies where it stands at the table and how far
    # it backs away (HumanDemoConfig.stance_jitter_m): with one path near the table for every seed (runs 1-25), the
    # phase head told the pick from the walk by where the table sat in view, and the robot, a few centimetres and
    # degrees off that path after its pick, read "pick" and stood still (P(nav) 0.98 -> 0.29 after a 0.09-rad turn).
    "learn": Scale(
        *(40, 130, 50, 20.0, 40.0, 6000, 32, TEST_SEEDS, 1200, ("--policy.preset=cpu",), ("emma", "control")),
        *(3, 5, 2, 64, 5, 0.5, True, 0.015, 1),
        human_sim_args=VARIED_PERSON_ARGS,
    ),
}
LEARN = "learn"
RESULT_NAME = f"{TASK}_learn"  # docs/results/<RESULT_NAME>.md / .json / <RESULT_NAME>/


# -- figures from the human data -------------------------------------------------------------------------
def human_figures(recording_dir: Path, out: Path) -> dict:
    """Retargeting (Fig. 3 style) and phase labels vs the simulated person's ground truth for one recording."""
    fps = float(schema.FPS)
    times, T_world_camera, diag = recording_phases(recording_dir, fps)
    ground = ground_project(T_world_camera)
    result = retarget_navigation(ground, 1.0 / fps)
    plot_retargeting(ground, result, 1.0 / fps, out / "retarget.png")
    seconds = (times - times[0]) / 1e6
    plot_phases(seconds, diag.labels, diag.v_head, diag.v_hand, out / "phases.png", candidates=diag.candidates)
    summary = {"retarget": result.stats, "frames": len(times)}
    if (recording_dir / GROUND_TRUTH).exists():
        truth = ground_truth_phases(recording_dir, times)
        summary["phase_mof_vs_ground_truth"] = mean_over_frames(diag.labels, truth)
    return summary


def stage_names() -> tuple[str, ...]:
    return make_task(TASK).stages


def write_report(
    out: Path,
    scale_name: str,
    human: dict,
    real: dict | None,
    loss_png: Path,
    evals: dict[str, Path],
    frames: Path | None,
    timings: dict[str, float],
) -> Path:
    """``report.md`` with every figure and the staged success table."""
    names = stage_names()
    tables = {}
    for variant, folder in evals.items():
        reached = stages_reached(load_json(folder / "eval_info.json"), len(names))
        tables[variant] = stage_success_table(reached, names)
    success_png = plot_stage_success(tables, out / "success.png")
    lines = [
        "# EMMA demo report",
        "",
        f"Scale `{scale_name}`. Everything below was produced by this run, in simulation.",
        "",
        "## Navigation retargeting (paper Eq. 1) of a simulated-person recording",
        "",
        "![retargeting](retarget.png)",
        "",
        f"Mean position error {100 * human['retarget']['mean_position_error_m']:.1f} cm, "
        f"rms yaw error {np.degrees(human['retarget']['rms_yaw_error_rad']):.1f} deg over {human['frames']} frames.",
        "",
    ]
    if real is not None:
        lines += [
            "The real Aria MPS sample (a person walking while looking around), retargeted the same way: "
            f"mean position error {100 * real['mean_position_error_m']:.1f} cm over {real['frames']} frames.",
            "",
            "![real sample](real_sample/retarget.png)",
            "",
        ]
    lines += [
        "## Phase identification (Alg. 1)",
        "",
        "![phases](phases.png)",
        "",
    ]
    if "phase_mof_vs_ground_truth" in human:
        lines += [f"MoF against the simulated person's scripted phases: {human['phase_mof_vs_ground_truth']:.3f}.", ""]
    lines += ["Converted human episode as LeRobot loads it (hand positions and phase drawn):", ""]
    lines += ["![human dataset](human_preview.png)", ""]
    lines += ["## Training loss per head", "", f"![loss]({loss_png.name})", "", "## Evaluation", ""]
    lines += [f"![success]({success_png.name})", ""]
    for variant, rows in tables.items():
        lines += [f"**{variant}**", "", "| stage | success | 95% CI |", "|---|---|---|"]
        lines += [
            f"| {r['stage']} | {r['successes']}/{r['trials']} | [{r['ci_low']:.2f}, {r['ci_high']:.2f}] |" for r in rows
        ]
        lines.append("")
    if frames is not None:
        lines += ["Evaluation frames (from lerobot-eval's video):", "", f"![frames]({frames.name})", ""]
    lines += ["## Stage timings", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    lines += [
        "",
        "A few hundred CPU training steps on a handful of episodes do not make a capable policy: the point of this "
        "scale is that every stage runs and is checked. `make demo SCALE=learn` trains EMMA until it can be measured; "
        "`lerobot-emma-experiment` runs the paper's experiments.",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def retarget_real_sample(pipe: Pipeline) -> dict | None:
    """Retargeting of the real Aria MPS sample (``../shared``) into ``<out>/real_sample``, when it is present."""
    if not REAL_SAMPLE.is_dir():
        return None
    recording = AriaRecording.from_folder(REAL_SAMPLE, require_rgb=False)
    folder = pipe.out / "real_sample"
    cmd = [str(BIN / "lerobot-emma-retarget"), f"--trajectory={recording.closed_loop_trajectory}"]
    cmd += [f"--calibration={recording.calibration}", f"--out={folder}"]
    pipe.run("retarget the real Aria MPS sample", cmd, folder / "retarget_summary.json")
    return load_json(folder / "retarget_summary.json")


def run_pipeline(out: Path, scale_name: str, scale: Scale, device: str) -> Path:
    """All stages for every variant of ``scale``; returns the report's path."""
    pipe = Pipeline(out, scale_name, scale, device)
    raw_human = pipe.record_human()
    raw_static = pipe.record_robot("static", scale.robot_episodes, scale.robot_episode_s, seed=0)
    human, static = pipe.convert_human(raw_human), pipe.convert_robot(raw_static)
    checkpoint = pipe.train("emma", pipe.merge("cotrain", [human, static]))
    evals = {"emma": pipe.evaluate("emma", checkpoint)}
    real = retarget_real_sample(pipe)
    print(f"[{pipe.step + 1}] report", flush=True)
    episode = sorted(p for p in raw_human.glob("episode_*") if p.is_dir())[0]
    human_summary = human_figures(episode, out)
    train_log = "\n".join(path.read_text() for path in pipe.train_log_paths("emma"))
    loss_png = plot_losses(parse_train_log(train_log), out / "loss.png")
    videos = sorted((evals["emma"] / "videos").rglob("*.mp4"))
    frames = video_frames(videos[0], out / "eval_frames.png") if videos else None
    timings = pipe.stage_timings()
    report = write_report(out, scale_name, human_summary, real, loss_png, evals, frames, timings)
    (out / "summary.json").write_text(json.dumps({"human": human_summary, "timings_s": timings}, indent=2))
    return report


def learn_seeds(scale: Scale) -> SeedPlan:
    """The learn protocol's seed lists for ``scale``'s counts (disjoint, or an error)."""
    return SeedPlan.for_counts(
        scale.human_episodes,
        scale.robot_episodes,
        scale.mobile_episodes,
        scale.validation_episodes,
        scale.eval_episodes,
        scale.held_out_episodes,
    )


def learn_held_out(pipe: Pipeline, seeds: SeedPlan, height: int) -> Path:
    """Held-out human recordings and static demonstrations (the expert's successful ones), merged and resized."""
    human = pipe.convert_human(
        pipe.record_human(seed=seeds.held_out_human.start, episodes=len(seeds.held_out_human), name="human_held_out")
    )
    raw = pipe.record_sim(
        "static",
        len(seeds.held_out_static),
        pipe.scale.robot_episode_s,
        seed=seeds.held_out_static.start,
        name="static_held_out",
    )
    kept = successful_episodes(read_outcomes(raw))
    if not kept:  # the expert completed none: the robot heads get no held-out figure
        return pipe.resize(human, height)
    return pipe.resize(
        pipe.merge("held_out", [human, pipe.convert_robot(raw, kept, static_phase_from_outcomes=True)]), height
    )


def run_learn(out: Path, scale: Scale, device: str, results_dir: Path, command: str) -> Path:
    """The learn protocol (:mod:`lerobot_emma.learn_protocol`) end to end; returns the result note's path."""
    seeds = learn_seeds(scale)
    pipe = Pipeline(out, LEARN, scale, device)
    raw_human = pipe.record_human(seed=seeds.human.start)
    durations = {"static": scale.robot_episode_s, "mobile": scale.mobile_episode_s}
    demonstrations = {"human": {"recorded": len(seeds.human), "kept": len(seeds.human), "not_kept": {}}}
    robot = {}
    noise = {"static": scale.static_joint_noise_rad, "mobile": 0.0}
    modes = ("static", "mobile") if "control" in scale.variants else ("static",)  # mobile: the control's data only
    for mode, first in ((m, getattr(seeds, m)) for m in modes):
        raw = pipe.record_sim(mode, len(first), durations[mode], seed=first.start, noise=noise[mode])
        outcomes = read_outcomes(raw)
        kept = successful_episodes(outcomes)
        if not kept:
            raise SystemExit(f"demo: the expert completed none of the {len(outcomes)} {mode} episodes in {raw}")
        demonstrations[mode] = {
            "recorded": len(outcomes),
            "kept": len(kept),
            "not_kept": {o["seed"]: o["failure"] for o in outcomes if not o["success"]},
        }
        # Static demonstrations carry phase labels: manipulation until their segment is done, navigation after (the
        # mobile task walks on from there). Without them (run 11) the phase head, trained on human data only, gave
        # P(nav) < 0.01 for the current step on every robot observation, before and after the pick.
        robot[mode] = pipe.convert_robot(raw, kept, static_phase_from_outcomes=True)
    human = pipe.convert_human(raw_human)
    for source, dataset in (("human", human), *robot.items()):
        demonstrations[source]["minutes"] = dataset_minutes(dataset)
    height = int(PRESETS["cpu"]["image_size"])
    # Each part resized once, then merged: the static demonstrations are in both configurations' data.
    small = {name: pipe.resize(part, height) for name, part in (("human", human), *robot.items())}
    repeat = scale.static_repeat
    cotrain = pipe.merge(
        f"cotrain_{height}" + (f"_static_x{repeat}" if repeat > 1 else ""),
        [small["human"], *[small["static"]] * repeat],
    )
    held_out = learn_held_out(pipe, seeds, height)
    n = {k: d["kept"] for k, d in demonstrations.items()}
    static_minutes = repeat * demonstrations["static"]["minutes"]
    robot_share = static_minutes / (static_minutes + demonstrations["human"]["minutes"])
    repeated = f" (the static ones {repeat} times: {robot_share:.0%} of the frames robot)" if repeat > 1 else ""
    # The control is Mobile ALOHA-like: no phase switching (paper Sec. V). Its phase labels come from Alg. 1 on the
    # expert's mobile episodes, where the arms ride along with the base: only 12% of its frames were labelled
    # navigation, so with switching on its base held still after every pick (run 7: 24 picks, 24 timeouts).
    data = {
        "emma": (cotrain, f"{n['human']} human + {n['static']} static robot demos{repeated}", ()),
    }
    if "control" in scale.variants:
        control = pipe.merge(f"control_{height}", [small["static"], small["mobile"]])
        data["control"] = (
            control,
            f"{n['static']} static + {n['mobile']} mobile robot demos",
            ("--policy.use_phase_modulation=false",),
        )
    # The variants train and evaluate concurrently, one core each: on 2 cores that is twice the throughput of
    # running them one after the other with 2 threads each (OpenMP threads contending for the cores).
    concurrent = min(len(scale.variants), os.cpu_count() or 1)
    if concurrent > 1:
        pipe.threads, pipe.echo = max(1, (os.cpu_count() or 1) // concurrent), False
    with ThreadPoolExecutor(max_workers=concurrent) as pool:
        variants = list(
            pool.map(
                lambda name: learn_variant(pipe, name, *data[name], seeds, INFERENCE_CANDIDATES[name]),
                scale.variants,
            )
        )
    pipe.threads, pipe.echo = None, True
    for variant in variants:
        variant.open_loop = pipe.open_loop(variant.name, variant.checkpoint, held_out)
    print(f"[{pipe.step + 1}] result files into {results_dir}", flush=True)
    (results_dir / RESULT_NAME).mkdir(parents=True, exist_ok=True)
    ego_png = results_dir / RESULT_NAME / "ego_pair.png"
    crop = float(PRESETS["cpu"]["transfer_ego_crop"])
    ego = ego_pair(human, f"local/emma_{human.name}", TASK, seeds.test.start, scale.image_size, ego_png, crop)
    run = LearnRun(
        command=command,
        device=device,
        task=TASK,
        stage_names=stage_names(),
        eval_episode_length=scale.eval_episode_length,
        task_time_limit_s=make_task(TASK).episode_seconds,
        fps=schema.FPS,
        scale=asdict(scale),
        seeds=seeds,
        demonstrations=demonstrations,
        variants=variants,
        timings=pipe.stage_timings(),
        concurrent_variants=concurrent > 1,
        ego=ego,
    )
    return write_learn_results(run, results_dir, RESULT_NAME)


@dataclass
class DemoConfig:
    """The EMMA pipeline end to end in simulation: which scale, where, and per-scale overrides."""

    # Output folder: the report, its figures and work_<scale>/ with every stage's output.
    out: Path = Path("outputs/demo")
    # How much data, training and evaluation: tiny, default or learn (EMMA learns the task on a 2-core CPU in <= 3 h;
    # results into --results_dir). The paper's experiments: lerobot-emma-experiment.
    scale: str = "default"
    # Override the evaluation episodes per variant (learn: the test seeds, from 9000).
    trials: int | None = None
    # Override the training steps (more than a finished run's: it resumes from its last checkpoint).
    steps: int | None = None
    # Override the training batch size.
    batch_size: int | None = None
    # Override every demonstration count (human, static and mobile robot episodes).
    episodes: int | None = None
    # Override the simulated-person recordings (after --episodes; learn: seeds from 0, below the held-out 500).
    human_episodes: int | None = None
    # Override the static robot episodes (after --episodes).
    static_episodes: int | None = None
    # Override the control steps per evaluation trial.
    eval_episode_length: int | None = None
    # Override the robot recording length (seconds; static and mobile).
    episode_seconds: float | None = None
    # Override the mobile robot recording length (seconds; after --episode_seconds).
    mobile_episode_seconds: float | None = None
    # learn: override the validation seeds per checkpoint (from 5000, at most 10).
    validation_trials: int | None = None
    # learn: override the checkpoints saved per training run (each evaluated on the validation seeds).
    checkpoints: int | None = None
    # learn: override the held-out human and static demonstrations (open-loop chunk errors; from 500 and 2000).
    held_out_episodes: int | None = None
    # Override how long after its task is done the sim recorder ends a robot episode (seconds; learn: 0.5).
    stop_after_done_s: float | None = None
    # Override the camera resolution of the recordings, converted datasets and evaluation env (default 224).
    image_size: int | None = None
    # Override the processes of the sim recorder, the converters and the resize tool (learn: 2).
    workers: int | None = None
    # learn: merge the static demonstrations this many times into EMMA's co-training data (robot share of a batch).
    static_repeat: int | None = None
    # Override the --policy.* flags every training run of the scale gets (learn: '[--policy.preset=cpu]'; give the
    # whole list, e.g. '[--policy.preset=cpu,--policy.n_action_steps=5]').
    policy_args: list[str] | None = None
    # learn: train and evaluate only these of its configurations ('[emma]' records no mobile robot demonstrations:
    # they are the control's data).
    variants: list[str] | None = None
    # learn: where the result files go (<task>_learn.md, .json and <task>_learn/ with figures and the checkpoint).
    results_dir: Path = Path("docs/results")
    # Torch device (default: cuda if available, else cpu).
    device: str | None = None
    # Delete --out first instead of reusing finished stages.
    clean: bool = False

    def __post_init__(self) -> None:
        self.out, self.results_dir = Path(self.out), Path(self.results_dir)
        if self.scale not in SCALES:
            raise ValueError(f"--scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        unknown = sorted(set(self.variants or ()) - set(SCALES[self.scale].variants))
        if unknown or self.variants == []:
            raise ValueError(
                f"--variants must be a non-empty subset of {list(SCALES[self.scale].variants)} for --scale="
                f"{self.scale}, got {self.variants}"
            )
        s = self.resolved_scale()
        if (
            min(
                s.eval_episodes,
                s.steps,
                s.batch_size,
                s.human_episodes,
                s.robot_episodes,
                s.eval_episode_length,
                s.workers,
                s.static_repeat,
            )
            < 1
        ):
            raise ValueError(
                "--trials, --steps, --batch_size, --episodes, --eval_episode_length, --workers and --static_repeat "
                "must be >= 1"
            )
        if self.policy_args is not None and not all(a.startswith("--policy.") for a in self.policy_args):
            raise ValueError(f"--policy_args takes --policy.* flags of lerobot-train only, got {self.policy_args}")
        if self.stop_after_done_s is not None and self.stop_after_done_s < 0:
            raise ValueError(f"--stop_after_done_s must be >= 0, got {self.stop_after_done_s}")
        if self.scale == LEARN:
            if min(s.checkpoints, s.validation_episodes, s.mobile_episodes, s.held_out_episodes) < 1 or (
                s.steps % s.checkpoints
            ):
                raise ValueError(
                    "--checkpoints, --validation_trials, --episodes, --held_out_episodes >= 1; --steps a multiple of "
                    "--checkpoints"
                )
            learn_seeds(s)  # disjoint seed lists, or a clear error

    def resolved_scale(self) -> Scale:
        """``SCALES[scale]`` with the overrides applied."""
        scale = SCALES[self.scale]
        if self.episodes is not None:
            n = self.episodes
            scale = replace(
                scale, human_episodes=n, robot_episodes=n, mobile_episodes=n if scale.mobile_episodes else 0
            )
        if self.episode_seconds is not None:
            scale = replace(scale, robot_episode_s=self.episode_seconds, mobile_episode_s=self.episode_seconds)
        overrides = {  # Scale field -> the option that overrides it (after --episodes and --episode_seconds)
            "eval_episodes": self.trials,
            "steps": self.steps,
            "batch_size": self.batch_size,
            "human_episodes": self.human_episodes,
            "robot_episodes": self.static_episodes,
            "mobile_episode_s": self.mobile_episode_seconds,
            "eval_episode_length": self.eval_episode_length,
            "validation_episodes": self.validation_trials,
            "checkpoints": self.checkpoints,
            "held_out_episodes": self.held_out_episodes,
            "stop_after_done_s": self.stop_after_done_s,
            "workers": self.workers,
            "static_repeat": self.static_repeat,
            "image_size": self.image_size,
            "variants": None if self.variants is None else tuple(self.variants),
            "policy_args": None if self.policy_args is None else tuple(self.policy_args),
        }
        return replace(scale, **{field: value for field, value in overrides.items() if value is not None})


@parser.wrap()
def main(cfg: DemoConfig) -> Path:
    """Run the demo; returns the report's path (learn: the result note's)."""
    device = cfg.device
    if device is None:
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    if cfg.clean and cfg.out.exists():
        if cfg.out.is_symlink() or not cfg.out.is_dir() or not next(cfg.out.glob("work_*"), None):
            raise SystemExit(
                f"error: --clean: {cfg.out} is not a demo output folder (no work_<scale>/ in it): not deleted"
            )
        shutil.rmtree(cfg.out)
    start = time.perf_counter()
    if cfg.scale == LEARN:
        command = shlex.join(["lerobot-emma-demo", *sys.argv[1:]])
        report = run_learn(cfg.out, cfg.resolved_scale(), device, cfg.results_dir, command)
    else:
        report = run_pipeline(cfg.out, cfg.scale, cfg.resolved_scale(), device)
    print(f"demo finished in {time.perf_counter() - start:.0f} s: open {report.resolve()}")
    return report


cli = console_entry(main)

if __name__ == "__main__":
    cli()
