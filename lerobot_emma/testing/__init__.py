"""Fake inputs in the real file formats, for the tests and the benchmarks (the library never imports this).

One place both import, so that what a test checks is what a benchmark measures:

* :mod:`.aria`   fake Aria recording folders (MPS CSVs, ``calibration.json``, exported RGB video), written
  through :mod:`lerobot_emma.aria.writers`, or the real MPS sample linked in with a synthesized video
* :mod:`.aloha`  ALOHA act-plus-plus HDF5 episodes, raw or JPEG-compressed
* :mod:`.paths`  human-like and unicycle-feasible ground-plane paths with known structure
* :mod:`.images` textured test frames
"""

from lerobot_emma.testing.aloha import write_aloha_hdf5
from lerobot_emma.testing.aria import (
    T_DEVICE_CAMERA_FORWARD,
    fisheye_dot_frame,
    rotating_head_recording,
    sample_recording,
    walking_recording,
    yaw_pose,
)
from lerobot_emma.testing.images import pattern_frame
from lerobot_emma.testing.paths import feasible_unicycle_path, omnidirectional_human_path

__all__ = [
    "T_DEVICE_CAMERA_FORWARD",
    "feasible_unicycle_path",
    "fisheye_dot_frame",
    "omnidirectional_human_path",
    "pattern_frame",
    "rotating_head_recording",
    "sample_recording",
    "walking_recording",
    "write_aloha_hdf5",
    "yaw_pose",
]
