"""AgileX TRACER base limits: the one definition of the command bounds |v| <= 1.6 m/s, |omega| <= 1.5 rad/s.

Retargeting (paper Eq. 1), the policy's command clamp, the simulated base and the TRACER driver all take
their defaults from here; a config may lower them, the driver never accepts higher.
"""

MAX_LINEAR_VELOCITY: float = 1.6  # m/s
MAX_ANGULAR_VELOCITY: float = 1.5  # rad/s
