"""The tasks quadenv ships: one line each, and nothing else to add for a new one.

Each line names the env id, the task class (``module:Class``, imported only when an env of it
is made) and the episode length in steps at the default 100 Hz. ``import quadenv`` registers the
ids with Gymnasium; :mod:`quadenv.envs` makes each task's single and vector env classes
(``HoverEnv`` and ``HoverVectorEnv`` for ``HoverTask``); the install builds each task's step
(:mod:`quadenv._aot`).
"""

SHIPPED_TASKS = (
    ("quadenv/Hover-v0", "quadenv.tasks.hover:HoverTask", 1000),
    ("quadenv/Checkpoint-v0", "quadenv.tasks.checkpoint:CheckpointTask", 2000),
    ("quadenv/Track-v0", "quadenv.tasks.track:TrackTask", 2500),
)


def env_name(task: str) -> str:
    """The stem of a task's env classes: ``HoverTask`` (or ``module:HoverTask``) -> ``Hover``."""
    name = task.rpartition(":")[2]
    return name[: -len("Task")] if name.endswith("Task") and len(name) > 4 else name
