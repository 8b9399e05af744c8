"""Record ``emma_sim`` + ``emma_expert`` demonstrations as fast as the simulation runs, in parallel processes.

The dataset is the one ``lerobot-record --robot.type=emma_sim --teleop.type=emma_expert`` writes for the same
``--robot.*``, ``--teleop.*`` and ``--dataset.*`` flags: the same robot and teleoperator classes, LeRobot's own
feature pipeline and default (identity) processors, ``LeRobotDataset.create`` with ``lerobot-record``'s arguments,
and per frame the robot's observation, the teleoperator's action and the task, in ``lerobot-record``'s order
(observe, ask the teleoperator, send, add the frame). Episode ``i`` is the scene of seed ``robot.seed + i``.

What differs is the clock. ``lerobot-record`` paces every frame to ``1 / fps`` of wall time and ``emma_sim``
starts its next scene after ``episode_time_s + reset_time_s`` of wall time. Here nothing sleeps: an episode is
:func:`episode_frames` control steps and the recorder starts the next scene itself (``EmmaSim.new_episode``),
so every episode starts on its freshly reset scene and no reset period is simulated.

Videos are encoded as ``lerobot-record`` encodes them: by default a PNG per frame, encoded when the episode is
saved. ``--dataset.streaming_encoding=true`` encodes while recording with the same codec settings, through the
converters' :class:`~lerobot_emma.datasets.encoder.EmmaWriteDataset`, which waits for the encoder where LeRobot's
streaming encoder (made for live cameras) would drop frames; its image statistics come from a frame subsample.

``num_workers`` worker processes each record a contiguous block of episodes into a dataset of their own; the
blocks are merged in episode order by LeRobot's :func:`~lerobot.datasets.aggregate.aggregate_datasets` inside a
staging folder beside ``dataset.root`` (the converters' convention, :mod:`lerobot_emma.datasets.writer`), which
is renamed into place only once complete.

How each episode ended (success, or its failure reason: the task's ``collision`` / ``dropped`` / ... or ``timeout``
when the episode time ran out first), how many frames it has and on which its task was done is written to
``meta/episode_outcomes.json`` (:mod:`lerobot_emma.datasets.outcomes`), so that a pipeline can keep only the
successful demonstrations (``lerobot-emma-convert-robot --episode_indices``) and label static phases by it.

``--stop_after_done_s=S`` ends an episode ``S`` seconds after its task is done (success or failure), as an operator
ends a ``lerobot-record`` episode early once the task is complete; its frames are the first ones of the full-length
episode. Without it every episode lasts ``episode_time_s``, as under ``lerobot-record``. What an expert does after
the task is done (retreating to the ready pose it started from) is not a behaviour to imitate: those frames look
like an episode's first ones to the policy, with the opposite motion to follow.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from lerobot.configs.dataset import DatasetRecordConfig
from lerobot.datasets import (
    LeRobotDataset,
    LeRobotDatasetMetadata,
    VideoEncodingManager,
    aggregate_pipeline_dataset_features,
    create_initial_features,
)
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.processor import make_default_processors
from lerobot.robots import RobotConfig
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.utils.constants import ACTION, HF_LEROBOT_HOME, OBS_STR
from lerobot.utils.feature_utils import build_dataset_frame, combine_feature_dicts

from lerobot_emma.datasets.outcomes import OUTCOMES_FILE
from lerobot_emma.outputs import staging_for, swap_into_place
from lerobot_emma.robots.emma_sim import EmmaSim, EmmaSimConfig
from lerobot_emma.teleoperators.emma_expert import EmmaExpert, EmmaExpertConfig
from lerobot_emma.workers import exit_with_parent, split_consecutive

__all__ = [
    "RecordingSummary",
    "SimRecordConfig",
    "episode_frames",
    "episode_outcome",
    "record_episodes",
    "record_sim",
    "recording_features",
]

logger = logging.getLogger(__name__)


@dataclass
class SimRecordConfig:
    """``lerobot-record``'s robot, teleoperator and dataset options (``emma_sim`` only) plus the process count."""

    robot: RobotConfig = field(default_factory=EmmaSimConfig)  # --robot.type=emma_sim
    teleop: TeleoperatorConfig = field(default_factory=EmmaExpertConfig)  # --teleop.type=emma_expert
    dataset: DatasetRecordConfig = field(default_factory=DatasetRecordConfig)
    num_workers: int = 2  # processes recording episodes in parallel (one per core; at most one per episode)
    stop_after_done_s: float | None = None  # end an episode this long after its task is done (None: episode_time_s)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, EmmaSimConfig):
            raise ValueError(
                f"--robot.type={self.robot.type}: the sim recorder drives --robot.type=emma_sim only "
                "(record hardware with lerobot-record)"
            )
        if not isinstance(self.teleop, EmmaExpertConfig):
            raise ValueError(f"--teleop.type={self.teleop.type}: the sim recorder needs --teleop.type=emma_expert")
        if self.teleop.sim_id != self.robot.sim_id:
            raise ValueError(f"--teleop.sim_id={self.teleop.sim_id!r} must equal --robot.sim_id={self.robot.sim_id!r}")
        if not self.dataset.repo_id:
            raise ValueError("--dataset.repo_id is required (e.g. local/emma_sim_static)")
        if self.dataset.num_episodes < 1 or self.dataset.episode_time_s <= 0:
            raise ValueError("--dataset.num_episodes must be >= 1 and --dataset.episode_time_s > 0")
        if self.num_workers < 1:
            raise ValueError(f"--num_workers must be >= 1, got {self.num_workers}")
        if self.stop_after_done_s is not None and self.stop_after_done_s < 0:
            raise ValueError(f"--stop_after_done_s must be >= 0 or unset, got {self.stop_after_done_s}")


@dataclass(frozen=True)
class RecordingSummary:
    """Where a recording went and how fast it was made."""

    root: Path
    episodes: int
    fps: int
    wall_s: float
    outcomes: tuple[dict, ...] = ()  # per episode, in order: see episode_outcome

    @property
    def successes(self) -> int:
        """Episodes the expert completed."""
        return sum(o["success"] for o in self.outcomes)

    @property
    def frames(self) -> int:
        """Frames recorded, over all episodes."""
        return sum(o["frames"] for o in self.outcomes)

    @property
    def realtime_factor(self) -> float:
        """Seconds of demonstration recorded per second of wall time."""
        return self.frames / self.fps / self.wall_s


def episode_frames(episode_time_s: float, fps: int) -> int:
    """Frames ``lerobot-record`` records per episode: one per control period begun before ``episode_time_s``."""
    return max(1, math.ceil(episode_time_s * fps - 1e-9))


def recording_features(robot: EmmaSim, use_videos: bool) -> dict[str, dict]:
    """The dataset features ``lerobot-record`` derives from ``robot`` through its default processors."""
    teleop_action_processor, _, robot_observation_processor = make_default_processors()
    return combine_feature_dicts(
        aggregate_pipeline_dataset_features(
            pipeline=teleop_action_processor,
            initial_features=create_initial_features(action=robot.action_features),
            use_videos=use_videos,
        ),
        aggregate_pipeline_dataset_features(
            pipeline=robot_observation_processor,
            initial_features=create_initial_features(observation=robot.observation_features),
            use_videos=use_videos,
        ),
    )


def _create_dataset(dataset: DatasetRecordConfig, robot: EmmaSim, root: Path) -> LeRobotDataset:
    """An empty dataset at ``root``, created with the arguments ``lerobot-record`` passes."""
    dataset_class: type[LeRobotDataset] = LeRobotDataset
    if dataset.streaming_encoding and dataset.video:  # back-pressure instead of LeRobot's dropped frames
        from lerobot_emma.datasets.encoder import EmmaWriteDataset

        dataset_class = EmmaWriteDataset
    return dataset_class.create(
        dataset.repo_id,
        dataset.fps,
        root=root,
        robot_type=robot.name,
        features=recording_features(robot, dataset.video),
        use_videos=dataset.video,
        image_writer_processes=dataset.num_image_writer_processes,
        image_writer_threads=dataset.num_image_writer_threads_per_camera * len(robot.cameras),
        batch_encoding_size=dataset.video_encoding_batch_size,
        rgb_encoder=dataset.rgb_encoder,
        depth_encoder=dataset.depth_encoder,
        encoder_threads=dataset.encoder_threads,
        streaming_encoding=dataset.streaming_encoding,
        encoder_queue_maxsize=dataset.encoder_queue_maxsize,
    )


def episode_outcome(info: dict, index: int, seed: int, frames: int, done_frame: int | None = None) -> dict:
    """How an episode ended, from the env's ``info``: success, stages reached, the failure (or ``timeout``), length,
    and ``done_frame``, the number of frames up to the one on which the task was done (None: never done)."""
    success = bool(info["is_success"])
    failure = info["failure"] or ("" if success else "timeout")
    return {
        "episode_index": index,
        "seed": seed,
        "success": success,
        "stages_reached": int(info["stages_reached"]),
        "failure": failure,
        "frames": frames,
        "done_frame": done_frame,
    }


def _task_done(info: dict) -> bool:
    return bool(info["is_success"]) or bool(info["failure"])


def record_episodes(cfg: SimRecordConfig, episodes: range, root: Path) -> list[dict]:
    """Record ``episodes`` (episode ``i`` on seed ``robot.seed + i``) into a new dataset at ``root``; their outcomes."""
    robot = EmmaSim(replace(cfg.robot, seed=cfg.robot.seed + episodes.start, wall_clock_episodes=False))
    teleop = EmmaExpert(cfg.teleop)
    teleop_action_processor, robot_action_processor, robot_observation_processor = make_default_processors()
    dataset = _create_dataset(cfg.dataset, robot, root)
    n_frames = episode_frames(cfg.dataset.episode_time_s, cfg.dataset.fps)
    after_done = None if cfg.stop_after_done_s is None else round(cfg.stop_after_done_s * cfg.dataset.fps)
    outcomes = []
    try:
        with VideoEncodingManager(dataset):
            teleop.connect()
            robot.connect()  # starts the first episode
            for k, index in enumerate(episodes):
                if k > 0:
                    robot.new_episode()
                frames, done_at = 0, None
                while frames < n_frames and (done_at is None or after_done is None or frames - done_at < after_done):
                    # lerobot-record's record_loop, without its sleep
                    obs = robot.get_observation()
                    observation_frame = build_dataset_frame(
                        dataset.features, robot_observation_processor(obs), prefix=OBS_STR
                    )
                    action = teleop_action_processor((teleop.get_action(), obs))
                    robot.send_action(robot_action_processor((action, obs)))
                    action_frame = build_dataset_frame(dataset.features, action, prefix=ACTION)
                    dataset.add_frame({**observation_frame, **action_frame, "task": cfg.dataset.single_task})
                    frames += 1
                    if done_at is None and _task_done(robot.info):
                        done_at = frames
                dataset.save_episode()
                outcomes.append(episode_outcome(robot.info, index, cfg.robot.seed + index, frames, done_at))
                logger.info(
                    "sim recorder: episode %d (seed %d) recorded: %s",
                    index,
                    cfg.robot.seed + index,
                    outcomes[-1]["failure"] or "success",
                )
    finally:
        if robot.is_connected:
            robot.disconnect()
        if teleop.is_connected:
            teleop.disconnect()
    return outcomes


def _worker(cfg: SimRecordConfig, episodes: range, root: Path, parent_pid: int) -> None:
    """Worker-process entry: one software-rendering thread (the workers already fill the cores), logging, record."""
    from lerobot.utils.utils import init_logging

    exit_with_parent(parent_pid)  # never outlive a killed recorder (its staging folder is removed)
    os.environ.setdefault("LP_NUM_THREADS", "1")
    # The worker inherits our start method; LeRobot's per-episode video-encoding pool would then start fresh
    # interpreters (seconds of imports per camera and episode). Fork them, as under lerobot-record.
    multiprocessing.set_start_method("fork", force=True)
    init_logging()
    outcomes = record_episodes(cfg, episodes, root)
    _outcomes_path(root).write_text(json.dumps(outcomes))


def _outcomes_path(part: Path) -> Path:
    """Where a worker leaves its block's outcomes for the parent (beside its part dataset, in the staging folder)."""
    return part.with_name(f"{part.name}_outcomes.json")


def _record_blocks(cfg: SimRecordConfig, blocks: list[range], parts: list[Path]) -> list[dict]:
    """Record each block of episodes into its part dataset, in parallel processes when there are several."""
    if len(blocks) == 1:
        return record_episodes(cfg, blocks[0], parts[0])
    # spawn, not fork: fork would copy this process's threads' locks, and each worker builds its own EGL context.
    # (Workers stay our children, so their CPU time counts in this process's resource usage.)
    context = multiprocessing.get_context("spawn")
    workers = {
        context.Process(target=_worker, args=(cfg, block, part, os.getpid()), name=f"sim-recorder-{w}"): block
        for w, (block, part) in enumerate(zip(blocks, parts, strict=True))
    }
    try:
        for worker in workers:
            worker.start()
        pending = set(workers)
        while pending:
            ready = multiprocessing.connection.wait([w.sentinel for w in pending])
            for worker in [w for w in pending if w.sentinel in ready]:
                worker.join()
                pending.discard(worker)
                if worker.exitcode != 0:
                    block = workers[worker]
                    raise RuntimeError(
                        f"{worker.name} (episodes {block.start}..{block.stop - 1}) exited with code {worker.exitcode}"
                    )
    finally:
        for worker in workers:
            if worker.is_alive():
                worker.terminate()
            worker.join()
    return [o for part in parts for o in json.loads(_outcomes_path(part).read_text())]


def record_sim(cfg: SimRecordConfig) -> RecordingSummary:
    """Record ``cfg.dataset.num_episodes`` episodes into a new LeRobotDataset at ``cfg.dataset.root``."""
    start = time.perf_counter()
    dataset = replace(cfg.dataset)
    dataset.stamp_repo_id()  # as lerobot-record does (a no-op with --dataset.no_stamp=true)
    cfg = replace(cfg, dataset=dataset)
    root = Path(dataset.root) if dataset.root is not None else HF_LEROBOT_HOME / dataset.repo_id
    root = root.expanduser().resolve()
    if root.exists():
        raise FileExistsError(f"{root} already exists: the sim recorder writes a new dataset (pick another root)")
    with staging_for(root) as staging:
        blocks = split_consecutive(dataset.num_episodes, cfg.num_workers)
        parts = [staging / f"part_{w:03d}" for w in range(len(blocks))]
        outcomes = _record_blocks(cfg, blocks, parts)
        merged = parts[0]
        if len(parts) > 1:
            merged = staging / "merged"
            aggregate_datasets([dataset.repo_id] * len(parts), dataset.repo_id, roots=parts, aggr_root=merged)
        total = LeRobotDatasetMetadata(dataset.repo_id, root=merged).total_episodes
        if total != dataset.num_episodes:
            raise RuntimeError(f"{merged}: {total} episodes merged, {dataset.num_episodes} recorded")
        (merged / OUTCOMES_FILE).write_text(json.dumps(outcomes, indent=1))
        swap_into_place(merged, root, staging)
    wall_s = time.perf_counter() - start
    summary = RecordingSummary(root, dataset.num_episodes, dataset.fps, wall_s, tuple(outcomes))
    if dataset.push_to_hub:
        LeRobotDataset(dataset.repo_id, root=root).push_to_hub(tags=dataset.tags, private=dataset.private)
    return summary
