"""Schema episodes -> one LeRobotDataset v3: parallel workers, atomic output, optional hub push.

Each input (a recording folder, an HDF5 episode, an episode of a recorded dataset) is a :class:`Job`.
Workers (``num_workers`` processes) each convert one run of consecutive jobs into its own LeRobotDataset
under a hidden staging folder beside the output; LeRobot's ``aggregate_datasets`` (what
``lerobot-edit-dataset --operation.type=merge`` runs) then joins the parts in input order, so the episodes
do not depend on the number of workers. One part per worker, not per job: the merge rewrites the growing
output's parquet files once per part (60 one-episode parts of a 64-px image dataset: 15 minutes).
Only a complete dataset is swapped into place (:mod:`lerobot_emma.outputs`: an interrupted run, even
``kill -9``, never loses the previous dataset), and ``--overwrite`` replaces only a LeRobot dataset.

Videos are encoded while frames are produced (LeRobot's streaming-encoder interface with the
back-pressure and sampled statistics of :mod:`lerobot_emma.datasets.encoder`), so no frame is dropped.
``streaming=False`` selects LeRobot's default path instead (a PNG per frame, encoded at the end of the
episode): the baseline of ``benchmarks/bench_convert.py``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from lerobot_emma import schema
from lerobot_emma.datasets.episode import Episode
from lerobot_emma.outputs import (
    LEROBOT_DATASET,
    check_output,
    staging_for,
    swap_into_place,
)
from lerobot_emma.workers import exit_with_parent, split_consecutive

logger = logging.getLogger(__name__)

ENCODER_QUEUE = 64  # frames buffered per camera before the producer waits for the encoder


@dataclass(frozen=True)
class Job:
    """One episode to convert: ``build(*args)`` returns an :class:`Episode` (picklable for workers)."""

    build: Callable[..., Episode]
    args: tuple
    label: str


@dataclass
class WriteOptions:
    """How episodes are written: image size, fps, video codec, streaming encoding."""

    fps: int = schema.FPS
    image_shape: tuple[int, int, int] = schema.IMAGE_SHAPE
    waypoint_history: int = schema.WAYPOINT_HISTORY
    vcodec: str = "h264"  # any LeRobot codec; "libsvtav1" is lerobot-record's default
    streaming: bool = True
    encoder_threads: int | None = 1  # per camera stream (one encoder thread each); None: the codec decides
    use_videos: bool = True  # False: cameras as PNG frames inside the parquet files (LeRobot's ``image`` dtype)
    lossless: bool = False  # videos that decode to the frames as rendered (:data:`LOSSLESS_ENCODER`)

    def features(self) -> dict[str, dict]:
        return schema.emma_features(self.image_shape, self.waypoint_history, use_videos=self.use_videos)


class ConversionError(ValueError):
    """A conversion failed on its input; the message names the input and the problem."""


# Codec settings per codec: H.264 "veryfast" (default: ~3x less CPU than AV1 at the same file size for
# 224x224 frames), otherwise LeRobot's own defaults (libsvtav1: preset 12, crf 30). GOP 2 as LeRobot's.
CODEC_SETTINGS: dict[str, dict[str, Any]] = {"h264": {"preset": "veryfast", "crf": 23}}
# Lossless H.264 without chroma subsampling: at the CPU preset's 64 px, 4:2:0 chroma (32x32) and crf 23 blur every
# edge and bleed colour across the table's border, so training images would differ from the live camera's (a
# mean 6/255, up to 128/255 per pixel at 64 px); this decodes within the RGB <-> YUV rounding of the rendered frames.
LOSSLESS_ENCODER: dict[str, Any] = {"vcodec": "h264", "pix_fmt": "yuv444p", "crf": 0, "preset": "veryfast"}


def _encoder_config(options: WriteOptions):
    from lerobot.configs import RGBEncoderConfig

    if options.lossless:
        return RGBEncoderConfig(**LOSSLESS_ENCODER)
    return RGBEncoderConfig(vcodec=options.vcodec, **CODEC_SETTINGS.get(options.vcodec, {}))


def write_episode_dataset(episodes: Sequence[Episode], root: Path, repo_id: str, options: WriteOptions) -> int:
    """Write episodes into a new LeRobotDataset at ``root`` (must not exist); returns the frame count."""
    if options.streaming:
        from lerobot_emma.datasets.encoder import EmmaWriteDataset as DatasetClass
    else:  # LeRobot's default recording path: PNG per frame, encoded at the end of the episode
        from lerobot.datasets.lerobot_dataset import LeRobotDataset as DatasetClass

    dataset = DatasetClass.create(
        repo_id=repo_id,
        fps=options.fps,
        features=options.features(),
        root=root,
        robot_type=schema.ROBOT_TYPE,
        use_videos=options.use_videos,
        rgb_encoder=_encoder_config(options),
        streaming_encoding=options.streaming,
        encoder_queue_maxsize=ENCODER_QUEUE,
        encoder_threads=options.encoder_threads,
    )
    total = 0
    try:
        for episode in episodes:
            keys = list(episode.arrays)
            n = episode.num_frames
            count = 0
            for i, images in enumerate(episode.images()):
                if i >= n:
                    raise ConversionError(f"{episode.source}: more camera frames than the {n} labelled frames")
                frame = {key: episode.arrays[key][i] for key in keys}
                frame.update(images)
                frame["task"] = episode.task
                dataset.add_frame(frame)
                count += 1
            if count != n:
                raise ConversionError(f"{episode.source}: {count} camera frames for {n} labelled frames")
            dataset.save_episode()
            total += n
    except BaseException:
        with contextlib.suppress(Exception):  # the staging folder is discarded anyway; keep the first error
            dataset.finalize()
        raise
    dataset.finalize()
    return total


def _convert_part(
    jobs: Sequence[Job], root: Path, repo_id: str, options: WriteOptions, tick: Callable[[], Any] | None = None
) -> list[tuple[int, dict]]:
    """Consecutive jobs -> one dataset at ``root`` (an episode each, in order); (frames, info) per job.

    ``tick`` is called after each episode is saved (progress).
    """
    results: list[tuple[int, dict]] = []
    current: list[Job] = []

    def episodes() -> Iterator[Episode]:
        for job in jobs:
            current[:] = [job]
            episode = job.build(*job.args)
            if episode.info.get("fps", options.fps) != options.fps:
                raise ConversionError(
                    f"{episode.source}: converted at {episode.info['fps']} fps but the dataset is {options.fps} fps"
                )
            results.append((episode.num_frames, episode.info))
            yield episode
            if tick is not None:
                tick()

    try:
        write_episode_dataset(episodes(), root, repo_id, options)
    except ConversionError:
        raise
    except Exception as exc:
        label = current[0].label if current else str(root)
        message = str(exc)
        if label not in message:
            message = f"{label}: {message}"
        raise ConversionError(f"{type(exc).__name__}: {message}") from exc
    return results


_progress_queue = None  # a worker's queue to the parent's progress bar (set by _init_worker)


def _init_worker(queue, parent_pid: int) -> None:  # noqa: ANN001
    global _progress_queue
    _progress_queue = queue
    exit_with_parent(parent_pid)


def _convert_part_in_worker(jobs: Sequence[Job], root: Path, repo_id: str, options: WriteOptions):
    return _convert_part(jobs, root, repo_id, options, tick=lambda: _progress_queue.put(1))


def _worker_context(jobs: Sequence[Job]):
    """Worker start method: forkserver, which imports the converter modules once in a clean server process.

    Never plain fork: this process may run threads (encoders, decoders) whose locks a child would inherit held.
    """
    if "forkserver" not in get_all_start_methods():
        return get_context("spawn")
    context = get_context("forkserver")
    context.set_forkserver_preload(sorted({job.build.__module__ for job in jobs}))
    return context


def convert_jobs(
    jobs: Sequence[Job],
    output: str | Path,
    repo_id: str,
    options: WriteOptions,
    num_workers: int = 1,
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Convert every job into one dataset at ``output``, atomically; returns a summary."""
    output = Path(output).expanduser().resolve()
    if not jobs:
        raise ConversionError("nothing to convert: no input episodes")
    try:
        check_output(output, LEROBOT_DATASET, overwrite)
    except FileExistsError as exc:
        raise ConversionError(str(exc)) from None
    with staging_for(output) as staging:
        runs = split_consecutive(len(jobs), num_workers)
        parts = [staging / "parts" / f"{i:05d}" for i in range(len(runs))]
        (staging / "parts").mkdir()
        results: list[list[tuple[int, dict]]] = [[] for _ in runs]
        bar = tqdm(total=len(jobs), desc="episodes", unit="ep", disable=not progress)
        if len(runs) == 1:
            results[0] = _convert_part(jobs, parts[0], repo_id, options, tick=lambda: bar.update(1))
        else:
            context = _worker_context(jobs)
            queue = context.Queue()
            with ProcessPoolExecutor(
                max_workers=len(runs), mp_context=context, initializer=_init_worker, initargs=(queue, os.getpid())
            ) as pool:
                futures = {
                    pool.submit(_convert_part_in_worker, [jobs[j] for j in run], parts[i], repo_id, options): i
                    for i, run in enumerate(runs)
                }
                pending = set(futures)
                while pending:
                    finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    while not queue.empty():
                        bar.update(queue.get())
                    for future in finished:
                        results[futures[future]] = future.result()
            bar.update(len(jobs) - bar.n)  # ticks still in the queue
        bar.close()
        final = staging / "dataset"
        if len(parts) == 1:
            parts[0].rename(final)
        else:
            from lerobot.datasets.aggregate import aggregate_datasets

            aggregate_datasets([repo_id] * len(parts), repo_id, roots=parts, aggr_root=final)
        swap_into_place(final, output, staging)
    flat = [item for run in results for item in run]
    return {
        "output": str(output),
        "episodes": len(jobs),
        "frames": int(sum(frames for frames, _ in flat)),
        "episode_info": [info for _, info in flat],
    }


def push_to_hub(output: str | Path, repo_id: str, private: bool = False) -> None:
    """Upload a converted dataset with ``LeRobotDataset.push_to_hub``; a failure keeps the local copy."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    output = Path(output)
    try:
        LeRobotDataset(repo_id, root=output).push_to_hub(private=private)
    except Exception as exc:
        offline = os.environ.get("HF_HUB_OFFLINE", "0") not in ("0", "", "false", "False")
        hint = " (HF_HUB_OFFLINE is set)" if offline else " (no network or no Hugging Face login?)"
        raise ConversionError(
            f"push of {output} to the hub as {repo_id!r} failed{hint}: {type(exc).__name__}: {exc}. "
            f"The local dataset at {output} is complete and unchanged; push it later with "
            f"LeRobotDataset({repo_id!r}, root={str(output)!r}).push_to_hub()"
        ) from exc


@contextlib.contextmanager
def quiet_lerobot_logs():
    """Keep LeRobot's per-episode INFO logs out of a tqdm progress display."""
    logger_names = ("lerobot", "datasets")
    levels = {name: logging.getLogger(name).level for name in logger_names}
    for name in logger_names:
        logging.getLogger(name).setLevel(logging.WARNING)
    try:
        yield
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)
