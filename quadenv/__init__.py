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

from quadenv.shipped import SHIPPED_TASKS, env_name
from quadenv.sim import conventions
from quadenv.sim.params import QuadParams

__version__ = "0.1.0"

# the model functions, loaded on first use (their modules import numba)
_LAZY = {
    "state_derivative": "quadenv.sim.dynamics",
    "step": "quadenv.sim.dynamics",
    "rotation_matrix": "quadenv.sim.dynamics",
    "hover_state": "quadenv.sim.dynamics",
    "rotor_wrench": "quadenv.sim.rotors",
    "mix": "quadenv.sim.rotors",
    "mixer_inverse": "quadenv.sim.rotors",
}

__all__ = ["ENV_IDS", "QuadParams", "__version__", "conventions", "register_envs", *_LAZY]

ENV_IDS = tuple(env_id for env_id, _, _ in SHIPPED_TASKS)


def register_envs() -> None:
    """Register the shipped tasks' env ids with Gymnasium (done on import; repeated calls do
    nothing); their env classes are made in :mod:`quadenv.envs` when an env is first made."""
    from gymnasium.envs.registration import register, registry

    for env_id, task, steps in SHIPPED_TASKS:
        if env_id in registry:
            continue
        name = env_name(task)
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
