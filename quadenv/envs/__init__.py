"""The environments: single (``gymnasium.Env``) and native vector (``gymnasium.vector.VectorEnv``)."""

from quadenv.envs.batch import QuadBatch, observation_layout
from quadenv.envs.single import CheckpointEnv, HoverEnv, QuadEnv
from quadenv.envs.vector import CheckpointVectorEnv, HoverVectorEnv, QuadVectorEnv

__all__ = [
    "CheckpointEnv",
    "CheckpointVectorEnv",
    "HoverEnv",
    "HoverVectorEnv",
    "QuadBatch",
    "QuadEnv",
    "QuadVectorEnv",
    "observation_layout",
]
