"""Test-session set-up: numba's cache keyed by quadenv's source code.

numba invalidates a cached kernel only when the file that defines it changes, not when a function
it inlines or calls from another file does (after an edit of ``quadenv/sim/dynamics.py`` the env
kernel in ``quadenv/sim/kernel.py`` would still run the old physics from the cache, and the tests
would pass against code that no longer exists). The session therefore caches in a directory named
after a hash of the package's sources, unless ``NUMBA_CACHE_DIR`` is already set. numba reads the
variable when it is first imported, which quadenv does lazily, after this file runs.
The ``human`` render mode's window uses SDL's dummy video driver.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from quadenv._aot import source_digest  # imports no numba

# render_mode="human" opens its pygame window on SDL's dummy driver: the tests show no window
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = str(
        Path(tempfile.gettempdir()) / "quadenv-numba-cache" / f"{source_digest() % 2**64:016x}"
    )


def _fly(sequence, env_id="quadenv/Hover-v0", seed=3, **kwargs):
    """One episode of ``env_id`` (``gymnasium.make(env_id, **kwargs)``) from ``reset(seed=seed)``
    under the actions ``sequence``, none of which may end it: (observations (T + 1, n), states
    (T + 1, 12), the observation layout, the control period)."""
    import gymnasium as gym
    import numpy as np

    import quadenv  # noqa: F401  (registers the envs)

    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    observations, states = [obs], [info["state"]]
    for action in sequence:
        obs, _, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated)
        observations.append(obs)
        states.append(info["state"])
    layout, dt = env.unwrapped.observation_layout, env.unwrapped.dt
    env.close()
    return np.array(observations), np.array(states), layout, dt


@pytest.fixture
def fly():
    """:func:`_fly`: an episode's observations, states, observation layout and control period."""
    return _fly


def _hover_action(action_mode: str):
    """The action that holds the paper's vehicle at hover in ``action_mode``, float32 as the env
    keeps it: what the latency queue and the action history start with."""
    import numpy as np

    from quadenv import QuadParams
    from quadenv.sim.actions import encode_rotor_speeds, encode_thrust_torque

    params = QuadParams()
    if action_mode == "rotor_speeds":
        return encode_rotor_speeds(np.full(4, params.hover_omega), params).astype(np.float32)
    return encode_thrust_torque([params.hover_thrust, 0.0, 0.0, 0.0], params).astype(np.float32)


@pytest.fixture
def hover_action():
    """:func:`_hover_action`: the hover action of an action mode."""
    return _hover_action
