"""The rig's ego camera emulates an adult's hand-eye configuration (paper Sec. III) on ``handover_wine``.

The policy's navigation head reads the ego image the person's head camera gave it in training: at the pick the robot
must see the table from about where the person's eyes were, or it plans what the person did later (run 14).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lerobot_emma.envs import tasks
from lerobot_emma.envs.env import EmmaEnv
from lerobot_emma.human_sim import HumanDemoConfig
from lerobot_emma.human_sim.body import human_scene_xml
from lerobot_emma.human_sim.motion import SceneContext, motion_script
from lerobot_emma.human_sim.motions.handover_wine import GLASS

SEEDS = (0, 1, 2)


def _person_eye_to_glass(seed: int) -> float:
    """Median ground distance from the simulated person's eyes to the glass during their pick."""
    cfg = HumanDemoConfig()
    layout = tasks.make_task("handover_wine").sample_layout(np.random.default_rng(seed))
    model = mujoco.MjModel.from_xml_string(human_scene_xml(layout, cfg.camera))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    motion = motion_script("handover_wine").from_scene(
        SceneContext("handover_wine", layout, model, data, cfg, np.random.default_rng([seed, 0x5A11]))
    )
    pick = next(s for s in motion.segments if s.name == "pick_glass")
    eye = motion.state(np.linspace(pick.start, pick.end, 20)).eye
    return float(np.median(np.linalg.norm(eye[:, :2] - data.xpos[model.body(GLASS).id][:2], axis=1)))


@pytest.fixture(scope="module")
def robot_camera_to_glass() -> list[float]:
    """Ground distance from the robot's ego camera to the glass at each seed's reset (where it picks)."""
    env = EmmaEnv("handover_wine", image_size=16)
    out = []
    for seed in SEEDS:
        env.reset(seed=seed)
        model, data = env.sim.model, env.sim.data
        camera, glass = data.cam_xpos[model.camera("ego").id], data.xpos[model.body(GLASS).id]
        out.append(float(np.linalg.norm(camera[:2] - glass[:2])))
    env.close()
    return out


def test_robot_sees_the_glass_from_about_where_the_person_did(robot_camera_to_glass: list[float]) -> None:
    person = [_person_eye_to_glass(seed) for seed in SEEDS]
    assert all(0.3 < d < 0.45 for d in person), person  # an adult reaching a glass on a table
    # The arms reach farther than a person's, so the base stands farther back; the camera mount, ahead of the arm
    # mounts as eyes are ahead of the neck, takes back all but about 0.1 m (behind them: 0.27 m, runs 1-14).
    gap = np.subtract(robot_camera_to_glass, person)
    assert np.all((gap > 0) & (gap < 0.15)), gap
