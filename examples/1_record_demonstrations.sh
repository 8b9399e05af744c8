#!/usr/bin/env bash
# Stage 1: demonstrations. Simulated person (human Aria data) + static robot episodes in the MuJoCo sim.
# Real data instead: copy each Aria recording (VRS or rgb.mp4 + rgb_timestamps.csv, plus its MPS outputs
# mps/slam/closed_loop_trajectory.csv, mps/hand_tracking/wrist_and_palm_poses.csv, online_calibration.jsonl)
# into data/human_raw/<name>/, and record robot episodes with --robot.type=emma and a real teleoperator.
set -euo pipefail
export HF_HUB_OFFLINE=1 MUJOCO_GL=egl

lerobot-emma-record-human --task=handover_wine --episodes=4 --seed=0 --out=data/human_raw

lerobot-record --robot.type=emma_sim --robot.task=handover_wine --robot.static=true --robot.seed=0 \
  --robot.episode_time_s=20 --robot.reset_time_s=0 \
  --teleop.type=emma_expert --teleop.mode=static \
  --dataset.repo_id=local/emma_sim_static --dataset.root=data/robot_raw --dataset.num_episodes=4 \
  --dataset.single_task="Pick up the wine glass and hand it to the person" \
  --dataset.episode_time_s=20 --dataset.reset_time_s=0 --dataset.push_to_hub=false \
  --display_data=false --play_sounds=false
