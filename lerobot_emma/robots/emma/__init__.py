"""The ``emma`` hardware robot: Aria head camera, 2x ViperX 300s, AgileX TRACER base (``--robot.type=emma``).

Importing this package registers ``--robot.type=emma`` and the ``aria`` camera type with LeRobot; it imports
only their configurations, which need no hardware SDK. LeRobot finds the device classes by name when it
builds them (``EmmaRobot`` in :mod:`.emma`, ``AriaCamera`` in :mod:`.aria_camera`); import them from there.
"""

from lerobot_emma.robots.emma.config_aria_camera import AriaCameraConfig
from lerobot_emma.robots.emma.config_emma import EmmaRobotConfig

__all__ = ["AriaCameraConfig", "EmmaRobotConfig"]
