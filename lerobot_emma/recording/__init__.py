"""Recorders that drive LeRobot robots and teleoperators outside ``lerobot-record``'s real-time loop."""

from lerobot_emma.recording.sim_recorder import RecordingSummary, SimRecordConfig, episode_frames, record_sim

__all__ = ["RecordingSummary", "SimRecordConfig", "episode_frames", "record_sim"]
