"""The LeRobot drivers and sim robot: emma on simulated hardware, TRACER, ViperX bus, emma_sim, emma_expert."""
