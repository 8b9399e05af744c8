"""Navigation and phases: SE(2) geometry, waypoint histories, retargeting, phase labelling and control."""
