"""Tasks: one module each (the task interface: :mod:`quadenv.tasks.base`; docs/tasks.md).

The names load on first use, so that the kernel can import the shared names of
:mod:`quadenv.tasks.terms` without importing the tasks built on it.
"""

from importlib import import_module

_NAMES = {
    "RewardWeights": "quadenv.tasks.base",
    "StartDistribution": "quadenv.tasks.base",
    "Task": "quadenv.tasks.base",
    "ObservationEntry": "quadenv.tasks.base",
    "TaskKernel": "quadenv.tasks.base",
    "L_COURSE": "quadenv.tasks.checkpoint",
    "CheckpointTask": "quadenv.tasks.checkpoint",
    "HoverTask": "quadenv.tasks.hover",
    "TrackTask": "quadenv.tasks.track",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(import_module(_NAMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quadenv.tasks' has no attribute {name!r}")
