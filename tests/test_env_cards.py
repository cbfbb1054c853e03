"""Each env card (class docstring) has the Gymnasium sections, and its tables match the code."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

import quadenv
from quadenv.envs import (
    CheckpointEnv,
    CheckpointVectorEnv,
    HoverEnv,
    HoverVectorEnv,
    TrackEnv,
    TrackVectorEnv,
)

SECTIONS = (
    "## Description",
    "## Action Space",
    "## Observation Space",
    "## Rewards",
    "## Starting State",
    "## Episode End",
    "### Termination",
    "### Truncation",
    "## Arguments",
    "## Version History",
)
CARDS = {
    "quadenv/Hover-v0": HoverEnv,
    "quadenv/Checkpoint-v0": CheckpointEnv,
    "quadenv/Track-v0": TrackEnv,
}


def table_after(doc: str, heading: str, first_column: str) -> list[list[str]]:
    """Rows of the first markdown table after ``heading`` whose header starts with ``first_column``."""
    section = doc.split(heading, 1)[1]
    rows, inside = [], False
    for line in section.splitlines():
        line = line.strip()
        if line.startswith(f"| {first_column} |"):
            inside = True
            continue
        if inside:
            if not line.startswith("|"):
                break
            if set(line) <= set("|- "):
                continue
            rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


def bound(text: str) -> float:
    return {"-Inf": -np.inf, "Inf": np.inf}.get(text, None) if "Inf" in text else float(text)


@pytest.mark.parametrize("env_id", CARDS)
def test_card_has_every_section(env_id):
    doc = CARDS[env_id].__doc__
    positions = [doc.index(s) for s in SECTIONS]
    assert positions == sorted(positions)


@pytest.mark.parametrize("env_id", CARDS)
@pytest.mark.parametrize("last_action", [False, True])
def test_observation_table_matches_space_and_layout(env_id, last_action):
    env = gym.make(env_id, include_last_action=last_action).unwrapped
    rows = table_after(CARDS[env_id].__doc__, "## Observation Space", "Num")
    if not last_action:
        rows = [r for r in rows if "(optional)" not in r[2]]
    assert [int(r[0]) for r in rows] == list(range(env.observation_space.shape[0]))
    names = [r[1] for r in rows]
    for name, sl in env.observation_layout.items():
        assert names[sl] == [name] * (sl.stop - sl.start), name
    stated = f"``Box`` of {env.observation_space.shape[0] - 4 * last_action} float32 entries"
    assert stated in CARDS[env_id].__doc__
    for k, row in enumerate(rows):  # the stated bounds are the space's bounds of each entry
        assert (bound(row[3]), bound(row[4])) == (
            env.observation_space.low[k],
            env.observation_space.high[k],
        )
        if row[1] in ("last_action", "checkpoint_progress"):  # what the entries can be
            assert (bound(row[3]), bound(row[4])) == (
                (-1.0, 1.0) if row[1] == "last_action" else (0.0, 1.0)
            )


@pytest.mark.parametrize("env_id", CARDS)
def test_action_table_matches_space(env_id):
    env = gym.make(env_id).unwrapped
    rows = table_after(CARDS[env_id].__doc__, "## Action Space", "Num")
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3]
    assert all(float(r[4]) == -1.0 and float(r[5]) == 1.0 for r in rows)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert "Box(-1, 1, (4,), float32)" in CARDS[env_id].__doc__


@pytest.mark.parametrize("env_id", CARDS)
def test_reward_table_matches_default_weights(env_id):
    env = gym.make(env_id).unwrapped
    rows = table_after(CARDS[env_id].__doc__, "## Rewards", "Term")
    stated = {}
    for row in rows:
        for name in re.split(r",\s*", row[0]):
            stated[name] = float(row[2])
    assert set(stated) == set(env.task.reward_terms)
    weights = env.task.reward
    for name in env.task.reward_terms:
        assert getattr(weights, name) == stated[name], name


@pytest.mark.parametrize("env_id", CARDS)
def test_card_states_the_time_limit_and_defaults(env_id):
    doc = CARDS[env_id].__doc__
    steps = gym.spec(env_id).max_episode_steps
    assert f"{steps} steps" in doc
    env = gym.make(env_id).unwrapped
    assert f"tilt_limit_deg`` = {env.task.tilt_limit_deg:g}" in doc
    assert env.action_mode == "thrust_torque" and "``thrust_torque`` (default)" in HoverEnv.__doc__


def test_stated_action_scales_are_the_code_ones():
    p = quadenv.QuadParams()
    doc = HoverEnv.__doc__
    assert f"{p.max_thrust:.2f} N" in doc
    assert f"{p.max_thrust / 2 / p.hover_thrust:.3f} times the weight" in doc
    assert f"({p.max_roll_torque:.3f}, {p.max_pitch_torque:.3f}, {p.max_yaw_torque:.3f}) N m" in doc
    env = gym.make("quadenv/Hover-v0").unwrapped
    rate_max = ", ".join(f"{v:g}" for v in env.rate_loop.rate_max)
    gain = ", ".join(f"{v:g}" for v in env.rate_loop.gain)
    assert f"rate_max = ({rate_max})" in doc.replace("\n    ", " ")
    assert f"K = ({gain}) 1/s" in doc.replace("\n    ", " ")


def test_vector_envs_carry_the_same_card():
    assert HoverEnv.__doc__ in HoverVectorEnv.__doc__
    assert CheckpointEnv.__doc__ in CheckpointVectorEnv.__doc__
    assert TrackEnv.__doc__ in TrackVectorEnv.__doc__
