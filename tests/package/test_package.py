"""The package as LeRobot and a new user see it: discoverable distribution, entry points, registrations."""

import importlib.metadata


def test_distribution_is_discovered_by_lerobot() -> None:
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.configs import EnvConfig
    from lerobot.robots.config import RobotConfig
    from lerobot.teleoperators.config import TeleoperatorConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    dist = importlib.metadata.distribution("lerobot_policy_emma")
    assert dist.metadata["Name"] == "lerobot_policy_emma"  # underscores: LeRobot's prefix match needs them
    scripts = {ep.name: ep for ep in dist.entry_points if ep.group == "console_scripts"}
    assert set(scripts) == {
        "lerobot-emma-retarget",
        "lerobot-emma-convert-human",
        "lerobot-emma-convert-robot",
        "lerobot-emma-record-human",
        "lerobot-emma-record-sim",
        "lerobot-emma-resize-dataset",
        "lerobot-emma-merge",
        "lerobot-emma-demo",
        "lerobot-emma-experiment",
    }
    for name, entry_point in scripts.items():
        assert callable(entry_point.load()), name  # each script's module imports and names a function
    register_third_party_plugins()  # imports every lerobot_policy_* distribution; must not raise
    assert "emma" in PreTrainedConfig.get_known_choices()
    assert "emma" in EnvConfig.get_known_choices()
    assert {"emma", "emma_sim"} <= set(RobotConfig.get_known_choices())
    assert "emma_expert" in TeleoperatorConfig.get_known_choices()
