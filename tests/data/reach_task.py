"""Reach a point and stop there: a task of the tests' own, in one file (tests/test_cli_tasks.py
trains, evaluates and benchmarks it through the command line, with ``--import reach_task`` and
as a ``quadenv.tasks`` entry point).

The vehicle starts at rest near the origin and must come to rest within ``radius`` of ``goal``;
the episode ends with success there. It keeps the distance of the last step as a field of its
own and observes the goal error and its progress, a fraction that grows as it closes in."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadenv.config import check_number, check_vector
from quadenv.envs import register_task
from quadenv.sim.blocks import distance_to, fixed_course, goal_point, observe_body
from quadenv.sim.conventions import VX, VY, VZ, X
from quadenv.sim.layout import Layout
from quadenv.sim.rows import CONF_LAYOUT, ROW, ROW_LAYOUT, RUNNING, SUCCESS
from quadenv.tasks.base import (
    BODY_ENTRIES,
    Evaluation,
    ObservationEntry,
    StartDistribution,
    Task,
    TaskKernel,
    Weights,
    at_rest,
    crashed,
    entry_layout,
    njit,
)

TERMS = ("closer", "crash", "reached")
OBSERVATION = (
    ObservationEntry("goal_error", 3, "m", "goal minus position, inertial"),
    ObservationEntry("closed", 1, "1", "1 - distance / starting distance", noisy=False),
    *BODY_ENTRIES,
)
OBS_AT = entry_layout(OBSERVATION).at
FLOATS = Layout(
    "fbuf",
    (("last", 1, "distance after the last step [m]"), ("first", 1, "distance at the start [m]")),
    start=ROW_LAYOUT.size,
)
CONFIG = Layout(
    "fconf",
    (("weight", TERMS, "the weights"), ("radius", 1, "success radius [m]"),
     ("slow", 1, "success below this speed [m/s]")),
    start=CONF_LAYOUT.size,
)  # fmt: skip
FLOAT_AT, CONFIG_AT = FLOATS.at, CONFIG.at


@dataclass(frozen=True)
class ReachWeights(Weights):
    closer: float = 1.0  # per metre closer over the step
    crash: float = 10.0
    reached: float = 10.0

    TERMS = TERMS


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    s = (fbuf[i, ROW.state], fbuf[i, ROW.state + 1], fbuf[i, ROW.state + 2])
    d = distance_to(goal_point(goals, i, 0), s)
    fbuf[i, FLOAT_AT.last] = d
    fbuf[i, FLOAT_AT.first] = max(d, 1e-6)


@njit(inline="always")
def _evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    d = distance_to(goal_point(goals, i, 0), s)
    speed = math.sqrt(s[VX] * s[VX] + s[VY] * s[VY] + s[VZ] * s[VZ])
    if code == RUNNING and d <= fconf[CONFIG_AT.radius] and speed <= fconf[CONFIG_AT.slow]:
        code = SUCCESS
    closer = fbuf[i, FLOAT_AT.last] - d
    fbuf[i, FLOAT_AT.last] = d
    return code, (
        fconf[CONFIG_AT.weight.closer] * closer,
        -fconf[CONFIG_AT.weight.crash] if crashed(code) else 0.0,
        fconf[CONFIG_AT.weight.reached] if code == SUCCESS else 0.0,
    )


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, OBS_AT.goal_error + j] = goals[i, 0, j] - s[X + j]
    obs[i, OBS_AT.closed] = 1.0 - fbuf[i, FLOAT_AT.last] / fbuf[i, FLOAT_AT.first]
    return observe_body(obs, i, OBS_AT.velocity, s, R)


@dataclass(frozen=True)
class ReachTask(Task):
    goal: tuple[float, float, float] = (1.0, 0.5, 1.5)
    radius: float = 0.15
    slow: float = 0.2
    start: StartDistribution = field(default_factory=lambda: StartDistribution(0.1, 5.0, 0.1, 0.1))
    tilt_limit_deg: float = 75.0
    reward: ReachWeights = field(default_factory=ReachWeights)

    observation = OBSERVATION
    reward_terms = TERMS
    termination_reasons = ("success", *Task.termination_reasons)
    float_fields = FLOATS
    config_fields = CONFIG
    kernel = TaskKernel(fixed_course, _begin, _evaluate, _observe)
    evaluation = Evaluation(
        goal_error="goal_error",
        headline="completion_time",
        success="reason",
        suites={"reach": {}, "reach_far": {"kwargs": {"goal": [2.0, -1.0, 1.0]}}},
        reference_policy="cascade",
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "goal", check_vector("goal", self.goal))
        for name in ("radius", "slow"):
            value = check_number(name, getattr(self, name), low=0.0, low_open=True)
            object.__setattr__(self, name, value)

    def config_values(self, dt: float) -> np.ndarray:
        return np.array([*self.reward.as_array(), self.radius, self.slow])

    def fixed_episode(self):
        goal = np.array([self.goal])
        return goal, np.array([-3.0, -3.0, 0.0]) + np.minimum(goal[0], 0), goal[0] + 3.0

    def start_center(self, course=None) -> np.ndarray:
        return at_rest((0.0, 0.0, 1.0))

    def plan(self, rng, options: dict):
        return self.fixed_episode()


def register() -> None:
    register_task("tests/Reach-v0", ReachTask, max_episode_steps=600)


register()
