"""The environments, on :mod:`quadenv.tasks`: the single env (``gymnasium.Env``) and the native
vector env (``gymnasium.vector.VectorEnv``) of every task, thin adapters over one batch.

The shipped tasks' env classes are made here from the tasks (:mod:`quadenv.shipped`):
``HoverEnv``, ``HoverVectorEnv``, ``CheckpointEnv``, ``CheckpointVectorEnv``, ``TrackEnv``,
``TrackVectorEnv``.
"""

import importlib

from quadenv.envs.batch import QuadBatch
from quadenv.envs.registry import env_classes, register_task, registered_tasks, task_class
from quadenv.envs.single import QuadEnv
from quadenv.envs.vector import QuadVectorEnv
from quadenv.shipped import SHIPPED_TASKS


def _shipped_env_classes() -> dict[str, type]:
    classes = {}
    for _, path, _ in SHIPPED_TASKS:
        module, _, name = path.partition(":")
        for cls in env_classes(getattr(importlib.import_module(module), name), module=__name__):
            classes[cls.__name__] = cls
    return classes


_SHIPPED_CLASSES = _shipped_env_classes()
globals().update(_SHIPPED_CLASSES)

__all__ = [
    "QuadBatch",
    "QuadEnv",
    "QuadVectorEnv",
    "env_classes",
    "register_task",
    "registered_tasks",
    "task_class",
    *_SHIPPED_CLASSES,
]
