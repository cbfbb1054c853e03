"""Land on a pad: a task of one's own, written outside quadenv with its public names only.

Start hovering about 1.5 m above a pad and descend onto it softly. Success: within
``pad_radius`` of the pad's centre horizontally, below ``landing_height`` above it and slower
than ``landing_speed``; there faster than ``hard_landing_speed`` ends the episode with a reason
of the task's own, ``hard_landing`` (a crash). Importing the module registers
``landing/LandOnPad-v0``; docs/tasks.md walks through this file.

    import land_on_pad
    env = gymnasium.make("landing/LandOnPad-v0", pad=(1.0, 0.0, 0.5))

    quadenv train --import land_on_pad --set env_id=landing/LandOnPad-v0 ...
    quadenv benchmark --import land_on_pad --suite land --policy random --policy reference
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from quadenv.config import check_number, check_vector
from quadenv.envs import register_task
from quadenv.sim.blocks import fixed_course, hover_action_distance, observe_body
from quadenv.sim.conventions import VX, VY, VZ, X, Y, Z
from quadenv.sim.layout import Layout
from quadenv.sim.rows import CONF_LAYOUT, RUNNING, SUCCESS
from quadenv.tasks.base import (
    BODY_ENTRIES,
    Evaluation,
    ObservationEntry,
    StartDistribution,
    Task,
    TaskKernel,
    Weights,
    at_rest,
    check_tilt_limit,
    crashed,
    entry_layout,
    njit,  # numba's, cached, and plain Python under QUADENV_DISABLE_JIT=1 as quadenv's own
    termination_code,
    tilt_cost,
)

TERMS = ("alive", "position", "touchdown_speed", "attitude", "effort", "crash", "landed")
OBSERVATION = (
    ObservationEntry(
        "pad_error",
        3,
        "m",
        "pad centre minus position, inertial",
        labels=("x_pad - x", "y_pad - y", "z_pad - z"),
    ),
    *BODY_ENTRIES,
)
OBS_AT = entry_layout(OBSERVATION).at  # where each entry goes in the observation
# the shared reasons it ends with and one of its own, whose code its _evaluate returns
REASONS = ("success", "hard_landing", *Task.termination_reasons)
HARD_LANDING = termination_code(REASONS, "hard_landing")
CONFIG = Layout(
    "fconf",
    (
        ("weight", TERMS, "the reward weights, one per term"),
        ("pad_radius", 1, "success radius around the pad centre, horizontal [m]"),
        ("landing_height", 1, "success below this height above the pad [m]"),
        ("landing_speed", 1, "success below this speed [m/s]"),
        ("hard_landing_speed", 1, "on the pad above this speed: hard_landing [m/s]"),
        ("approach_height", 1, "touchdown_speed counts from this height above the pad down [m]"),
    ),
    start=CONF_LAYOUT.size,  # after the step's own configuration
)
CONFIG_AT = CONFIG.at
WEIGHT = CONFIG_AT.weight  # the offsets of the weights, by term name


@dataclass(frozen=True)
class LandWeights(Weights):
    """Weights of the reward terms (per step): ``alive`` (1), ``position`` (minus the distance to
    the pad centre [m]), ``touchdown_speed`` (minus the speed [m/s], ramped from 0 at
    ``approach_height`` above the pad to full at its height), ``attitude`` (minus ``1 - cos`` of
    the rotation angle from level), ``effort`` (minus the squared distance of the action from
    hover), ``crash`` (minus 1 on a crash: out_of_bounds, tilt, non_finite or hard_landing),
    ``landed`` (1 on success)."""

    alive: float = 0.1
    position: float = 0.1
    touchdown_speed: float = 1.0
    attitude: float = 0.2
    effort: float = 0.02
    crash: float = 50.0  # more than the position cost of a whole descent
    landed: float = 200.0  # more than the alive bonus that landing forgoes (0.1 x 1000 steps)

    TERMS = TERMS


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    pass  # no fields of its own: every step's terms follow from the state and the pad


@njit(inline="always")
def _evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    ex, ey, ez = goals[i, 0, 0] - s[X], goals[i, 0, 1] - s[Y], goals[i, 0, 2] - s[Z]
    height = -ez  # above the pad [m]
    speed = math.sqrt(s[VX] * s[VX] + s[VY] * s[VY] + s[VZ] * s[VZ])
    on_pad = ex * ex + ey * ey <= fconf[CONFIG_AT.pad_radius] ** 2
    if code == RUNNING and on_pad and height <= fconf[CONFIG_AT.landing_height]:
        if speed <= fconf[CONFIG_AT.landing_speed]:
            code = SUCCESS
        elif speed > fconf[CONFIG_AT.hard_landing_speed]:
            code = HARD_LANDING
    ramp = min(max(1.0 - height / fconf[CONFIG_AT.approach_height], 0.0), 1.0)
    crash = crashed(code) or code == HARD_LANDING
    return code, (
        fconf[WEIGHT.alive],
        -fconf[WEIGHT.position] * math.sqrt(ex * ex + ey * ey + ez * ez),
        -fconf[WEIGHT.touchdown_speed] * ramp * speed,
        -fconf[WEIGHT.attitude] * tilt_cost(R),
        -fconf[WEIGHT.effort] * hover_action_distance(a, fconf),
        -fconf[WEIGHT.crash] if crash else 0.0,
        fconf[WEIGHT.landed] if code == SUCCESS else 0.0,
    )


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, OBS_AT.pad_error + j] = goals[i, 0, j] - s[X + j]
    return observe_body(obs, i, OBS_AT.velocity, s, R)


@dataclass(frozen=True)
class LandTask(Task):
    """pad: the pad centre [m]; start_height: the nominal start above it [m], at rest and level,
    perturbed by ``start``. The flight volume: pad +- arena_half_extent horizontally, from
    floor_margin below the pad (touching the floor is out_of_bounds) to start_height + 1 m above.
    """

    pad: tuple[float, float, float] = (0.0, 0.0, 0.5)
    start_height: float = 1.5
    start: StartDistribution = field(default_factory=lambda: StartDistribution(0.2, 5.0, 0.1, 0.1))
    pad_radius: float = 0.1
    landing_height: float = 0.1
    landing_speed: float = 0.25
    hard_landing_speed: float = 1.0
    approach_height: float = 0.5
    arena_half_extent: float = 3.0
    floor_margin: float = 0.05
    tilt_limit_deg: float = 75.0
    reward: LandWeights = field(default_factory=LandWeights)

    observation = OBSERVATION
    reward_terms = TERMS
    termination_reasons = REASONS
    config_fields = CONFIG
    kernel = TaskKernel(fixed_course, _begin, _evaluate, _observe)  # the pad: a course of one
    # one env's pad is a vector (a vector env's: one row per env)
    reset_options: ClassVar[dict[str, int]] = {"pad": 1}
    evaluation = Evaluation(
        goal_error="pad_error",  # the scripted baselines fly to the pad
        headline="completion_time",  # ranked by the share that fails, then the time to land
        success="reason",  # success: the episode ended with the reason "success"
        suites={
            "land": {},
            "land_wind": {"kwargs": {"disturbances": {"wind_velocity": [0.5, 0.0, 0.0]}}},
        },
        reference_policy="tracker",  # a jounce leg down to the pad, tracked by the integrated PD
    )
    card = """
    ## Description

    Land softly on a pad from a hover about 1.5 m above it (docs/examples/land_on_pad.py).

    ## Action Space

    {action_space}

    ## Observation Space

    {observation_space}

    {observation_table}

    ## Episode End

    ``success`` on the pad (within ``pad_radius``, below ``landing_height``, slower than
    ``landing_speed``); ``hard_landing`` there faster than ``hard_landing_speed`` (a crash);
    ``out_of_bounds`` (the floor is ``floor_margin`` below the pad), ``tilt``, ``non_finite``;
    truncated after 1000 steps (10 s).
    """

    def __post_init__(self) -> None:
        object.__setattr__(self, "pad", check_vector("pad", self.pad))
        for name in (
            "start_height",
            "pad_radius",
            "landing_height",
            "landing_speed",
            "hard_landing_speed",
            "approach_height",
            "arena_half_extent",
            "floor_margin",
        ):
            value = check_number(name, getattr(self, name), low=0.0, low_open=True)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))
        if self.hard_landing_speed < self.landing_speed:
            raise ValueError(
                f"hard_landing_speed ({self.hard_landing_speed}) must be at least "
                f"landing_speed ({self.landing_speed})"
            )
        if self.start.position >= min(self.start_height, self.arena_half_extent):
            raise ValueError(
                f"start.position ({self.start.position}) must be below start_height "
                "and arena_half_extent"
            )

    def config_values(self, dt: float) -> np.ndarray:
        thresholds = (self.pad_radius, self.landing_height, self.landing_speed)
        return np.array(
            [*self.reward.as_array(), *thresholds, self.hard_landing_speed, self.approach_height]
        )

    def fixed_episode(self):
        return self.plan(None, {})

    def start_center(self, course: np.ndarray | None = None) -> np.ndarray:
        pad = np.asarray(self.pad if course is None else course[0])
        return at_rest(pad + np.array([0.0, 0.0, self.start_height]))

    def plan(self, rng, options: dict):
        pad = np.array(check_vector("options['pad']", options.pop("pad", self.pad)))
        half = self.arena_half_extent
        lo = pad - np.array([half, half, self.floor_margin])
        hi = pad + np.array([half, half, self.start_height + 1.0])
        return pad[None, :], lo, hi

    def info(self, ints: np.ndarray, code: int) -> dict:
        return {"is_success": code == SUCCESS}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        return {"is_success": codes == SUCCESS}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"target": course[0]}


def register() -> None:
    """Register ``landing/LandOnPad-v0`` (its single and native vector env, ``LandEnv`` and
    ``LandVectorEnv`` of this module) with gymnasium; importing the module does."""
    register_task("landing/LandOnPad-v0", LandTask, max_episode_steps=1000)


register()
