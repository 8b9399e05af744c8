"""``--robot.type=emma_sim``: the EMMA robot in the MuJoCo simulation, with the hardware ``emma`` features."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.robots import RobotConfig

from lerobot_emma import schema

__all__ = ["EmmaSimConfig"]


@RobotConfig.register_subclass("emma_sim")
@dataclass
class EmmaSimConfig(RobotConfig):
    """Task scene, seeds and episode timing of the simulated EMMA robot.

    ``lerobot-record`` never tells a robot that an episode starts, so the simulated robot resets its scene
    (next seed) on ``connect()`` and at the first observation after ``episode_time_s + reset_time_s`` of
    wall time since its episode's first observation: pass the same values as ``--dataset.episode_time_s`` and
    ``--dataset.reset_time_s`` and every recorded episode starts on a fresh scene (with a reset time, one at least
    as long as saving an episode takes). A recorder that starts
    episodes itself (``lerobot-emma-record-sim``, by step count) sets ``wall_clock_episodes=False`` and calls
    :meth:`~lerobot_emma.robots.emma_sim.EmmaSim.new_episode`.
    """

    task: str = "handover_wine"  # handover_wine | handover_wine_scene_gen | table_service | push_chair
    static: bool = False  # the task's arm-only segments, one per seed (base still)
    seed: int = 0  # episode k uses seed + k
    image_size: int = schema.IMAGE_SHAPE[0]
    fps: int = schema.FPS
    episode_time_s: float = 60.0  # = --dataset.episode_time_s
    reset_time_s: float = 60.0  # = --dataset.reset_time_s
    wall_clock_episodes: bool = True  # next episode after episode_time_s + reset_time_s of wall time
    sim_id: str = "emma_sim"  # the emma_expert teleoperator drives the sim registered under this id
    # DART-style demonstrations (Laskey et al. 2017): the arm joint targets the robot executes get temporally
    # correlated Gaussian noise of this standard deviation (rad; grippers and base untouched), while lerobot-record
    # and the sim recorder store the teleoperator's own command. The data then holds states off the nominal path
    # labelled with the way back to it, against compounding errors of a cloned policy. 0: off.
    joint_noise_rad: float = 0.0
    joint_noise_time_s: float = 0.5  # correlation time of the noise (an Ornstein-Uhlenbeck process)
    # Uniform half ranges (m forward, m left, rad) of where each episode's base starts from the scene's start pose, as
    # a teleoperator parks the robot a little differently each time; a seed draws the same start. 0: the pose itself.
    base_start_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        from lerobot_emma.envs.tasks import TASKS

        if self.task not in TASKS:
            raise ValueError(f"--robot.task={self.task!r} is not an EMMA task; choose one of {sorted(TASKS)}")
        if self.episode_time_s <= 0 or self.reset_time_s < 0:
            raise ValueError("--robot.episode_time_s must be > 0 and --robot.reset_time_s >= 0")
        if self.joint_noise_rad < 0 or self.joint_noise_time_s <= 0:
            raise ValueError("--robot.joint_noise_rad must be >= 0 and --robot.joint_noise_time_s > 0")
        if len(self.base_start_noise) != 3 or not all(0.0 <= v <= 0.3 for v in self.base_start_noise):
            raise ValueError(f"--robot.base_start_noise must be 3 values in [0, 0.3], got {self.base_start_noise}")
