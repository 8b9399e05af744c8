"""The LeRobot datasets: feature schema, human and robot converters, merging, the fast video encoder."""
