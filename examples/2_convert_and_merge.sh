#!/usr/bin/env bash
# Stage 2: both sources into the EMMA schema, merged with LeRobot's own tool.
# Real Aria recordings convert the same way (fisheye frames are rectified to the upright pinhole view;
# VRS needs `pip install -e '.[aria]'`); ALOHA act-plus-plus HDF5 episodes: pass --episodes=<folder of *.hdf5>
# (or a list '[a.hdf5,b.hdf5]') instead of --lerobot_root. Add --push_to_hub=true to upload a converted dataset.
set -euo pipefail
export HF_HUB_OFFLINE=1
TASK="Pick up the wine glass and hand it to the person"

lerobot-emma-convert-human --recordings='data/human_raw/episode_*' --output=data/human --repo_id=local/emma_human \
  --convert.task="$TASK" --num_workers=2 --preview=data/human_preview.png
lerobot-emma-convert-robot --lerobot_root=data/robot_raw --lerobot_repo_id=local/emma_sim_static \
  --output=data/robot --repo_id=local/emma_robot --convert.task="$TASK"
lerobot-edit-dataset --new_repo_id=local/emma_cotrain --new_root=data/cotrain --operation.type=merge \
  --operation.repo_ids='["local/emma_human", "local/emma_robot"]' \
  --operation.roots='["data/human", "data/robot"]'
