"""The environments: single (``gymnasium.Env``) and native vector (``gymnasium.vector.VectorEnv``).

The names load on first use, so that the tasks can import the kernel (``quadenv.envs.kernel``)
without importing the envs that are built on them.
"""

from importlib import import_module

_NAMES = {
    "QuadBatch": "quadenv.envs.batch",
    "observation_layout": "quadenv.envs.batch",
    "QuadEnv": "quadenv.envs.single",
    "HoverEnv": "quadenv.envs.single",
    "CheckpointEnv": "quadenv.envs.single",
    "TrackEnv": "quadenv.envs.single",
    "QuadVectorEnv": "quadenv.envs.vector",
    "HoverVectorEnv": "quadenv.envs.vector",
    "CheckpointVectorEnv": "quadenv.envs.vector",
    "TrackVectorEnv": "quadenv.envs.vector",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(import_module(_NAMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quadenv.envs' has no attribute {name!r}")
