"""Tasks: one module each, on :mod:`quadenv.sim` (the task interface: :mod:`quadenv.tasks.base`;
docs/tasks.md)."""

from quadenv.tasks.base import (
    Evaluation,
    ObservationEntry,
    RewardWeights,
    StartDistribution,
    Task,
    TaskKernel,
    Weights,
)
from quadenv.tasks.checkpoint import L_COURSE, CheckpointTask
from quadenv.tasks.hover import HoverTask
from quadenv.tasks.track import TrackTask

__all__ = [
    "L_COURSE",
    "CheckpointTask",
    "Evaluation",
    "HoverTask",
    "ObservationEntry",
    "RewardWeights",
    "StartDistribution",
    "Task",
    "TaskKernel",
    "TrackTask",
    "Weights",
]
