"""EMMA policy: frames at t, per-source statistics, co-training masks, overfitting, phase-aware commands."""

from __future__ import annotations

import copy
import gc
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy, make_pre_post_processors

from lerobot_emma import robot_observation, schema
from lerobot_emma.geometry import se2_relative
from lerobot_emma.phase_control import modulate_navigation
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import HEADS, EmmaPolicy, decode_commands
from lerobot_emma.policies.emma.processor_emma import (
    DECODE_MEAN,
    DECODE_STD,
    RAW_STATE,
    EmmaSplitRobotStateStep,
    clamp_robot_command,
)
from lerobot_emma.policies.emma.stats import compute_source_stats, resolve_source_stats
from lerobot_emma.policies.emma.targets import build_targets, express_action_chunk_torch
from tests.policy.tiny import N_FRAMES, REPO_ID, tiny_config

S = schema.ACTION_SLICES


def make_all(root: Path, config: EmmaConfig):
    meta = LeRobotDatasetMetadata(REPO_ID, root=root)
    torch.manual_seed(0)
    policy = make_policy(config, ds_meta=meta)
    pre, post = make_pre_post_processors(config, dataset_stats=meta.stats)
    delta = {"action": [i / schema.FPS for i in config.action_delta_indices]}
    dataset = LeRobotDataset(REPO_ID, root=root, delta_timestamps=delta)
    return policy, pre, post, dataset


def collate(dataset, indices):
    return torch.utils.data.default_collate([dataset[i] for i in indices])


# ------------------------------------------------------------------------------------ frames at t
def test_express_matches_numpy_reference():
    rng = np.random.default_rng(3)
    for _ in range(5):
        action = rng.normal(size=(6, len(schema.ACTION_NAMES))) * 3
        action[:, S["base_pose"].start + 2] += rng.uniform(-20, 20)  # unwrapped world headings
        quat = rng.normal(size=4)
        camera = np.concatenate([rng.normal(size=3) * 5, quat / np.linalg.norm(quat)])
        base = np.array([*rng.normal(size=2) * 5, rng.uniform(-10, 10)])
        ref = schema.express_action_chunk(action, camera, base)
        got = express_action_chunk_torch(
            torch.from_numpy(action)[None], torch.from_numpy(camera)[None], torch.from_numpy(base)[None]
        )[0].numpy()
        np.testing.assert_allclose(got[:, S["joints"]], ref.joints, atol=1e-9)
        np.testing.assert_allclose(got[:, S["ee_world"]], ref.ee_camera, atol=1e-9)
        np.testing.assert_allclose(got[:, S["base_pose"]], ref.base_relative, atol=1e-9)
        np.testing.assert_allclose(got[:, S["phase"]][:, 0], ref.phase)
        np.testing.assert_allclose(got[:, S["valid"]], ref.valid)


def test_build_targets_frame_offsets_and_padding():
    rng = np.random.default_rng(4)
    k = 5
    action = rng.normal(size=(1, k + 1, len(schema.ACTION_NAMES)))
    action[..., S["valid"]] = 1.0
    camera = np.array([[0.3, -0.2, 1.5, 0, 0, 0, 1.0]])
    base = np.array([[0.5, 0.1, 0.7]])
    pad = torch.zeros(1, k + 1, dtype=torch.bool)
    pad[0, -2:] = True
    out = build_targets(*(torch.from_numpy(x) for x in (action, camera, base)), pad)[0].numpy()
    ref = schema.express_action_chunk(action[0], camera[0], base[0])
    np.testing.assert_allclose(out[:, S["joints"]], ref.joints[:k])
    np.testing.assert_allclose(out[:, S["phase"]][:, 0], ref.phase[:k])
    np.testing.assert_allclose(out[:, S["ee_world"]], ref.ee_camera[1:], atol=1e-12)
    np.testing.assert_allclose(out[:, S["base_pose"]], ref.base_relative[1:], atol=1e-12)
    flags = out[:, S["valid"]]
    # frames t+4, t+5 are padded: joints/phase of step 4 (frame t+4) and hands/base of steps 3, 4 are invalid
    np.testing.assert_array_equal(flags[:, 0], [1, 1, 1, 1, 0])
    np.testing.assert_array_equal(flags[:, 4], [1, 1, 1, 1, 0])
    np.testing.assert_array_equal(flags[:, 1], [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(flags[:, 3], [1, 1, 1, 0, 0])


# ------------------------------------------------------------------------------------ statistics
def test_source_stats_use_own_valid_frames_only(tiny_dataset):
    root, (human, robot) = tiny_dataset
    k = 8
    raw = compute_source_stats(root, k)
    # Observations: robot joints over robot frames; the human right hand only while tracked (filler excluded).
    np.testing.assert_allclose(raw["robot"][schema.OBS_STATE]["mean"], robot[schema.OBS_STATE].mean(0), atol=1e-6)
    tracked = human[schema.OBS_VALID][:, 3] > 0
    right = human[schema.OBS_EE_POS][tracked, 3:]
    np.testing.assert_allclose(raw["human"][schema.OBS_EE_POS]["mean"][3:], right.mean(0), atol=1e-6)
    np.testing.assert_allclose(raw["human"][schema.OBS_EE_POS]["std"][3:], right.std(0), atol=1e-5)
    assert raw["human"][schema.OBS_STATE]["count"].sum() == 0  # human joints are filler
    # Navigation targets: future base poses in the base frame at t, padding excluded (numpy reference).
    n = len(human[schema.ACTION])
    rel = []
    for t in range(n):
        chunk = human[schema.ACTION][t : t + k + 1]
        ref = schema.express_action_chunk(chunk, human[schema.OBS_CAMERA_POSE][t], human[schema.OBS_BASE_POSE][t])
        rel.append(ref.base_relative[1:])
    rel = np.concatenate(rel)
    nav = S["base_pose"]
    np.testing.assert_allclose(raw["human"][schema.ACTION]["mean"][nav], rel.mean(0), atol=1e-5)
    np.testing.assert_allclose(raw["human"][schema.ACTION]["std"][nav], rel.std(0), atol=1e-5)
    assert raw["robot"][schema.ACTION]["count"][nav].sum() == 0  # static robot: no navigation
    resolved = resolve_source_stats(raw)
    # The robot decodes navigation with the human statistics it borrowed; flags are never normalized.
    np.testing.assert_allclose(resolved["robot"][schema.ACTION]["mean"][nav], rel.mean(0), atol=1e-5)
    assert np.all(resolved["robot"][schema.ACTION]["std"][list(schema.ACTION_FLAG_DIMS)] == 1.0)
    assert np.all(resolved["robot"][schema.ACTION]["mean"][list(schema.ACTION_FLAG_DIMS)] == 0.0)
    # Static robot waypoints do not vary: they borrow the human scale instead of dividing by ~0.
    np.testing.assert_allclose(
        resolved["robot"][schema.OBS_WAYPOINTS]["std"], raw["human"][schema.OBS_WAYPOINTS]["std"].clip(1e-3), rtol=1e-5
    )


def test_split_flat_robot_state_matches_rig():
    builder = robot_observation.RobotObservationBuilder()
    obs = builder(np.linspace(-0.5, 0.5, 14), np.array([0.2, 0.1, 0.3]))
    flat = np.array(list(robot_observation.flatten_observation(obs).values()), dtype=np.float32)
    step = EmmaSplitRobotStateStep()
    from lerobot.lerobot_types import TransitionKey

    out = step({TransitionKey.OBSERVATION: {schema.OBS_STATE: torch.from_numpy(flat)[None]}})
    for key, value in obs.items():
        np.testing.assert_allclose(out[TransitionKey.OBSERVATION][key][0].numpy(), value, atol=1e-6)
    with pytest.raises(ValueError, match="ROBOT_STATE_NAMES"):
        step({TransitionKey.OBSERVATION: {schema.OBS_STATE: torch.zeros(1, 20)}})


# ------------------------------------------------------------------------------------ co-training
def test_zero_gradient_on_other_embodiments_parameters(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config())
    robot_only = ("wrist_backbone.", "wrist_left_stem.", "wrist_right_stem.", "robot_proprio_stem.", "joints_head.")
    human_only = ("human_proprio_stem.", "ee_head.")
    for indices, silent, active in (
        (range(0, 6), robot_only, human_only),
        (range(N_FRAMES, N_FRAMES + 6), human_only, robot_only),
    ):
        policy.zero_grad(set_to_none=True)
        loss, _ = policy.forward(pre(collate(dataset, indices)))
        loss.backward()
        grads = {n: p.grad for n, p in policy.model.named_parameters()}
        for name, grad in grads.items():
            if name.startswith(silent):
                assert grad is None or float(grad.abs().max()) == 0.0, name
        assert any(grads[n] is not None and float(grads[n].abs().max()) > 0 for n in grads if n.startswith(active))
        assert float(grads["ego_stem.stem.latents"].abs().max()) > 0  # the shared ego stem learns from both


def test_shared_transfer_inputs_hide_robot_only_tokens_from_navigation_and_phase(tiny_dataset):
    root, _ = tiny_dataset
    robot = list(range(N_FRAMES, N_FRAMES + 4))
    outputs = {}
    for transfer in ("all", "shared"):
        policy, pre, _, dataset = make_all(root, tiny_config(transfer_inputs=transfer))
        policy.eval()
        batch = pre(collate(dataset, robot))
        changed = dict(batch)  # other arm joints and wrist views: what only the robot has
        changed[schema.OBS_STATE] = batch[schema.OBS_STATE] + 0.5
        for key in (schema.OBS_IMAGE_WRIST_LEFT, schema.OBS_IMAGE_WRIST_RIGHT):
            changed[key] = 1.0 - batch[key]
        with torch.no_grad():
            outputs[transfer] = (policy.model(batch), policy.model(changed))
    before, after = outputs["shared"]
    for head in ("nav", "phase"):
        torch.testing.assert_close(before[head], after[head])
    assert float((before["joints"] - after["joints"]).abs().max()) > 1e-3
    before, after = outputs["all"]  # the paper's layout: every head reads every token
    assert float((before["phase"] - after["phase"]).abs().max()) > 1e-4


def test_transfer_ego_crop_hides_the_bottom_of_the_ego_image_from_navigation_and_phase(tiny_dataset):
    """Where the body shows (the robot's deck and grippers, the human's hands), only the arm heads look."""
    root, _ = tiny_dataset
    frames = [0, 1, N_FRAMES, N_FRAMES + 1]  # human and robot
    outputs = {}
    for crop in (1.0, 0.5):
        policy, pre, _, dataset = make_all(root, tiny_config(transfer_inputs="shared", transfer_ego_crop=crop))
        policy.eval()
        batch = pre(collate(dataset, frames))
        changed = dict(batch)
        ego = batch[schema.OBS_IMAGE_EGO].clone()
        bottom = int(0.6 * ego.shape[-2])  # below the crop, clear of the rows the policy's resize blends across it
        ego[..., bottom:, :] = 1.0 - ego[..., bottom:, :]
        changed[schema.OBS_IMAGE_EGO] = ego
        with torch.no_grad():
            outputs[crop] = (policy.model(batch), policy.model(changed))
    before, after = outputs[0.5]
    for head in ("nav", "phase"):
        torch.testing.assert_close(before[head], after[head])
    assert float((before["joints"] - after["joints"]).abs().max()) > 1e-3
    before, after = outputs[1.0]
    assert float((before["phase"] - after["phase"]).abs().max()) > 1e-4
    with pytest.raises(ValueError, match="transfer_ego_crop must be in"):
        tiny_config(transfer_inputs="shared", transfer_ego_crop=0.0)
    with pytest.raises(ValueError, match="need transfer_inputs=shared"):
        tiny_config(transfer_inputs="all", transfer_ego_crop=0.7)
    with pytest.raises(ValueError, match="need transfer_inputs=shared"):
        tiny_config(transfer_inputs="all", transfer_ego_shift=4)


def test_transfer_ego_shift_moves_what_navigation_and_phase_read_in_training_only(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(transfer_inputs="shared", transfer_ego_shift=4))
    batch = pre(collate(dataset, [0, 1, N_FRAMES, N_FRAMES + 1]))
    with torch.no_grad():
        policy.eval()
        first, second = policy.model(batch), policy.model(batch)
        policy.train()
        torch.manual_seed(0)
        shifted = policy.model(batch)
    for head in HEADS:
        torch.testing.assert_close(first[head], second[head])
    assert float((first["phase"] - shifted["phase"]).abs().max()) > 1e-4
    torch.testing.assert_close(first["joints"], shifted["joints"])  # the arm heads' image is never shifted


def test_padding_of_absent_modalities_does_not_change_the_loss(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config())
    policy.eval()
    # human frames late in the episode (right hand lost, chunk padded) and robot frames
    indices = [N_FRAMES - 3, N_FRAMES - 1, N_FRAMES + 2, 2 * N_FRAMES - 2]
    batch = collate(dataset, indices)
    base, _ = policy.forward(pre(copy.deepcopy(batch)), reduction="none")
    garbage = copy.deepcopy(batch)
    g = torch.Generator().manual_seed(0)
    for row in (0, 1):  # human: wrist images, joints, untracked right hand
        garbage[schema.OBS_IMAGE_WRIST_LEFT][row] = torch.rand(
            garbage[schema.OBS_IMAGE_WRIST_LEFT][row].shape, generator=g
        )
        garbage[schema.OBS_IMAGE_WRIST_RIGHT][row] = torch.rand(
            garbage[schema.OBS_IMAGE_WRIST_RIGHT][row].shape, generator=g
        )
        garbage[schema.OBS_STATE][row] = torch.randn(14, generator=g) * 5
        garbage[schema.OBS_EE_POS][row, 3:] = torch.randn(3, generator=g) * 5
        garbage["action"][row, :, S["joints"]] = torch.randn(9, 14, generator=g) * 5
    pad = garbage["action_is_pad"]
    assert pad[:2].any() and pad[3].any()
    garbage["action"][pad] = torch.randn(int(pad.sum()), len(schema.ACTION_NAMES), generator=g) * 7
    garbage["action"][..., schema.ACTION_FLAG_DIMS] = batch["action"][..., schema.ACTION_FLAG_DIMS]
    garbage["action"][2:, :, S["base_pose"]] = torch.randn(2, 9, 3, generator=g)  # static robot: nav invalid
    changed, _ = policy.forward(pre(garbage), reduction="none")
    torch.testing.assert_close(changed, base, rtol=0, atol=1e-6)
    # ...while a valid value does change it
    garbage[schema.OBS_EE_POS][0, :3] += 1.0
    assert not torch.allclose(policy.forward(pre(garbage), reduction="none")[0][0], base[0])


def test_overfits_two_episodes_every_active_head(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(backbone_stages=1))
    indices = [*range(0, N_FRAMES, 13), *range(N_FRAMES, 2 * N_FRAMES, 13)]
    batch = pre(collate(dataset, indices))
    with torch.no_grad():
        _, first = policy.eval().forward(batch)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3, weight_decay=0.0)
    policy.train()
    for _ in range(80):
        loss, _ = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        _, last = policy.eval().forward(batch)
    for head in ("joints", "ee", "nav", "phase"):
        assert last[f"{head}_loss"] <= first[f"{head}_loss"] / 10, (head, first, last)


# ------------------------------------------------------------------------------------ inference
def test_phase_modulation_of_executed_base_command_is_exact():
    fps, k = 30.0, 6
    # a base chunk drifting sideways with head sway, then driving forward
    nav = np.array(
        [
            [0.01, 0.02, 0.05],
            [0.015, -0.01, 0.04],
            [0.02, 0.01, -0.03],
            [0.3, 0.0, 0.1],
            [0.5, 0.05, 0.2],
            [0.7, 0.1, 0.3],
        ]
    )
    joints = np.tile(np.linspace(0.1, 0.5, 14), (k, 1)) + np.arange(k)[:, None] * 0.01
    state = np.full(14, 0.2)
    manip = np.zeros(k)
    off = decode_commands(joints[None], nav[None], manip[None], state[None], fps, use_phase_modulation=False)[0]
    on = decode_commands(joints[None], nav[None], manip[None], state[None], fps, use_phase_modulation=True)[0]
    assert np.abs(off[:, 14:]).max() > 0.1  # the sway would move the base...
    np.testing.assert_array_equal(on[:, 14:], 0.0)  # ...manipulation holds it still
    np.testing.assert_array_equal(on[:, :14], joints)  # and the arms keep working
    # Manipulation now, navigation from step j = 3: linear ramp to waypoint j, i.e. equal steps of nav[j] / (j + 1).
    phases = np.array([0.1, 0.2, 0.4, 0.9, 0.95, 0.99])
    cmd = decode_commands(joints[None], nav[None], phases[None], state[None], fps)[0]
    j = 3
    step = nav[j] / (j + 1)
    for i in range(j + 1):
        c, s = math.cos(i * step[2]), math.sin(i * step[2])
        np.testing.assert_allclose(cmd[i, 14], (c * step[0] + s * step[1]) * fps, atol=1e-9)
        np.testing.assert_allclose(cmd[i, 15], step[2] * fps, atol=1e-9)
    ref = se2_relative(modulate_navigation(nav, phases)[j:-1], modulate_navigation(nav, phases)[j + 1 :])
    np.testing.assert_allclose(cmd[j + 1 :, 14], ref[:, 0] * fps, atol=1e-9)
    # arms hold at navigation steps: the last manipulation target
    np.testing.assert_array_equal(cmd[j:, :14], np.tile(joints[j - 1], (k - j, 1)))
    # phase_switch="wait": the base stands through step j, then executes the unmodulated commands of the chunk
    wait = decode_commands(joints[None], nav[None], phases[None], state[None], fps, phase_switch="wait")[0]
    np.testing.assert_array_equal(wait[: j + 1, 14:], 0.0)
    np.testing.assert_allclose(wait[j + 1 :, 14:], off[j + 1 :, 14:], atol=1e-9)
    np.testing.assert_array_equal(wait[:, :14], cmd[:, :14])
    # navigating now: arms hold the current joints
    nav_now = decode_commands(joints[None], nav[None], np.ones((1, k)), state[None], fps)[0]
    np.testing.assert_array_equal(nav_now[:, :14], np.tile(state, (k, 1)))


def test_base_acceleration_limit_ramps_the_emitted_command_from_rest(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(
        root, tiny_config(n_action_steps=4, max_linear_acceleration=1.2, max_angular_acceleration=0.6)
    )
    with torch.no_grad():  # navigation at once, far faster than the limits let the base reach in a few steps
        policy.model.nav_head[-1].bias.copy_(torch.tensor([40.0, -40.0, 40.0]))
        policy.model.phase_head[-1].bias.fill_(10.0)
    batch = pre({k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")})
    policy.reset()
    chunk = policy.predict_action_chunk(batch)[0, :, 14:]
    planned = torch.cat([chunk[:4], chunk[:2]])  # re-planned after 4 steps on the same observation
    assert planned[0].abs().tolist() == pytest.approx([1.6, 1.5])  # a jump from rest to the velocity limits
    emitted = torch.stack([policy.select_action(batch)[0, 14:] for _ in range(6)])
    step, expected, previous = torch.tensor([1.2, 0.6]) / 30.0, [], torch.zeros(2)  # a / fps per step
    for command in planned:
        previous = previous + (command - previous).clamp(-step, step)
        expected.append(previous)
    torch.testing.assert_close(emitted, torch.stack(expected))
    assert emitted[:, 0].abs().max() < 0.25  # 6 steps from rest: at most 6 * 1.2 / 30 m/s
    policy.reset()  # a new episode starts from rest again
    torch.testing.assert_close(policy.select_action(batch)[0, 14:], expected[0])
    with pytest.raises(ValueError, match="max_angular_acceleration must be positive or None, got 0"):
        tiny_config(max_angular_acceleration=0.0)


def test_emitted_commands_respect_limits_and_reload_identically(tiny_dataset, tmp_path):
    root, _ = tiny_dataset
    config = tiny_config()
    policy, pre, post, dataset = make_all(root, config)
    with torch.no_grad():  # a navigation head that asks for far too much motion
        policy.model.nav_head[-1].bias.copy_(torch.tensor([40.0, -40.0, 40.0]))
        policy.model.phase_head[-1].bias.fill_(10.0)
    obs = {k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")}
    batch = pre(obs)
    for key in (DECODE_MEAN, DECODE_STD, RAW_STATE):
        assert key in batch
    policy.reset()
    chunk = policy.predict_action_chunk(batch)
    assert chunk.shape == (1, config.chunk_size, len(schema.ROBOT_COMMAND_NAMES))
    assert float(chunk[..., 14].abs().max()) == pytest.approx(1.6) and float(chunk[..., 14].abs().max()) <= 1.6
    assert float(chunk[..., 15].abs().max()) == pytest.approx(1.5) and float(chunk[..., 15].abs().max()) <= 1.5
    action = post(policy.select_action(batch))
    assert action.shape == (1, 16) and action.device.type == "cpu"
    assert abs(float(action[0, 14])) <= 1.6 and abs(float(action[0, 15])) <= 1.5
    wild = torch.randn(100, 16) * 50
    clamped = clamp_robot_command(wild)
    assert float(clamped[:, 14].abs().max()) <= 1.6 and float(clamped[:, 15].abs().max()) <= 1.5
    assert float(clamped[:, [6, 13]].min()) >= 0.0 and float(clamped[:, [6, 13]].max()) <= 1.0
    # save / reload policy and processors: identical outputs
    policy.save_pretrained(tmp_path / "ckpt")
    pre.save_pretrained(tmp_path / "ckpt")
    post.save_pretrained(tmp_path / "ckpt")
    loaded = EmmaPolicy.from_pretrained(tmp_path / "ckpt")
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path / "ckpt"))
    torch.testing.assert_close(loaded.predict_action_chunk(pre2(obs)), chunk, rtol=0, atol=0)
    torch.testing.assert_close(post2(chunk[:, 0]), post(chunk[:, 0]), rtol=0, atol=0)


def test_policy_phase_head_gates_the_executed_base_command(tiny_dataset):
    root, _ = tiny_dataset
    obs = None
    commands = {}
    for modulate in (True, False):
        policy, pre, post, dataset = make_all(root, tiny_config(use_phase_modulation=modulate))
        with torch.no_grad():  # the trunk says "manipulation" everywhere, the navigation head says "drive"
            policy.model.phase_head[-1].bias.fill_(-30.0)
            policy.model.nav_head[-1].bias.copy_(torch.tensor([3.0, 1.0, 2.0]))
        obs = obs or {k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")}
        policy.reset()
        commands[modulate] = torch.stack([post(policy.select_action(pre(dict(obs)))) for _ in range(4)])
    np.testing.assert_array_equal(commands[True][..., 14:].numpy(), 0.0)  # manipulation: the base holds still
    assert float(commands[False][..., 14:].abs().max()) > 0.05  # the ablation drives
    torch.testing.assert_close(commands[True][..., :14], commands[False][..., :14])  # arms are not gated here


def test_navigation_latch_keeps_walking_until_the_navigation_chunk_rests(tiny_dataset):
    """A phase head that says navigation once (then manipulation): with the latch the base keeps following the
    navigation head and the arms hold, until the navigation chunk comes to rest; without it the base stops."""
    root, _ = tiny_dataset
    executed = {}
    for latch in (True, False):
        policy, pre, _, dataset = make_all(root, tiny_config(phase_switch="wait", navigation_latch=latch))
        obs = {k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")}
        batch = pre(obs)
        head = policy.model.nav_head[-1]
        mean, std = batch[DECODE_MEAN][0, S["base_pose"]], batch[DECODE_STD][0, S["base_pose"]]
        with torch.no_grad():
            head.weight.zero_()
            policy.model.phase_head[-1].weight.zero_()
        policy.reset()
        chunks = []
        for phase_bias, motion in ((10.0, (0.3, 0.0, 0.2)), (-10.0, (0.3, 0.0, 0.2)), (-10.0, (0.0, 0.0, 0.0))):
            with torch.no_grad():  # every predicted pose the same: (x, y, heading) in metres / rad
                head.bias.copy_((torch.tensor(motion) - mean) / std)
                policy.model.phase_head[-1].bias.fill_(phase_bias)
            chunks.append(policy.predict_action_chunk(batch)[0])
        executed[latch] = chunks
    walk, stop = executed[True][1], executed[False][1]
    assert float(walk[:, 14].abs().max()) > 0.05 and float(stop[:, 14:].abs().max()) == 0.0
    state = batch[RAW_STATE][0, :14]
    torch.testing.assert_close(walk[:, :14], state.expand(walk.shape[0], 14).float(), atol=1e-5, rtol=0)  # arms hold
    assert float(executed[True][2][:, 14:].abs().max()) == 0.0  # at rest: unlatched, manipulation again
    with pytest.raises(ValueError, match="navigation_latch .*use_phase_modulation=true"):
        tiny_config(navigation_latch=True, use_phase_modulation=False)


def test_arm_settle_speed_holds_the_base_until_the_arms_stop(tiny_dataset):
    """The phase head says navigation while the joints head still moves the arms: with ``arm_settle_speed`` the
    chunk stays manipulation (arms follow the joints head, base still); once the predicted targets rest at the
    current ones the base follows the navigation head (arms held)."""
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(phase_switch="wait", arm_settle_speed=0.3))
    batch = pre({k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")})
    mean, std = batch[DECODE_MEAN][0], batch[DECODE_STD][0]
    state = batch[RAW_STATE][0, :14].float()
    joints_head, nav_head = policy.model.joints_head[-1], policy.model.nav_head[-1]
    with torch.no_grad():
        for layer in (joints_head, nav_head):
            layer.weight.zero_()
        nav_head.bias.copy_((torch.tensor([0.3, 0.0, 0.2]) - mean[S["base_pose"]]) / std[S["base_pose"]])
        policy.model.phase_head[-1].bias.fill_(30.0)  # navigation at every step
    turned = state.clone()
    turned[[0, 7]] += 0.5  # both waists: 0.5 rad away is 1.5 rad/s over 10 steps at 30 fps
    chunks = {}
    for name, target in (("moving", turned), ("settled", state)):
        with torch.no_grad():  # every predicted step at ``target``
            joints_head.bias.copy_((target - mean[S["joints"]]) / std[S["joints"]])
        policy.reset()
        chunks[name] = policy.predict_action_chunk(batch)[0]
    moving, settled = chunks["moving"], chunks["settled"]
    assert float(moving[:, 14:].abs().max()) == 0.0 and float(settled[:, 14].abs().max()) > 0.05
    torch.testing.assert_close(moving[:, :14], turned.expand(moving.shape[0], 14), atol=1e-4, rtol=0)
    torch.testing.assert_close(settled[:, :14], state.expand(settled.shape[0], 14), atol=1e-4, rtol=0)  # arms hold
    with pytest.raises(ValueError, match="arm_settle_speed must be positive"):
        tiny_config(arm_settle_speed=0.0)


def test_navigation_start_holds_the_last_commanded_grip(tiny_dataset):
    """A chunk that starts in navigation holds the arms at the last command's targets: a gripper commanded closed
    stays commanded closed (holding the measured opening of a gripper closed on a stem would let the glass go)."""
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(phase_switch="wait"))
    batch = pre({k: v for k, v in collate(dataset, [N_FRAMES + 5]).items() if k.startswith("observation.")})
    with torch.no_grad():
        policy.model.phase_head[-1].bias.fill_(-30.0)  # manipulation
    policy.reset()
    emitted = [policy.select_action(batch) for _ in range(policy.config.n_action_steps)]
    assert not torch.allclose(emitted[-1][0, :14], batch[RAW_STATE][0, :14].float())  # targets != measured joints
    with torch.no_grad():
        policy.model.phase_head[-1].bias.fill_(30.0)  # navigation from the next chunk's first step
    held = policy.select_action(batch)
    torch.testing.assert_close(held[0, :14], emitted[-1][0, :14])


def test_per_source_sample_weight(tiny_dataset):
    root, _ = tiny_dataset
    policy, pre, _, dataset = make_all(root, tiny_config(robot_sample_weight=0.0))
    policy.eval()
    mixed = pre(collate(dataset, [3, 20, N_FRAMES + 4, N_FRAMES + 30]))
    human = pre(collate(dataset, [3, 20]))
    loss_mixed, info = policy.forward(mixed)
    loss_human, _ = policy.forward(human)
    assert info["joints_loss"] == 0.0  # robot samples carry no weight
    torch.testing.assert_close(loss_mixed, loss_human, rtol=1e-5, atol=1e-6)


def test_backbone_weights_from_local_file_only(tmp_path):
    import torchvision

    from lerobot_emma.policies.emma.modeling_emma import make_backbone

    reference = torchvision.models.resnet18(weights=None)
    torch.save(reference.state_dict(), tmp_path / "resnet18.pth")
    backbone, channels = make_backbone("resnet18", str(tmp_path / "resnet18.pth"), stages=2)
    assert channels == 128
    torch.testing.assert_close(backbone.layer2[0].conv1.weight, reference.layer2[0].conv1.weight)
    with pytest.raises(FileNotFoundError, match="never downloaded"):
        make_backbone("resnet18", str(tmp_path / "missing.pth"))
    with pytest.raises(ValueError, match="must be a torchvision ResNet"):
        tiny_config(vision_backbone="vit_b_16")
    with pytest.raises(ValueError, match=r"phase_switch must be one of \('ramp', 'wait'\), got 'hold'"):
        tiny_config(phase_switch="hold")
    with pytest.raises(ValueError, match=r"transfer_inputs must be one of \('all', 'shared'\), got 'ego'"):
        tiny_config(transfer_inputs="ego")


@pytest.mark.parametrize("modulate", [True, False])
@pytest.mark.parametrize("key", [schema.OBS_STATE, schema.OBS_EE_POS, schema.OBS_WAYPOINTS])
def test_a_non_finite_input_holds_the_arms_and_stops_the_base(tiny_dataset, caplog, modulate, key):
    """The ablation and the baseline too (no phase modulation): never a NaN command, the key named once."""
    root, _ = tiny_dataset
    policy, pre, post, dataset = make_all(root, tiny_config(use_phase_modulation=modulate, n_action_steps=2))
    with torch.no_grad():  # a base that would drive
        policy.model.nav_head[-1].bias.copy_(torch.tensor([3.0, 1.0, 2.0]))
        policy.model.phase_head[-1].bias.fill_(10.0)
    obs = {k: v for k, v in collate(dataset, [N_FRAMES + 5, N_FRAMES + 9]).items() if k.startswith("observation.")}
    policy.reset()
    healthy = post(policy.select_action(pre(dict(obs))))
    healthy_obs = dict(obs)
    obs[key] = obs[key].clone()
    obs[key][1, 0] = math.nan
    policy.reset()
    if key == schema.OBS_STATE:  # joints unknown: the arms hold the last command; before any, nothing to hold
        with pytest.raises(ValueError, match=f"{key} is not finite and the policy has sent no command"):
            policy.select_action(pre(dict(obs)))
        policy.reset()
        policy._last_command = healthy
    held = healthy[1, :14] if key == schema.OBS_STATE else obs[schema.OBS_STATE][1]
    caplog.clear()
    with caplog.at_level("WARNING"):
        commands = torch.stack([post(policy.select_action(pre(dict(obs)))) for _ in range(4)])
    assert torch.isfinite(commands).all()
    torch.testing.assert_close(commands[0, 0], healthy[0])  # the other sample is unaffected
    torch.testing.assert_close(commands[:, 1, :14], held.expand(4, 14))
    np.testing.assert_array_equal(commands[:, 1, 14:].numpy(), 0.0)
    assert caplog.text.count(f"{key} is not finite") == 1  # said once per episode
    caplog.clear()
    with caplog.at_level("WARNING"):
        policy.reset()  # ...and counted: sample 1 held on all 4 of the 2 x 4 steps
    assert "held and the base stopped on 4 of the last episode's 8 steps" in caplog.text
    with caplog.at_level("WARNING"):
        policy.select_action(pre(dict(healthy_obs)))
        caplog.clear()
        policy.reset()
    assert caplog.text == ""  # a healthy episode says nothing
    policy._last_command = healthy
    policy.select_action(pre(dict(obs)))  # a last episode with no reset after it (lerobot-eval's last)...
    with caplog.at_level("WARNING"):
        del policy
        gc.collect()
    assert "held and the base stopped on 1 of the last episode's 2 steps" in caplog.text  # ...said when it goes
