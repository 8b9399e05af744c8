"""The MuJoCo simulation: generated models, the gym env, task success stages, the scripted expert."""
