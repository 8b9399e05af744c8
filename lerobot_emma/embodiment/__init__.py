"""Description of the EMMA robot, below everything that uses it (schema, converters, policy, sim, drivers).

Modules (import them directly; this package imports nothing):

* :mod:`.viperx` the ViperX 300s parameter table, joint limits, gripper mapping and forward kinematics
* :mod:`.rig`    the rig geometry: arm mounts and ego camera in the base frame, gripper positions by FK
* :mod:`.base`   the AgileX TRACER base's velocity limits

Nothing here imports another ``lerobot_emma`` package except :mod:`lerobot_emma.geometry`.
"""
