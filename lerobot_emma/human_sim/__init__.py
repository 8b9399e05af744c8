"""The simulated person: performs a task as a human would and records it as a real-format Aria recording.

Why: EMMA learns from human egocentric data. The simulated person produces that data in simulation, in
exactly the files a real Aria recording has (MPS trajectory and hand tracking, exported RGB video with
device timestamps, camera calibration; written by :mod:`lerobot_emma.aria.writers`), so it goes through the
same readers and converter as real recordings, with ground truth that real data lacks.

The scene is the robot task's own (seeded layout of :mod:`lerobot_emma.envs.tasks`) without the robot.
Modules, one job each:

* :mod:`.config`     :class:`HumanDemoConfig`, the person's and the recording's settings
* :mod:`.camera`     the glasses' RGB camera: upright pinhole, or Aria-like fisheye stored rotated
* :mod:`.body`       the demonstrator in MJCF (mocap head camera and hands) in the task scene
* :mod:`.motion`     keyframed channels -> the person at any time; the registry of motion scripts
* :mod:`.locomotion` routes around tables, walks and turns in place (keyframe helpers for scripts)
* :mod:`.motions`    one motion script per task (``handover_wine``, ...): the extension point for new tasks
* :mod:`.render`     the ego video, rendered with MuJoCo
* :mod:`.recorder`   :func:`record_episode`: one recording folder (atomically) + ``ground_truth.json``
"""

from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.motion import motion_tasks
from lerobot_emma.human_sim.recorder import GROUND_TRUTH, EpisodeInfo, ground_truth_phases, record_episode

HUMAN_TASKS: tuple[str, ...] = motion_tasks()  # every task with a registered motion script

__all__ = [
    "GROUND_TRUTH",
    "HUMAN_TASKS",
    "EpisodeInfo",
    "HumanDemoConfig",
    "ground_truth_phases",
    "motion_tasks",
    "record_episode",
]
