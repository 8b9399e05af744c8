"""The robot description: ViperX kinematics and the rig geometry behind the robot-frame observations."""
