"""The EMMA policy: model, processors, per-source statistics, training, evaluation and rollout with LeRobot."""
