"""The simulator's depth models by name (``xbg.sim.depth_model`` implements them), here so that
configs can name their default without importing the simulator."""

DEPTH_MODELS: tuple[str, ...] = ("exact", "realsense")
"""``exact``: the renderer's depth; ``realsense``: what ergoCub's RealSense D450 makes of it."""

DEFAULT_DEPTH_MODEL = "realsense"
"""What generation and the demo render unless told otherwise: the robot's sensor. Evaluation,
relabelling and simulated runs render what the network was trained on (its checkpoint says)."""
