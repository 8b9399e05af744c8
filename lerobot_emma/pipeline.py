"""The stages every protocol runs, each a stock command (``lerobot-record``, the converters, ``lerobot-train``,
``lerobot-eval``, ...) echoed before it runs and skipped when its output exists, so an interrupted run resumes.

:class:`Pipeline` runs one task's stages in ``<out>/work_<name>``; :func:`learn_variant` trains a configuration,
validates every checkpoint and tests the chosen one (:mod:`lerobot_emma.learn_protocol`'s rule). ``make demo``
(:mod:`lerobot_emma.scripts.demo`) and ``lerobot-emma-experiment`` (:mod:`lerobot_emma.experiments`) build on them.
"""

import json
import os
import shlex
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.common.train_utils import get_step_checkpoint_dir
from lerobot.configs.train import TRAIN_CONFIG_NAME
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK, PRETRAINED_MODEL_DIR

from lerobot_emma import schema
from lerobot_emma.datasets.outcomes import OUTCOMES_FILE
from lerobot_emma.datasets.writer import LOSSLESS_ENCODER
from lerobot_emma.envs.tasks import make_task
from lerobot_emma.learn_protocol import CheckpointScore, SeedPlan, choose_checkpoint
from lerobot_emma.learn_report import VariantResult
from lerobot_emma.outputs import lerobot_dataset_info
from lerobot_emma.policies.emma.open_loop import open_loop_errors
from lerobot_emma.report import checkpoint_train_seconds, episode_outcomes, held_commands, load_json

BIN = Path(sys.executable).parent
# How the simulated person's recordings vary (its stance at the table, its back step): the learn protocol's and the
# experiments' recordings.
VARIED_PERSON_ARGS = ("--sim.stance_jitter_m=0.05", "--sim.stance_jitter_rad=0.3", "--sim.back_step_m=[0.3,0.8]")


def task_text(task: str) -> str:
    """The task string a dataset of ``task`` carries (its description)."""
    return make_task(task).description


@dataclass(frozen=True)
class Scale:
    """How much data, training and evaluation a run of the pipeline uses."""

    human_episodes: int
    robot_episodes: int  # static emma_expert episodes (co-training data)
    mobile_episodes: int  # mobile emma_expert episodes (learn: the control's data)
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
    # ``--sim.*`` flags of the simulated person's recorder (lerobot-emma-record-human): e.g. how its recordings vary
    human_sim_args: tuple[str, ...] = ()


class Pipeline:
    """Runs the stages in ``work``; a stage whose output exists is reused.

    Stages may run from several threads at once (the learn protocol's variants): each then streams its output to
    its log only and its processes get ``threads`` OpenMP threads.
    """

    def __init__(self, out: Path, scale_name: str, scale: Scale, device: str, task: str = "handover_wine"):
        self.out, self.scale, self.device = out, scale, device
        self.task = task  # the task of every stage that is not given another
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
            raise SystemExit(f"error: stage '{title}' failed (exit {proc.returncode}); rerun it with:\n  {printable}")
        if not done.exists():
            raise SystemExit(f"error: stage '{title}' finished but did not write {done}")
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
    def record_human(
        self, seed: int = 0, episodes: int | None = None, name: str = "human", task: str | None = None
    ) -> Path:
        folder = self.work / f"raw_{name}"
        episodes = self.scale.human_episodes if episodes is None else episodes
        cmd = [str(BIN / "lerobot-emma-record-human"), f"--task={task or self.task}", f"--episodes={episodes}"]
        cmd += [f"--seed={seed}", f"--out={folder}", f"--sim.image_size={self.scale.image_size}"]
        cmd += list(self.scale.human_sim_args)
        title = "record simulated-person Aria recordings" + ("" if name == "human" else f" ({name})")
        self.run(title, cmd, folder / "episodes.json")
        return folder

    def _robot_flags(
        self, mode: str, episodes: int, episode_s: float, seed: int, root: Path, task: str | None = None
    ) -> list[str]:
        """The ``--robot.*``, ``--teleop.*`` and ``--dataset.*`` flags both robot recorders take (``root``:
        ``raw_robot_<name>``, the dataset ``local/emma_sim_<name>``)."""
        return [
            "--robot.type=emma_sim",
            f"--robot.task={task or self.task}",
            f"--robot.static={str(mode == 'static').lower()}",
            f"--robot.seed={seed}",
            f"--robot.image_size={self.scale.image_size}",
            "--teleop.type=emma_expert",
            f"--teleop.mode={mode}",
            f"--dataset.repo_id=local/emma_sim_{root.name.removeprefix('raw_robot_')}",
            f"--dataset.root={root}",
            f"--dataset.num_episodes={episodes}",
            f"--dataset.single_task={task_text(task or self.task)}",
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
        self,
        mode: str,
        episodes: int,
        episode_s: float,
        *,
        seed: int,
        name: str | None = None,
        noise: float = 0.0,
        task: str | None = None,
    ) -> Path:
        """``emma_expert`` episodes on seeds ``seed..``, as fast as the simulation runs (the sim recorder); ``noise``:
        ``--robot.joint_noise_rad`` (DART: the arms execute the command plus noise, the command is recorded)."""
        root = self.work / f"raw_robot_{name or mode}"
        cmd = [
            sys.executable,
            "-m",
            "lerobot_emma.scripts.record_sim",
            *self._robot_flags(mode, episodes, episode_s, seed, root, task),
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

    def convert_human(
        self, raw: Path | list[Path], retarget: bool = True, task: str | None = None, name: str | None = None
    ) -> Path:
        """Convert the recordings in the folder ``raw`` (or the recording folders listed) into ``<work>/<name>``."""
        base = name or raw.name.removeprefix("raw_")
        name = base + ("" if retarget else "_no_retarget")
        out = self.work / name
        recordings = str(raw / "episode_*") if isinstance(raw, Path) else f"[{','.join(map(str, raw))}]"
        cmd = [str(BIN / "lerobot-emma-convert-human"), f"--recordings={recordings}", f"--output={out}"]
        cmd += [
            f"--repo_id=local/emma_{name}",
            f"--convert.task={task_text(task or self.task)}",
            *self.image_flags(),
            f"--preview={self.out / name}_preview.png",
            f"--num_workers={self.workers}",
        ]
        cmd += [] if retarget else ["--convert.retarget=false"]
        title = f"convert {base} recordings{'' if retarget else ' (--convert.retarget=false)'}"
        self.run(title, cmd, out / "meta" / "info.json")
        return out

    def convert_robot(
        self,
        raw: Path,
        episode_indices: list[int] | None = None,
        static_phase_from_outcomes: bool = False,
        base_velocity: str = "command",
        task: str | None = None,
        name: str | None = None,
    ) -> Path:
        """Convert the recorded episodes of ``raw`` (only ``episode_indices``, when given); a sim recording's static
        episodes may take phase labels from its outcomes (``--convert.static_phase_from_outcomes``), the base
        velocity comes from the command or the odometry (``--convert.base_velocity``); into ``<work>/<name>``."""
        name = name or raw.name.removeprefix("raw_") + ("" if base_velocity == "command" else f"_{base_velocity}")
        out = self.work / name
        cmd = [str(BIN / "lerobot-emma-convert-robot"), f"--lerobot_root={raw}"]
        cmd += [f"--lerobot_repo_id=local/emma_sim_{raw.name.removeprefix('raw_robot_')}"]
        cmd += [f"--output={out}", f"--repo_id=local/emma_{out.name}", f"--convert.task={task_text(task or self.task)}"]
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
        task: str | None = None,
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
            f"--env.task={task or self.task}",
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

    def outcomes(self, evaluation: Path, first_seed: int, task: str | None = None) -> list[dict]:
        """How each episode of an evaluation ended (:func:`lerobot_emma.report.episode_outcomes`)."""
        info = load_json(evaluation / "eval_info.json")
        stages = make_task(task or self.task).stages
        return episode_outcomes(info, evaluation.with_suffix(".log").read_text(), first_seed, stages)


def dataset_minutes(root: Path) -> float:
    """Minutes of demonstration in the converted dataset at ``root`` (its frames at its rate)."""
    info = lerobot_dataset_info(root)
    return info["total_frames"] / info["fps"] / 60


def setting_suffix(eval_flags: tuple[str, ...]) -> str:
    """An evaluation folder's suffix for an inference setting: '' for the checkpoint's own, '_phase_switch_wait', ..."""
    return "".join("_" + f.removeprefix("--policy.").replace("=", "_").replace(".", "_") for f in eval_flags)


def evaluation_name(variant: str, seeds: str, checkpoint: Path, eval_flags: tuple[str, ...]) -> str:
    """``Pipeline.evaluate``'s name of a checkpoint's evaluation on the ``val`` or ``test`` seeds under a setting."""
    return f"{variant}_{seeds}/{checkpoint.parent.name}{setting_suffix(eval_flags)}"


def evaluated_as(pipe: Pipeline, name: str, task: str | None) -> str:
    """The name a training's evaluations go under: its own, with the task appended when it is not the pipeline's."""
    return name if task in (None, pipe.task) else f"{name}_{task}"


def learn_variant(
    pipe: Pipeline,
    name: str,
    dataset: Path,
    training_data: str,
    extra: tuple[str, ...],
    seeds: SeedPlan,
    settings: tuple[tuple[str, ...], ...],
    task: str | None = None,
) -> VariantResult:
    """Train ``name`` on ``dataset`` with ``extra`` flags, validate every checkpoint under every inference setting
    (``lerobot-eval`` flags), test the chosen pair once; evaluated on ``task`` (default: the pipeline's)."""
    pipe.train(name, dataset, extra)
    evaluated = evaluated_as(pipe, name, task)
    checkpoints = pipe.checkpoints(name)
    expected = pipe.scale.checkpoints
    if len(checkpoints) != expected:
        raise SystemExit(
            f"error: {pipe.work / f'train_{name}'} holds {len(checkpoints)} checkpoints, expected {expected}"
        )
    val, test = seeds.validation, seeds.test
    validation, scores = {}, []
    for step, checkpoint in checkpoints.items():
        for flags in settings:
            folder = pipe.evaluate(
                evaluation_name(evaluated, "val", checkpoint, flags),
                checkpoint,
                flags,
                seed=val.start,
                episodes=len(val),
                title=f"validate {evaluated} step {' '.join((str(step), *flags))} with lerobot-eval "
                f"(seeds {val.start}..{val[-1]})",
                task=task,
            )
            outcomes = validation[step, flags] = pipe.outcomes(folder, val.start, task)
            reached = [o["stages_reached"] for o in outcomes]
            successes = sum(o["result"] == "success" for o in outcomes)
            scores.append(CheckpointScore(step, successes, len(reached), float(np.mean(reached)), flags))
    chosen = choose_checkpoint(scores)
    checkpoint = checkpoints[chosen.step]
    folder = pipe.evaluate(
        evaluation_name(evaluated, "test", checkpoint, chosen.eval_flags),
        checkpoint,
        chosen.eval_flags,
        seed=test.start,
        episodes=len(test),
        title=f"test {evaluated} step {' '.join((str(chosen.step), *chosen.eval_flags))} "
        f"with lerobot-eval (seeds {test.start}..{test[-1]})",
        task=task,
    )
    videos = sorted((folder / "videos").rglob("*.mp4"))
    logs = [path.read_text() for path in pipe.train_log_paths(name)]
    earlier = []  # this training's other test evaluations, from earlier runs of the command: reported too
    for step, path in checkpoints.items():
        for flags in settings:
            other = pipe.work / f"eval_{evaluation_name(evaluated, 'test', path, flags)}"
            if (step, flags) != (chosen.step, chosen.eval_flags) and (other / "eval_info.json").exists():
                earlier.append((step, flags, pipe.outcomes(other, test.start, task)))
    return VariantResult(
        name=name,
        training_data=training_data,
        train_flags=(*pipe.train_flags(), *extra),
        train_logs=logs,
        train_seconds=checkpoint_train_seconds(logs),
        validation=validation,
        chosen=chosen,
        checkpoint=checkpoint,
        test=pipe.outcomes(folder, test.start, task),
        test_held=held_commands(folder.with_suffix(".log").read_text()),
        test_video=videos[0] if videos else None,
        earlier_tests=earlier,
    )
