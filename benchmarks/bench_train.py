"""Benchmark: the research loop through LeRobot's own CLIs: ``lerobot-train`` samples/s and ``lerobot-eval`` steps/s.

Data: a small co-training dataset built once with the package's library entry points and cached under
``--train-data`` (default ``outputs/bench/train_data``; rebuilt when missing, when its recipe changed, or with
``--train-rebuild``): 2 simulated-person ``handover_wine`` recordings (``record_human.main``) and 2 static
20-s robot episodes of the ``emma_expert`` (the sim recorder, ``record_sim``), converted at 30 fps
(``convert_human.main`` / ``convert_robot.main``), merged with LeRobot's ``aggregate_datasets`` (the 224-px video
dataset everyone trains on today) and resized to 64 px (``resize_dataset``: PNG frames in the parquet files).

Training: ``lerobot-train`` as a subprocess (``--policy.device=cpu --num_workers=0 --batch_size=32``, one log line
every ``min(10, steps // 4)`` steps), twice in the same run:

- (a) today's path: the 224-px video dataset with the knobs the issue measured (``--policy.image_size=64
  --policy.backbone_stages=2 --policy.dim_model=128 --policy.n_layers=2``, ResNet-18 stem, fp32);
- (b) ``--policy.preset=cpu`` on the 64-px image dataset.

From lerobot-train's log lines (``updt_s:... data_s:...``, each the mean over its logging interval) the first
interval is dropped (warm-up: allocator, autocast caches, first decodes); samples/s = batch / (mean updt_s +
mean data_s) over the others. ``data_s`` is lerobot-train's own data time (the DataLoader fetch in the main
process and the preprocessor), ``updt_s`` forward + backward + optimizer step.

Evaluation: ``lerobot-eval --env.type=emma --env.task=handover_wine`` on the checkpoints just trained, bench seeds
from 90000: (a) with ``--policy.n_action_steps=3`` (today) at ``--eval.batch_size=1``, (b) with its saved
``n_action_steps`` (10) at each ``--train-eval-batch-sizes`` (batch > 1: LeRobot's default asynchronous envs,
one process each; ``--train-eval-sync``: one process, ``--eval.use_async_envs=false``), (c) as (b) with the cameras
rendered at 64 px (``--env.image_size=64``, the learn protocol's evaluation). Control steps are
counted exactly from the videos lerobot-eval writes (one per episode, decoded with PyAV): a video holds the
reset frame and the frames after all but the episode's last step, so its frame count is the number of steps the
episode ran. Steps that batched envs run after their own episode ended (while waiting for the batch) are not
counted. steps/s = counted steps / ``eval_s`` of ``eval_info.json``
(lerobot-eval's own timer: rollouts and video writing, not start-up).

Targets from the issue: >= 100 training samples/s (batch >= 32, 2 cores) and >= 30 closed-loop control steps/s.
Threads: each lerobot-train / lerobot-eval process gets ``OMP_NUM_THREADS=--train-threads``, default 1. On the
shared 2-core dev machine torch's default of one OpenMP thread per core spins against the other jobs: measured
there (load 4-10) the preset's update took 5-17 s per step with 2 threads against 0.5-1.4 s with 1 (2 threads
with ``OMP_WAIT_POLICY=PASSIVE``: 1.5-2 s). On an idle machine try ``--train-threads 2``. The load average is
printed with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NAME = "train"
TARGET_SAMPLES = 100.0
TARGET_STEPS = 30.0
TASK = "handover_wine"
TASK_TEXT = "Pick up the wine glass and hand it to the person"
DATA_SEED = 80_000  # demonstrations of the bench (disjoint from the evaluation seeds)
EVAL_SEED = 90_000
BASELINE_POLICY = (
    "--policy.image_size=64",
    "--policy.backbone_stages=2",
    "--policy.dim_model=128",
    "--policy.n_layers=2",
)
PRESET_POLICY = ("--policy.preset=cpu",)
COLUMNS = ("case", "setup", "throughput", "vs today", "data s/step", "update s/step", "counted", "timed s")
LOG_LINE = re.compile(r"\bstep:(?P<step>\S+) .*\bupdt_s:(?P<updt>[\d.]+) data_s:(?P<data>[\d.]+)")


@dataclass(frozen=True)
class Recipe:
    """What the cached dataset is made of; a cache built from another recipe is rebuilt."""

    human_episodes: int = 2
    robot_episodes: int = 2
    robot_episode_s: float = 20.0
    seed: int = DATA_SEED
    fps: int = 30
    height: int = 64


@dataclass(frozen=True)
class TrainData:
    """The merged co-training dataset (224-px videos) and its copy at the training resolution."""

    video: Path
    resized: Path
    frames: int
    episodes: int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--train-steps", type=int, default=40, help="lerobot-train steps per run (>= 4)")
    parser.add_argument("--train-batch-size", type=int, default=32, help="lerobot-train --batch_size")
    parser.add_argument("--train-rebuild", action="store_true", help="rebuild the cached co-training dataset")
    parser.add_argument("--train-data", type=Path, default=REPO / "outputs" / "bench" / "train_data")
    parser.add_argument("--train-threads", type=int, default=1, help="OMP_NUM_THREADS of lerobot-train/-eval")
    parser.add_argument("--train-eval-episodes", type=int, default=2, help="lerobot-eval --eval.n_episodes (<= 10)")
    parser.add_argument("--train-eval-length", type=int, default=300, help="lerobot-eval --env.episode_length")
    parser.add_argument(
        "--train-eval-batch-sizes", type=int, nargs="+", default=[1, 2], help="--eval.batch_size of the preset rows"
    )
    parser.add_argument(
        "--train-eval-sync", action="store_true", help="batched preset rows with --eval.use_async_envs=false"
    )
    parser.add_argument("--train-no-eval", action="store_true", help="skip the lerobot-eval rows")


# -- the dataset ----------------------------------------------------------------------------------------------
def build_data(folder: Path, recipe: Recipe, quiet: bool) -> TrainData:
    """Record, convert, merge and resize the co-training dataset into ``folder`` (replaced)."""
    from lerobot.configs.dataset import DatasetRecordConfig
    from lerobot.datasets.aggregate import aggregate_datasets

    from lerobot_emma.datasets.human import HumanConvertConfig
    from lerobot_emma.datasets.resize import resize_dataset
    from lerobot_emma.datasets.robot import RobotConvertConfig
    from lerobot_emma.datasets.writer import quiet_lerobot_logs
    from lerobot_emma.human_sim import HumanDemoConfig
    from lerobot_emma.recording.sim_recorder import SimRecordConfig, record_sim
    from lerobot_emma.robots.emma_sim import EmmaSimConfig
    from lerobot_emma.scripts import convert_human, convert_robot, record_human
    from lerobot_emma.teleoperators.emma_expert import EmmaExpertConfig

    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    start = time.perf_counter()
    raw_human, raw_robot = folder / "raw_human", folder / "raw_robot_static"
    human, robot = folder / "human", folder / "robot_static"
    merged, resized = folder / "cotrain", folder / f"cotrain_{recipe.height}"
    record_human.main(
        record_human.RecordHumanConfig(
            out=raw_human,
            task=TASK,
            episodes=recipe.human_episodes,
            seed=recipe.seed,
            sim=HumanDemoConfig(fps=recipe.fps),
        )
    )
    with quiet_lerobot_logs():
        record_sim(
            SimRecordConfig(
                robot=EmmaSimConfig(task=TASK, static=True, seed=recipe.seed, episode_time_s=recipe.robot_episode_s),
                teleop=EmmaExpertConfig(mode="static"),
                dataset=DatasetRecordConfig(
                    repo_id="local/bench_raw_robot_static",
                    root=str(raw_robot),
                    single_task=TASK_TEXT,
                    fps=recipe.fps,
                    episode_time_s=recipe.robot_episode_s,
                    reset_time_s=0,
                    num_episodes=recipe.robot_episodes,
                    push_to_hub=False,
                    streaming_encoding=True,
                    no_stamp=True,
                ),
                num_workers=min(2, recipe.robot_episodes),
            )
        )
    convert_human.main(
        convert_human.ConvertHumanConfig(
            recordings=[str(raw_human / "episode_*")],
            output=human,
            repo_id="local/bench_human",
            convert=HumanConvertConfig(fps=recipe.fps, task=TASK_TEXT),
            quiet=quiet,
        )
    )
    convert_robot.main(
        convert_robot.ConvertRobotConfig(
            lerobot_root=raw_robot,
            lerobot_repo_id="local/bench_raw_robot_static",
            output=robot,
            repo_id="local/bench_robot_static",
            convert=RobotConvertConfig(fps=recipe.fps, task=TASK_TEXT),
            quiet=quiet,
        )
    )
    with quiet_lerobot_logs():
        aggregate_datasets(
            ["local/bench_human", "local/bench_robot_static"],
            "local/bench_cotrain",
            roots=[human, robot],
            aggr_root=merged,
        )
        summary = resize_dataset(merged, "local/bench_cotrain", resized, f"local/bench_{resized.name}", recipe.height)
    for raw in (raw_human, raw_robot, human, robot):  # only the two training datasets are kept
        shutil.rmtree(raw)
    manifest = {"recipe": asdict(recipe), "frames": summary["frames"], "episodes": summary["episodes"]}
    manifest["build_s"] = round(time.perf_counter() - start, 1)
    (folder / "build.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return TrainData(merged, resized, summary["frames"], summary["episodes"])


def train_data(folder: Path, rebuild: bool, quiet: bool) -> tuple[TrainData, str]:
    """The cached dataset in ``folder``, built first when missing, stale or ``rebuild``; and how it was obtained."""
    recipe = Recipe()
    manifest_file = folder / "build.json"
    if not rebuild and manifest_file.exists():
        manifest = json.loads(manifest_file.read_text())
        resized = folder / f"cotrain_{recipe.height}"
        if manifest["recipe"] == asdict(recipe) and (folder / "cotrain").is_dir() and resized.is_dir():
            data = TrainData(folder / "cotrain", resized, manifest["frames"], manifest["episodes"])
            return data, f"cached in {folder} (built in {manifest['build_s']:.0f} s)"
    print(f"[bench train] building the co-training dataset in {folder} ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    data = build_data(folder, recipe, quiet)
    return data, f"built in {time.perf_counter() - start:.0f} s into {folder}"


# -- lerobot-train / lerobot-eval -----------------------------------------------------------------------------
def run_cli(cmd: list[str], log: Path, threads: int) -> str:
    """Run one LeRobot CLI (offline, ``threads`` OpenMP threads), its output saved to ``log``; returns the output."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    env |= {"OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    log.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log.write_text(f"$ {' '.join(cmd)}\n{proc.stdout}")
    if proc.returncode != 0:
        tail = "\n".join(proc.stdout.splitlines()[-25:])
        raise RuntimeError(f"{Path(cmd[0]).name} failed (exit {proc.returncode}), log {log}:\n{tail}")
    return proc.stdout


def log_freq(steps: int) -> int:
    """lerobot-train's --log_freq: 10, or a quarter of a short run (so that intervals remain after warm-up)."""
    return max(1, min(10, steps // 4))


def step_times(output: str, steps: int) -> tuple[float, float]:
    """Mean (data_s, updt_s) per step over lerobot-train's logged intervals, the first (warm-up) one dropped."""
    intervals = [(float(m["data"]), float(m["updt"])) for m in LOG_LINE.finditer(output)]
    expected = steps // log_freq(steps)
    if len(intervals) != expected:
        raise RuntimeError(f"lerobot-train logged {len(intervals)} intervals (updt_s/data_s), expected {expected}")
    kept = intervals[1:]
    return statistics.fmean(d for d, _ in kept), statistics.fmean(u for _, u in kept)


def train(name: str, dataset: Path, policy_args: tuple[str, ...], args: argparse.Namespace) -> dict:
    """One lerobot-train run; its per-step data and update seconds, samples/s and checkpoint."""
    out = args.train_data.parent / "train_runs" / name
    shutil.rmtree(out, ignore_errors=True)
    steps = args.train_steps
    cmd = [str(BIN / "lerobot-train"), "--policy.type=emma", *policy_args]
    cmd += ["--policy.device=cpu", "--policy.push_to_hub=false", f"--dataset.repo_id=local/bench_{dataset.name}"]
    cmd += [f"--dataset.root={dataset}", f"--output_dir={out}", "--num_workers=0", "--wandb.enable=false"]
    cmd += [f"--batch_size={args.train_batch_size}", f"--steps={steps}", f"--log_freq={log_freq(steps)}"]
    cmd += [f"--save_freq={steps}"]
    output = run_cli(cmd, out.parent / f"{name}.log", args.train_threads)
    data_s, updt_s = step_times(output, steps)
    timed = (steps - log_freq(steps)) * (data_s + updt_s)
    return {
        "data_s": data_s,
        "updt_s": updt_s,
        "rate": args.train_batch_size / (data_s + updt_s),
        "timed_s": timed,
        "checkpoint": out / "checkpoints" / "last" / "pretrained_model",
    }


def video_frames(path: Path) -> int:
    """Frames of a video, decoded (exact even where the container's frame count is missing)."""
    import av

    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def evaluate(name: str, checkpoint: Path, batch_size: int, extra: tuple[str, ...], args: argparse.Namespace) -> dict:
    """One lerobot-eval run; control steps counted from its videos, per episode, and its ``eval_s``."""
    out = args.train_data.parent / "train_runs" / f"eval_{name}"
    shutil.rmtree(out, ignore_errors=True)
    episodes, length = args.train_eval_episodes, args.train_eval_length
    cmd = [str(BIN / "lerobot-eval"), f"--policy.path={checkpoint}", "--policy.device=cpu", *extra]
    cmd += ["--env.type=emma", f"--env.task={TASK}", f"--env.episode_length={length}"]
    cmd += [f"--eval.n_episodes={episodes}", f"--eval.batch_size={batch_size}"]
    cmd += [f"--eval.use_async_envs={str(not args.train_eval_sync).lower()}"]
    cmd += [f"--seed={EVAL_SEED}", f"--output_dir={out}"]
    run_cli(cmd, out.parent / f"eval_{name}.log", args.train_threads)
    overall = json.loads((out / "eval_info.json").read_text())["overall"]
    videos = [Path(p) for p in overall["video_paths"]]
    if len(videos) != episodes:
        raise RuntimeError(f"{out}: {len(videos)} evaluation videos for {episodes} episodes")
    lengths = [video_frames(p) for p in videos]
    if not all(1 <= n <= length for n in lengths):
        raise RuntimeError(f"{out}: video frame counts {lengths} outside 1..{length} (--env.episode_length)")
    return {"lengths": lengths, "eval_s": overall["eval_s"], "rate": sum(lengths) / overall["eval_s"]}


def train_rows(data: TrainData, args: argparse.Namespace) -> tuple[list[dict], list[str], dict[str, dict]]:
    """Rows and verdict of the two lerobot-train runs, and their results (checkpoints for the eval rows)."""
    runs = {
        "today": train("today", data.video, BASELINE_POLICY, args),
        "preset": train("preset_cpu", data.resized, PRESET_POLICY, args),
    }
    today, preset = runs["today"]["rate"], runs["preset"]["rate"]
    setups = {
        "today": (
            "train (a) today",
            "224-px videos, " + " ".join(a.removeprefix("--policy.") for a in BASELINE_POLICY),
        ),
        "preset": ("train (b) preset cpu", f"{Recipe().height}-px images, preset=cpu"),
    }
    counted = (args.train_steps - log_freq(args.train_steps)) * args.train_batch_size
    rows = [
        {
            "case": setups[key][0],
            "setup": setups[key][1],
            "throughput": f"{r['rate']:.1f} samples/s",
            "vs today": f"{r['rate'] / today:.2f}x",
            "data s/step": f"{r['data_s']:.3f}",
            "update s/step": f"{r['updt_s']:.3f}",
            "counted": f"{counted} samples",
            "timed s": f"{r['timed_s']:.1f}",
        }
        for key, r in runs.items()
    ]
    verdict = "PASS" if preset >= TARGET_SAMPLES else "MISS"
    note = (
        f"{verdict}: lerobot-train --policy.preset=cpu at {preset:.1f} samples/s, batch {args.train_batch_size} "
        f"(target >= {TARGET_SAMPLES:.0f}); {preset / today:.2f}x today's path"
    )
    return rows, [note], runs


def eval_rows(runs: dict[str, dict], args: argparse.Namespace) -> tuple[list[dict], list[str]]:
    """Rows and verdicts of lerobot-eval on today's checkpoint and on the preset's at each batch size."""
    mode = "sync" if args.train_eval_sync else "async"
    cases = [
        ("eval (a) today", "n_action_steps 3, batch 1", "today_b1", runs["today"], 1, ("--policy.n_action_steps=3",))
    ]
    for b in args.train_eval_batch_sizes:
        envs = f", {mode} envs" if b > 1 else ""
        cases.append(
            (
                f"eval (b) preset cpu b{b}",
                f"n_action_steps 10, batch {b}{envs}",
                f"preset_cpu_b{b}",
                runs["preset"],
                b,
                (),
            )
        )
    for b in args.train_eval_batch_sizes:  # the learn protocol's evaluation: cameras rendered at the policy's 64 px
        envs = f", {mode} envs" if b > 1 else ""
        cases.append(
            (
                f"eval (c) preset cpu b{b} 64 px",
                f"n_action_steps 10, batch {b}{envs}, --env.image_size=64",
                f"preset_cpu_b{b}_64px",
                runs["preset"],
                b,
                ("--env.image_size=64",),
            )
        )
    results = [
        (label, setup, evaluate(name, r["checkpoint"], b, extra, args)) for label, setup, name, r, b, extra in cases
    ]
    today = results[0][2]["rate"]
    rows, notes = [], []
    for label, setup, r in results:
        rows.append(
            {
                "case": label,
                "setup": setup,
                "throughput": f"{r['rate']:.1f} steps/s",
                "vs today": f"{r['rate'] / today:.2f}x",
                "counted": f"{sum(r['lengths'])} steps",
                "timed s": f"{r['eval_s']:.1f}",
            }
        )
        if label != results[0][0]:
            verdict = "PASS" if r["rate"] >= TARGET_STEPS else "MISS"
            notes.append(
                f"{verdict}: {label}: {r['rate']:.1f} control steps/s aggregate (target >= {TARGET_STEPS:.0f}); "
                f"{r['rate'] / today:.2f}x today's path"
            )
    lengths = "; ".join(f"{label.removeprefix('eval ')} {r['lengths']}" for label, _, r in results)
    notes.append(
        f"evaluated episode lengths (steps; an untrained policy ends episodes early, e.g. by collision, so per-episode "
        f"reset and video writing weigh more than in a long evaluation): {lengths}"
    )
    means = [statistics.fmean(r["lengths"]) for _, _, r in results]
    if max(means) > 2 * min(means):
        notes.append(
            "the rows' episodes differ in length by more than 2x: their ratios mix per-step speed with how often "
            "an episode's reset and video writing are paid"
        )
    return rows, notes


def settings_note(args: argparse.Namespace) -> str:
    """The CLI settings of the rows and where their commands and logs are."""
    parts = [
        f"lerobot-train: --batch_size={args.train_batch_size} --steps={args.train_steps} "
        f"--log_freq={log_freq(args.train_steps)} --num_workers=0 --policy.device=cpu, first logged interval dropped"
    ]
    if not args.train_no_eval:
        parts.append(
            f"lerobot-eval: --env.episode_length={args.train_eval_length} --eval.n_episodes={args.train_eval_episodes} "
            f"--seed={EVAL_SEED}"
        )
    parts.append(f"commands and logs in {args.train_data.parent / 'train_runs'}")
    return "; ".join(parts)


def run(args: argparse.Namespace) -> dict:
    if args.train_steps < 4:
        raise ValueError(f"--train-steps must be >= 4 (one warm-up interval is dropped), got {args.train_steps}")
    if not 1 <= args.train_eval_episodes <= 10:
        raise ValueError("--train-eval-episodes must be in 1..10 (lerobot-eval writes at most 10 videos)")
    args.train_data = args.train_data.resolve()
    data, provenance = train_data(args.train_data, args.train_rebuild, getattr(args, "quiet", False))
    rows, notes, runs = train_rows(data, args)
    if not args.train_no_eval:
        more_rows, more_notes = eval_rows(runs, args)
        rows, notes = rows + more_rows, notes + more_notes
    load = os.getloadavg()
    notes += [
        f"dataset: {data.episodes} episodes, {data.frames} frames (2 simulated-person + 2 static robot, 30 fps), "
        f"{provenance}",
        settings_note(args),
        f"OMP_NUM_THREADS={args.train_threads} per process; machine: {os.cpu_count()} CPUs, load average "
        f"{load[0]:.1f} / {load[1]:.1f} (shared with other jobs: timings are contended)",
    ]
    return {
        "title": "Research loop through lerobot-train / lerobot-eval on CPU (today's path vs --policy.preset=cpu)",
        "columns": COLUMNS,
        "rows": rows,
        "notes": notes,
    }


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))
