"""The training-resolution copy of a dataset returns what LeRobot's decoder returns after the policy's resize."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_emma import schema
from lerobot_emma.datasets.resize import resize_dataset
from lerobot_emma.images import resize_to_height
from lerobot_emma.lerobot_compat import use_column_queries
from tests.policy.tiny import N_FRAMES, REPO_ID, build_tiny_dataset

HEIGHT = 32


@pytest.fixture(scope="module")
def video_and_resized(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The tiny human + robot dataset with videos, and its copy at ``HEIGHT`` px as images (two workers)."""
    root = tmp_path_factory.mktemp("resize")
    source, _ = build_tiny_dataset(root / "video", use_videos=True)
    summary = resize_dataset(source, REPO_ID, root / "small", "test/small", HEIGHT, num_workers=2)
    assert summary == {**summary, "episodes": 2, "frames": 2 * N_FRAMES}
    return source, root / "small"


def test_resized_frames_equal_lerobots_decoded_frames_after_the_policy_resize(video_and_resized) -> None:
    source, small = video_and_resized
    original, resized = LeRobotDataset(REPO_ID, root=source), LeRobotDataset("test/small", root=small)
    assert resized.meta.features[schema.OBS_IMAGE_EGO]["dtype"] == "image"
    assert tuple(resized.meta.features[schema.OBS_IMAGE_EGO]["shape"]) == (HEIGHT, HEIGHT, 3)
    assert (resized.meta.fps, resized.meta.robot_type) == (original.meta.fps, original.meta.robot_type)
    for index in (0, 7, N_FRAMES - 1, N_FRAMES, 2 * N_FRAMES - 1):  # both episodes, their ends included
        a, b = original[index], resized[index]
        for key in schema.IMAGE_KEYS:
            expected = resize_to_height(a[key], HEIGHT)
            assert b[key].shape == expected.shape
            # the only difference is the rounding to uint8 when the copy was stored
            assert float((b[key] - expected).abs().max()) <= 0.5 / 255 + 1e-6, (index, key)
            torch.testing.assert_close(resize_to_height(b[key], HEIGHT), b[key], rtol=0, atol=0)  # policy: identity
        for key in (schema.OBS_STATE, schema.OBS_EE_POS, schema.OBS_WAYPOINTS, schema.OBS_VALID, schema.ACTION):
            torch.testing.assert_close(b[key], a[key], rtol=0, atol=0)
        assert b["task"] == a["task"] and int(b["episode_index"]) == int(a["episode_index"])


def test_column_queries_return_lerobots_chunks(video_and_resized) -> None:
    """``use_column_queries`` reads only the queried column; the chunks and padding are LeRobot's own."""
    _, small = video_and_resized
    delta = {schema.ACTION: [i / schema.FPS for i in range(9)]}
    use_column_queries()
    patched = DatasetReader._query_hf_dataset
    original = patched.__wrapped__
    dataset = LeRobotDataset("test/small", root=small, delta_timestamps=delta)
    for index in (0, N_FRAMES - 3, N_FRAMES + 5):
        fast = dataset[index]
        DatasetReader._query_hf_dataset = original
        try:
            slow = dataset[index]
        finally:
            DatasetReader._query_hf_dataset = patched
        assert fast[schema.ACTION].shape == (9, len(schema.ACTION_NAMES))
        torch.testing.assert_close(fast[schema.ACTION], slow[schema.ACTION], rtol=0, atol=0)
        assert torch.equal(fast["action_is_pad"], slow["action_is_pad"])
    assert bool(dataset[N_FRAMES - 3]["action_is_pad"][-1])  # chunks stop at the episode's end


def test_resize_refuses_a_dataset_that_is_not_emma(tmp_path: Path) -> None:
    features = {"observation.state": {"dtype": "float32", "shape": (2,), "names": ["a", "b"]}}
    other = LeRobotDataset.create("test/other", fps=30, features=features, root=tmp_path / "other", use_videos=False)
    other.add_frame({"observation.state": np.zeros(2, np.float32), "task": "t"})
    other.save_episode()
    other.finalize()
    with pytest.raises(ValueError, match="not an EMMA dataset"):
        resize_dataset(tmp_path / "other", "test/other", tmp_path / "out", "test/out", HEIGHT)
    assert not (tmp_path / "out").exists()
