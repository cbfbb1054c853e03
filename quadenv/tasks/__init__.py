"""Tasks: the start distribution, goal, flight volume and reward weights of each environment."""

from quadenv.tasks.base import RewardWeights, StartDistribution
from quadenv.tasks.checkpoint import L_COURSE, CheckpointTask
from quadenv.tasks.hover import HoverTask

__all__ = ["L_COURSE", "CheckpointTask", "HoverTask", "RewardWeights", "StartDistribution"]
