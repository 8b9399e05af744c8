"""``make demo``: the whole EMMA pipeline end to end in simulation, ending in ``<out>/report.md``.

Stages (each prints the command it runs, so a user can rerun it by hand; finished stages are reused):
  1. simulated-person Aria recordings of ``handover_wine`` and static robot episodes recorded with
     ``lerobot-record --robot.type=emma_sim --teleop.type=emma_expert``;
  2. ``lerobot-emma-convert-human``, ``lerobot-emma-convert-robot``, merged by ``lerobot-edit-dataset``;
  3. ``lerobot-train --policy.type=emma`` on the merged dataset;
  4. ``lerobot-eval --env.type=emma --env.task=handover_wine``;
  5. the report: retargeting, phase labels, training loss per head, staged evaluation success with 95%
     Clopper-Pearson intervals, evaluation frames.

``--scale=full`` runs the paper-sized protocol: 50 trials per variant, EMMA against the Mobile-ALOHA-style
baseline (same architecture trained on mobile robot teleoperation only, no phase modulation) and the two
ablations (``--convert.retarget=false``, ``use_phase_modulation=false``), compared with two-proportion z-tests.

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
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from lerobot.common.train_utils import get_step_checkpoint_dir
from lerobot.configs import parser
from lerobot.configs.train import TRAIN_CONFIG_NAME
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK, PRETRAINED_MODEL_DIR

from lerobot_emma import schema
from lerobot_emma.aria import AriaRecording
from lerobot_emma.datasets.ego import recording_phases
from lerobot_emma.datasets.outcomes import OUTCOMES_FILE, read_outcomes
from lerobot_emma.datasets.writer import LOSSLESS_ENCODER
from lerobot_emma.envs.tasks import make_task
from lerobot_emma.geometry import ground_project
from lerobot_emma.human_sim import GROUND_TRUTH, ground_truth_phases
from lerobot_emma.learn_protocol import (
    INFERENCE_CANDIDATES,
    TEST_SEEDS,
    CheckpointScore,
    SeedPlan,
    choose_checkpoint,
    successful_episodes,
)
from lerobot_emma.learn_report import LearnRun, VariantResult, ego_pair, write_learn_results
from lerobot_emma.outputs import lerobot_dataset_info
from lerobot_emma.phase import mean_over_frames, plot_phases
from lerobot_emma.policies.emma.configuration_emma import PRESETS
from lerobot_emma.policies.emma.open_loop import open_loop_errors
from lerobot_emma.report import (
    checkpoint_train_seconds,
    comparison_rows,
    episode_outcomes,
    held_commands,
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
TASK_TEXT = "Pick up the wine glass and hand it to the person"
BIN = Path(sys.executable).parent
# The Mobile ALOHA baseline's training flags: no phase modulation, the measured base velocity as its navigation action.
MOBILE_ALOHA_FLAGS = ("--policy.use_phase_modulation=false", "--policy.navigation_target=velocity")


@dataclass(frozen=True)
class Scale:
    """How much data, training and evaluation a demo run uses."""

    human_episodes: int
    robot_episodes: int  # static emma_expert episodes (co-training data)
    mobile_episodes: int  # mobile emma_expert episodes (the baseline's data; full protocol only)
    robot_episode_s: float
    mobile_episode_s: float
    steps: int
    batch_size: int
    eval_episodes: int
    eval_episode_length: int
    policy_args: tuple[str, ...]
    variants: tuple[str, ...]
    checkpoints: int = 1  # checkpoints saved per training run (learn: each one evaluated on the validation seeds)
    validation_episodes: int = 0  # learn: validation seeds per checkpoint
    workers: int = 1  # processes of the sim recorder, the converters and the resize tool
    image_size: int = schema.IMAGE_SHAPE[0]  # camera resolution of the recordings, datasets and evaluation env
    held_out_episodes: int = 0  # learn: held-out human and static demonstrations (open-loop chunk errors)
    stop_after_done_s: float | None = None  # sim recorder: end each episode this long after its task is done
    lossless_video: bool = False  # record and convert with lossless video (frames decode as the cameras rendered)
    # learn: DART noise (``--robot.joint_noise_rad``) on the arms while recording the training static demonstrations
    static_joint_noise_rad: float = 0.0
    # learn: how many times the static demonstrations enter EMMA's co-training merge (LeRobot's sampler draws frames
    # uniformly, so this sets the robot share of a batch as the human data grows)
    static_repeat: int = 1


_SMALL_POLICY = ("--policy.dim_model=128", "--policy.n_layers=2", "--policy.dim_feedforward=256")
SCALES = {
    "tiny": Scale(1, 1, 0, 8.0, 30.0, 2, 2, 1, 30, (*_SMALL_POLICY, "--policy.image_size=64"), ("emma",)),
    "default": Scale(3, 2, 0, 20.0, 40.0, 300, 8, 2, 450, _SMALL_POLICY, ("emma",)),
    "full": Scale(
        50, 50, 50, 20.0, 40.0, 30_000, 32, 50, 3600, (), ("emma", "mobile_aloha", "no_retarget", "no_phase")
    ),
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
    # keep about as many as 100 clean ones did.
    "learn": Scale(
        *(40, 130, 50, 20.0, 40.0, 6000, 32, TEST_SEEDS, 1200, ("--policy.preset=cpu",), ("emma", "control")),
        *(3, 5, 2, 64, 5, 0.5, True, 0.015),
    ),
}
LEARN = "learn"
RESULT_NAME = f"{TASK}_learn"  # docs/results/<RESULT_NAME>.md / .json / <RESULT_NAME>/


class Pipeline:
    """Runs the stages in ``work``; a stage whose output exists is reused.

    Stages may run from several threads at once (the learn protocol's variants): each then streams its output to
    its log only and its processes get ``threads`` OpenMP threads.
    """

    def __init__(self, out: Path, scale_name: str, scale: Scale, device: str):
        self.out, self.scale, self.device = out, scale, device
        self.workers = scale.workers
        self.work = out / f"work_{scale_name}"
        self.work.mkdir(parents=True, exist_ok=True)
        self.step = 0
        self.threads: int | None = None  # OMP_NUM_THREADS of the stages' processes (None: inherited)
        self.echo = True  # stream each stage's output to stdout (False: to its log only)
        self._lock = threading.Lock()
        self._timings_file = self.work / "timings.json"
        self.timings: dict[str, float] = load_json(self._timings_file) if self._timings_file.exists() else {}
        self._visited: list[str] = []  # stage titles this run ran or reused, in order

    def run(
        self, title: str, cmd: list[str], done: Path, log: Path | None = None, continues: str | None = None
    ) -> None:
        """Echo and run one command (output streamed, and written to ``log`` as it comes) unless ``done`` exists.

        ``continues``: the stage this command resumes; its wall time adds to that stage's (a resumed training run).
        """
        step = self._next_step()
        self._visited.append(continues or title)
        printable = shlex.join(cmd).replace(str(BIN) + "/", "")
        if done.exists():
            print(f"[{step}] {title}: reusing {done}", flush=True)
            return
        print(f"[{step}] {title}\n$ {printable}" + ("" if self.echo else f"\n    (output: {log})"), flush=True)
        start = time.perf_counter()
        env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        if self.threads is not None:
            env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = str(self.threads)
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
        with (
            open(log if log is not None else os.devnull, "w") as log_file,
            subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env) as proc,
        ):
            for line in proc.stdout:
                if self.echo:
                    sys.stdout.write(line)
                log_file.write(line)
        if proc.returncode != 0:
            raise SystemExit(f"demo: stage '{title}' failed (exit {proc.returncode}); rerun it with:\n  {printable}")
        if not done.exists():
            raise SystemExit(f"demo: stage '{title}' finished but did not write {done}")
        elapsed = self._record_time(continues or title, start, add=continues is not None)
        print(f"[{step}] {title}: done in {elapsed:.0f} s", flush=True)

    def _next_step(self) -> int:
        with self._lock:
            self.step += 1
            return self.step

    def stage_timings(self) -> dict[str, float]:
        """Seconds of each stage this run ran or reused (``timings.json`` also keeps stages of earlier protocols)."""
        return {title: self.timings[title] for title in self._visited if title in self.timings}

    def _record_time(self, title: str, start: float, add: bool = False) -> float:
        """Store the stage's wall time since ``start`` (``time.perf_counter``) in ``timings.json`` (``add``: onto the
        time it has); returns the time since ``start``."""
        elapsed = time.perf_counter() - start
        with self._lock:
            self.timings[title] = elapsed + (self.timings.get(title, 0.0) if add else 0.0)
            self._timings_file.write_text(json.dumps(self.timings, indent=2))
        return elapsed

    # -- stage 1: demonstrations -------------------------------------------------------------------------
    def record_human(self, seed: int = 0, episodes: int | None = None, name: str = "human") -> Path:
        folder = self.work / f"raw_{name}"
        episodes = self.scale.human_episodes if episodes is None else episodes
        cmd = [str(BIN / "lerobot-emma-record-human"), f"--task={TASK}", f"--episodes={episodes}"]
        cmd += [f"--seed={seed}", f"--out={folder}", f"--sim.image_size={self.scale.image_size}"]
        title = "record simulated-person Aria recordings" + ("" if name == "human" else f" ({name})")
        self.run(title, cmd, folder / "episodes.json")
        return folder

    def _robot_flags(self, mode: str, episodes: int, episode_s: float, seed: int, root: Path) -> list[str]:
        """The ``--robot.*``, ``--teleop.*`` and ``--dataset.*`` flags both robot recorders take (``root``:
        ``raw_robot_<name>``, the dataset ``local/emma_sim_<name>``)."""
        return [
            "--robot.type=emma_sim",
            f"--robot.task={TASK}",
            f"--robot.static={str(mode == 'static').lower()}",
            f"--robot.seed={seed}",
            f"--robot.image_size={self.scale.image_size}",
            "--teleop.type=emma_expert",
            f"--teleop.mode={mode}",
            f"--dataset.repo_id=local/emma_sim_{root.name.removeprefix('raw_robot_')}",
            f"--dataset.root={root}",
            f"--dataset.num_episodes={episodes}",
            f"--dataset.single_task={TASK_TEXT}",
            f"--dataset.episode_time_s={episode_s}",
            "--dataset.reset_time_s=0",
            "--dataset.push_to_hub=false",
            *(self.lossless_encoder_flags() if self.scale.lossless_video else []),
        ]

    @staticmethod
    def lossless_encoder_flags() -> list[str]:
        """lerobot-record's ``--dataset.rgb_encoder.*`` flags that encode the recordings as ``--lossless=true`` does."""
        return [f"--dataset.rgb_encoder.{key}={value}" for key, value in LOSSLESS_ENCODER.items()]

    def record_robot(self, mode: str, episodes: int, episode_s: float, *, seed: int) -> Path:
        root = self.work / f"raw_robot_{mode}"
        cmd = [
            str(BIN / "lerobot-record"),
            *self._robot_flags(mode, episodes, episode_s, seed, root),
            f"--robot.episode_time_s={episode_s}",
            "--robot.reset_time_s=0",
            "--display_data=false",
            "--play_sounds=false",
        ]
        self.run(f"record {mode} robot episodes with lerobot-record", cmd, root / "meta" / "info.json")
        return root

    def record_sim(
        self, mode: str, episodes: int, episode_s: float, *, seed: int, name: str | None = None, noise: float = 0.0
    ) -> Path:
        """``emma_expert`` episodes on seeds ``seed..``, as fast as the simulation runs (the sim recorder); ``noise``:
        ``--robot.joint_noise_rad`` (DART: the arms execute the command plus noise, the command is recorded)."""
        root = self.work / f"raw_robot_{name or mode}"
        cmd = [
            sys.executable,
            "-m",
            "lerobot_emma.scripts.record_sim",
            *self._robot_flags(mode, episodes, episode_s, seed, root),
            "--dataset.no_stamp=true",
            "--dataset.streaming_encoding=true",
            f"--num_workers={self.workers}",
        ]
        if self.scale.stop_after_done_s is not None:
            cmd.append(f"--stop_after_done_s={self.scale.stop_after_done_s}")
        if noise > 0:
            cmd.append(f"--robot.joint_noise_rad={noise}")
        self.run(f"record {name or mode} robot episodes with the sim recorder", cmd, root / OUTCOMES_FILE)
        return root

    # -- stage 2: conversion -----------------------------------------------------------------------------
    def image_flags(self) -> list[str]:
        """The converters' output resolution (the scale's camera resolution) and encoding."""
        flags = [f"--convert.image_height={self.scale.image_size}", f"--convert.image_width={self.scale.image_size}"]
        return flags + (["--lossless=true"] if self.scale.lossless_video else [])

    def convert_human(self, raw: Path, retarget: bool = True) -> Path:
        name = raw.name.removeprefix("raw_") + ("" if retarget else "_no_retarget")
        out = self.work / name
        cmd = [str(BIN / "lerobot-emma-convert-human"), f"--recordings={raw / 'episode_*'}", f"--output={out}"]
        cmd += [
            f"--repo_id=local/emma_{name}",
            f"--convert.task={TASK_TEXT}",
            *self.image_flags(),
            f"--preview={self.out / name}_preview.png",
            f"--num_workers={self.workers}",
        ]
        cmd += [] if retarget else ["--convert.retarget=false"]
        title = f"convert {raw.name.removeprefix('raw_')} recordings{'' if retarget else ' (--convert.retarget=false)'}"
        self.run(title, cmd, out / "meta" / "info.json")
        return out

    def convert_robot(
        self,
        raw: Path,
        episode_indices: list[int] | None = None,
        static_phase_from_outcomes: bool = False,
        base_velocity: str = "command",
    ) -> Path:
        """Convert the recorded episodes of ``raw`` (only ``episode_indices``, when given); a sim recording's static
        episodes may take phase labels from its outcomes (``--convert.static_phase_from_outcomes``), the base
        velocity comes from the command or the odometry (``--convert.base_velocity``)."""
        out = self.work / (raw.name.removeprefix("raw_") + ("" if base_velocity == "command" else f"_{base_velocity}"))
        cmd = [str(BIN / "lerobot-emma-convert-robot"), f"--lerobot_root={raw}"]
        cmd += [f"--lerobot_repo_id=local/emma_sim_{raw.name.removeprefix('raw_robot_')}"]
        cmd += [f"--output={out}", f"--repo_id=local/emma_{out.name}", f"--convert.task={TASK_TEXT}"]
        cmd += self.image_flags()
        if static_phase_from_outcomes:
            cmd.append("--convert.static_phase_from_outcomes=true")
        if base_velocity != "command":
            cmd.append(f"--convert.base_velocity={base_velocity}")
        cmd += [f"--num_workers={self.workers}"]
        title = f"convert {out.name} episodes"
        if episode_indices is not None:
            cmd.append(f"--episode_indices=[{','.join(map(str, episode_indices))}]")
            title += f" ({len(episode_indices)} successful)"
        self.run(title, cmd, out / "meta" / "info.json")
        return out

    def merge(self, name: str, parts: list[Path]) -> Path:
        out = self.work / name
        repo_ids = [f"local/emma_{p.name}" for p in parts]
        cmd = [
            str(BIN / "lerobot-edit-dataset"),
            f"--new_repo_id=local/emma_{name}",
            f"--new_root={out}",
            "--operation.type=merge",
            f"--operation.repo_ids={json.dumps(repo_ids)}",
            f"--operation.roots={json.dumps([str(p) for p in parts])}",
        ]
        self.run(
            f"merge {' + '.join(p.name for p in parts)} with lerobot-edit-dataset", cmd, out / "meta" / "info.json"
        )
        return out

    def resize(self, dataset: Path, height: int) -> Path:
        """``dataset`` with its cameras at ``height`` px, stored as images (``lerobot-emma-resize-dataset``)."""
        out = self.work / f"{dataset.name}_{height}"
        cmd = [sys.executable, "-m", "lerobot_emma.scripts.resize_dataset", f"--root={dataset}"]
        cmd += [f"--repo_id=local/emma_{dataset.name}", f"--output={out}", f"--output_repo_id=local/emma_{out.name}"]
        cmd += [f"--height={height}", f"--num_workers={self.workers}"]
        self.run(f"resize {dataset.name} to {height} px", cmd, out / "meta" / "info.json")
        return out

    # -- stages 3-4: training and evaluation -------------------------------------------------------------
    def train_flags(self) -> tuple[str, ...]:
        """The lerobot-train flags every training run of this scale shares (policy, steps, batch, checkpoints)."""
        s = self.scale
        return (
            *s.policy_args,
            f"--steps={s.steps}",
            f"--batch_size={s.batch_size}",
            f"--save_freq={s.steps // s.checkpoints}",
            "--num_workers=0",
        )

    def train(self, name: str, dataset: Path, extra: tuple[str, ...] = ()) -> Path:
        """Train (or resume from the last checkpoint of an interrupted or shorter run, up to this scale's steps);
        returns the final checkpoint."""
        out = self.work / f"train_{name}"
        final = get_step_checkpoint_dir(out, self.scale.steps, self.scale.steps) / PRETRAINED_MODEL_DIR
        last = out / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK / PRETRAINED_MODEL_DIR / TRAIN_CONFIG_NAME
        logs = self.train_log_paths(name)
        title = f"train {name} with lerobot-train"
        if not final.exists() and last.exists():
            cmd = [str(BIN / "lerobot-train"), f"--config_path={last}", "--resume=true"]
            cmd += [f"--steps={self.scale.steps}", f"--save_freq={self.scale.steps // self.scale.checkpoints}"]
            log = self.work / f"train_{name}.resume{len(logs)}.log"
            self.run(f"{title} (resumed from {last.parents[1].resolve().name})", cmd, final, log=log, continues=title)
            return final
        if not final.exists():  # a fresh run: nothing usable from an earlier attempt
            shutil.rmtree(out, ignore_errors=True)
            for path in logs:
                path.unlink()
            self.timings.pop(title, None)  # a resumed run adds its time to this run's
        cmd = [
            str(BIN / "lerobot-train"),
            "--policy.type=emma",
            f"--policy.device={self.device}",
            "--policy.push_to_hub=false",
            *self.train_flags(),
            *extra,
            f"--dataset.repo_id=local/emma_{dataset.name}",
            f"--dataset.root={dataset}",
            f"--output_dir={out}",
            f"--log_freq={max(1, self.scale.steps // 30)}",
            "--wandb.enable=false",
        ]
        self.run(title, cmd, final, log=self.work / f"train_{name}.log")
        return final

    def train_log_paths(self, name: str) -> list[Path]:
        """lerobot-train's logs of ``name``: the first run, then each resumed run in order."""
        first = self.work / f"train_{name}.log"
        resumed = sorted(
            self.work.glob(f"train_{name}.resume*.log"), key=lambda p: int(p.suffixes[0][len(".resume") :])
        )
        return [first, *resumed] if first.exists() else resumed

    def checkpoints(self, name: str) -> dict[int, Path]:
        """Step -> ``pretrained_model`` of every checkpoint the training run of ``name`` saved."""
        folder = self.work / f"train_{name}" / CHECKPOINTS_DIR
        return {int(p.name): p / PRETRAINED_MODEL_DIR for p in sorted(folder.iterdir()) if p.name.isdigit()}

    def open_loop(self, name: str, checkpoint: Path, dataset: Path) -> dict:
        """Open-loop chunk errors of ``checkpoint`` on ``dataset`` (:mod:`~lerobot_emma.policies.emma.open_loop`);
        reused when an earlier run measured the same checkpoint step on the same dataset."""
        done = self.work / f"open_loop_{name}.json"
        step = self._next_step()
        self._visited.append(f"evaluate {name} open-loop")
        key = {"checkpoint_step": int(checkpoint.parent.name), "dataset": dataset.name}
        earlier = load_json(done) if done.exists() else {}
        if {k: earlier.get(k) for k in key} == key:
            print(f"[{step}] open-loop chunk errors of {name}: reusing {done}", flush=True)
            return earlier
        print(f"[{step}] open-loop chunk errors of {name} ({checkpoint.parent.name}) on {dataset.name}", flush=True)
        start = time.perf_counter()
        errors = dict(key)
        errors |= open_loop_errors(checkpoint, dataset, f"local/emma_{dataset.name}")
        done.write_text(json.dumps(errors, indent=2))
        self._record_time(f"evaluate {name} open-loop", start)
        return errors

    def evaluate(
        self,
        name: str,
        checkpoint: Path,
        extra: tuple[str, ...] = (),
        *,
        seed: int | None = None,
        episodes: int | None = None,
        title: str | None = None,
    ) -> Path:
        """``lerobot-eval`` of ``checkpoint`` into ``eval_<name>`` (its output also in ``eval_<name>.log``)."""
        out = self.work / f"eval_{name}"
        s = self.scale
        cmd = [
            str(BIN / "lerobot-eval"),
            f"--policy.path={checkpoint}",
            f"--policy.device={self.device}",
            *extra,
            "--env.type=emma",
            f"--env.task={TASK}",
            f"--env.image_size={s.image_size}",
            f"--env.episode_length={s.eval_episode_length}",
            f"--eval.n_episodes={episodes or s.eval_episodes}",
            "--eval.batch_size=1",
            f"--output_dir={out}",
        ]
        cmd += [] if seed is None else [f"--seed={seed}"]
        self.run(
            title or f"evaluate {name} with lerobot-eval", cmd, out / "eval_info.json", log=out.with_suffix(".log")
        )
        return out

    def outcomes(self, evaluation: Path, first_seed: int) -> list[dict]:
        """How each episode of an evaluation ended (:func:`lerobot_emma.report.episode_outcomes`)."""
        info = load_json(evaluation / "eval_info.json")
        return episode_outcomes(info, evaluation.with_suffix(".log").read_text(), first_seed, stage_names())

    # -- the real Aria sample ----------------------------------------------------------------------------
    def retarget_real_sample(self) -> dict | None:
        """Retargeting of the real Aria MPS sample (``../shared``) into ``<out>/real_sample``, when it is present."""
        if not REAL_SAMPLE.is_dir():
            return None
        recording = AriaRecording.from_folder(REAL_SAMPLE, require_rgb=False)
        folder = self.out / "real_sample"
        cmd = [str(BIN / "lerobot-emma-retarget"), f"--trajectory={recording.closed_loop_trajectory}"]
        cmd += [f"--calibration={recording.calibration}", f"--out={folder}"]
        self.run("retarget the real Aria MPS sample", cmd, folder / "retarget_summary.json")
        return load_json(folder / "retarget_summary.json")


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
    """``report.md`` with every figure, staged success tables and, with several variants, z-tests."""
    names = stage_names()
    tables, final = {}, {}
    for variant, folder in evals.items():
        reached = stages_reached(load_json(folder / "eval_info.json"), len(names))
        tables[variant] = stage_success_table(reached, names)
        final[variant] = (tables[variant][-1]["successes"], len(reached))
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
    if len(final) > 1:
        lines += [
            "Two-proportion z-tests of task success against `emma`:",
            "",
            "| variant | success | z | p | power to detect the paper's 82% vs 52% |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['variant']} | {r['successes']}/{r['trials']} | {r['z']:.2f} | {r['p_value']:.3g} | "
            f"{r['power_at_paper_rates']:.2f} |"
            for r in comparison_rows(final, "emma")
        ]
        lines.append("")
    if frames is not None:
        lines += ["Evaluation frames (from lerobot-eval's video):", "", f"![frames]({frames.name})", ""]
    lines += ["## Stage timings", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    if scale_name != "full":
        lines += [
            "",
            "A few hundred CPU training steps on a handful of episodes do not make a capable policy: the "
            "point of this scale is that every stage runs and is checked. `make demo SCALE=full` runs the "
            "paper-sized protocol.",
        ]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def run_pipeline(out: Path, scale_name: str, scale: Scale, device: str) -> Path:
    """All stages for every variant of ``scale``; returns the report's path."""
    pipe = Pipeline(out, scale_name, scale, device)
    raw_human = pipe.record_human()
    raw_static = pipe.record_robot("static", scale.robot_episodes, scale.robot_episode_s, seed=0)
    human, static = pipe.convert_human(raw_human), pipe.convert_robot(raw_static)
    checkpoint = pipe.train("emma", pipe.merge("cotrain", [human, static]))
    evals = {"emma": pipe.evaluate("emma", checkpoint)}
    if "no_phase" in scale.variants:
        evals["no_phase"] = pipe.evaluate("no_phase", checkpoint, ("--policy.use_phase_modulation=false",))
    if "no_retarget" in scale.variants:
        merged = pipe.merge("cotrain_no_retarget", [pipe.convert_human(raw_human, retarget=False), static])
        evals["no_retarget"] = pipe.evaluate("no_retarget", pipe.train("no_retarget", merged))
    if "mobile_aloha" in scale.variants:
        # Mobile ALOHA (paper Sec. V): the static demonstrations every variant shares plus mobile teleoperation, its
        # base action the velocity the robot measured (odometry, not the command), no phase modulation.
        raw_mobile = pipe.record_robot("mobile", scale.mobile_episodes, scale.mobile_episode_s, seed=10_000)
        mobile = pipe.convert_robot(raw_mobile, base_velocity="odometry")
        baseline = pipe.train("mobile_aloha", pipe.merge("static_mobile", [static, mobile]), MOBILE_ALOHA_FLAGS)
        evals["mobile_aloha"] = pipe.evaluate("mobile_aloha", baseline)

    real = pipe.retarget_real_sample()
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


def dataset_minutes(root: Path) -> float:
    """Minutes of demonstration in the converted dataset at ``root`` (its frames at its rate)."""
    info = lerobot_dataset_info(root)
    return info["total_frames"] / info["fps"] / 60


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


def setting_suffix(eval_flags: tuple[str, ...]) -> str:
    """An evaluation folder's suffix for an inference setting: '' for the checkpoint's own, '_phase_switch_wait', ..."""
    return "".join("_" + f.removeprefix("--policy.").replace("=", "_").replace(".", "_") for f in eval_flags)


def evaluation_name(variant: str, seeds: str, checkpoint: Path, eval_flags: tuple[str, ...]) -> str:
    """``Pipeline.evaluate``'s name of a checkpoint's evaluation on the ``val`` or ``test`` seeds under a setting."""
    return f"{variant}_{seeds}/{checkpoint.parent.name}{setting_suffix(eval_flags)}"


def learn_variant(
    pipe: Pipeline,
    name: str,
    dataset: Path,
    training_data: str,
    extra: tuple[str, ...],
    seeds: SeedPlan,
    settings: tuple[tuple[str, ...], ...],
) -> VariantResult:
    """Train ``name`` on ``dataset`` with ``extra`` flags, validate every checkpoint under every inference setting
    (``lerobot-eval`` flags), test the chosen pair once."""
    pipe.train(name, dataset, extra)
    checkpoints = pipe.checkpoints(name)
    expected = pipe.scale.checkpoints
    if len(checkpoints) != expected:
        raise SystemExit(
            f"demo: {pipe.work / f'train_{name}'} holds {len(checkpoints)} checkpoints, expected {expected}"
        )
    val, test = seeds.validation, seeds.test
    validation, scores = {}, []
    for step, checkpoint in checkpoints.items():
        for flags in settings:
            folder = pipe.evaluate(
                evaluation_name(name, "val", checkpoint, flags),
                checkpoint,
                flags,
                seed=val.start,
                episodes=len(val),
                title=f"validate {name} step {' '.join((str(step), *flags))} with lerobot-eval "
                f"(seeds {val.start}..{val[-1]})",
            )
            outcomes = validation[step, flags] = pipe.outcomes(folder, val.start)
            reached = [o["stages_reached"] for o in outcomes]
            successes = sum(o["result"] == "success" for o in outcomes)
            scores.append(CheckpointScore(step, successes, len(reached), float(np.mean(reached)), flags))
    chosen = choose_checkpoint(scores)
    checkpoint = checkpoints[chosen.step]
    folder = pipe.evaluate(
        evaluation_name(name, "test", checkpoint, chosen.eval_flags),
        checkpoint,
        chosen.eval_flags,
        seed=test.start,
        episodes=len(test),
        title=f"test {name} step {' '.join((str(chosen.step), *chosen.eval_flags))} "
        f"with lerobot-eval (seeds {test.start}..{test[-1]})",
    )
    videos = sorted((folder / "videos").rglob("*.mp4"))
    logs = [path.read_text() for path in pipe.train_log_paths(name)]
    earlier = []  # this training's other test evaluations, from earlier runs of the command: reported too
    for step, path in checkpoints.items():
        for flags in settings:
            other = pipe.work / f"eval_{evaluation_name(name, 'test', path, flags)}"
            if (step, flags) != (chosen.step, chosen.eval_flags) and (other / "eval_info.json").exists():
                earlier.append((step, flags, pipe.outcomes(other, test.start)))
    return VariantResult(
        name=name,
        training_data=training_data,
        train_flags=(*pipe.train_flags(), *extra),
        train_logs=logs,
        train_seconds=checkpoint_train_seconds(logs),
        validation=validation,
        chosen=chosen,
        checkpoint=checkpoint,
        test=pipe.outcomes(folder, test.start),
        test_held=held_commands(folder.with_suffix(".log").read_text()),
        test_video=videos[0] if videos else None,
        earlier_tests=earlier,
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
    # How much data, training and evaluation: tiny, default, full (the paper-sized protocol) or learn (EMMA learns
    # the task on a 2-core CPU in <= 3 h; results into --results_dir).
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
    # Train and evaluate only these of the scale's configurations (e.g. '[emma,no_phase]'; emma always, but for learn,
    # where '[emma]' records no mobile robot demonstrations: they are the control's data).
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
        if unknown or self.variants == [] or (self.scale != LEARN and self.variants and "emma" not in self.variants):
            raise ValueError(
                f"--variants must be a non-empty subset of {list(SCALES[self.scale].variants)} for --scale="
                f"{self.scale} (with emma, but for learn), got {self.variants}"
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
