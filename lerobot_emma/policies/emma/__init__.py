"""The EMMA policy: configuration (registered as ``emma``; ``emma_separate``, the two-model ablation), model and
processors, LeRobot's policy layout.

Only the configuration is imported here (cheap, registers the CLI choice); LeRobot imports
``modeling_emma`` and ``processor_emma`` by naming convention when it builds the policy.
"""

from .configuration_emma import EmmaConfig, EmmaSeparateConfig

__all__ = ["EmmaConfig", "EmmaSeparateConfig"]
