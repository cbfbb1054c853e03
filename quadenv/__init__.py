"""quadenv: Gymnasium environments for the quadcopter of Luukkonen (2011).

``import quadenv`` registers the environments (``gymnasium.make("quadenv/Hover-v0")``) and stays
light: the model functions below are loaded on first use, so numba is only imported when something
is simulated.

Public API for scripting the model without an environment:

* :class:`QuadParams` - the parameters (Table 1) and derived values;
* :func:`state_derivative` - the Newton-Euler state derivative, batched;
* :func:`step` - one integration step (RK4 or explicit Euler), batched;
* :func:`rotor_wrench` - thrust and body torques of rotor speeds (Eqs. 7-8);
* :func:`mix` / :func:`mixer_inverse` - rotor speeds for a wanted thrust and torques (Eq. 24);
* :func:`rotation_matrix`, :func:`hover_state`.
"""

from __future__ import annotations

from importlib import import_module

from quadenv import conventions
from quadenv.params import QuadParams

__version__ = "0.1.0"

_LAZY = {
    "state_derivative": "quadenv.dynamics",
    "step": "quadenv.dynamics",
    "rotation_matrix": "quadenv.dynamics",
    "hover_state": "quadenv.dynamics",
    "rotor_wrench": "quadenv.rotors",
    "mix": "quadenv.rotors",
    "mixer_inverse": "quadenv.rotors",
}

__all__ = ["ENV_IDS", "QuadParams", "__version__", "conventions", "register_envs", *_LAZY]

# id -> (class name in quadenv.envs, episode steps at the default 100 Hz)
_ENVS = {
    "quadenv/Hover-v0": ("Hover", 1000),
    "quadenv/Checkpoint-v0": ("Checkpoint", 2000),
    "quadenv/Track-v0": ("Track", 2500),
}
ENV_IDS = tuple(_ENVS)


def register_envs() -> None:
    """Register the environments with Gymnasium (done on import; repeated calls do nothing)."""
    from gymnasium.envs.registration import register, registry

    for env_id, (name, steps) in _ENVS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=f"quadenv.envs:{name}Env",
            vector_entry_point=f"quadenv.envs:{name}VectorEnv",
            max_episode_steps=steps,
        )


register_envs()


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quadenv' has no attribute {name!r}")
