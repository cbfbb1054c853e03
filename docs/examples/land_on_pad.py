"""Land on a pad: a task of one's own, written outside quadenv with its public names only.

Start hovering about 1.5 m above a pad and descend onto it softly. Success: within
``pad_radius`` of the pad's centre horizontally, below ``landing_height`` above it and slower
than ``landing_speed``; there faster than ``hard_landing_speed`` ends the episode with a reason
of the task's own, ``hard_landing`` (a crash). docs/tasks.md walks through this file.

    import land_on_pad; land_on_pad.register()
    env = gymnasium.make("landing/LandOnPad-v0", pad=(1.0, 0.0, 0.5))
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import gymnasium as gym
import numpy as np

from quadenv.config import check_number, check_vector
from quadenv.envs import kernel as kn
from quadenv.envs.single import QuadEnv
from quadenv.envs.vector import QuadVectorEnv
from quadenv.layout import Layout
from quadenv.tasks.base import (
    BODY_ENTRIES,
    ObservationEntry,
    StartDistribution,
    Task,
    TaskKernel,
    check_tilt_limit,
    fill_card,
    njit,
    termination_code,  # numba's, cached, and plain Python under QUADENV_DISABLE_JIT=1 as quadenv's own
)

TERMS = ("alive", "position", "touchdown_speed", "attitude", "effort", "crash", "landed")
OBSERVATION = (
    ObservationEntry("pad_error", 3, "m", "pad centre minus position, inertial",
                     labels=("x_pad - x", "y_pad - y", "z_pad - z")),
    *BODY_ENTRIES,
)  # fmt: skip
# the shared reasons it ends with and one of its own, whose code its _evaluate returns
REASONS = ("success", "hard_landing", *Task.termination_reasons)
HARD_LANDING = termination_code(REASONS, "hard_landing")
OBS = Layout("obs", [(e.name, e.size, e.description) for e in OBSERVATION]).at
CONFIG = Layout("fconf", (
    ("weights", len(TERMS), "the reward weights (TERMS order)"),
    ("pad_radius", 1, "success radius around the pad centre, horizontal [m]"),
    ("landing_height", 1, "success below this height above the pad [m]"),
    ("landing_speed", 1, "success below this speed [m/s]"),
    ("hard_landing_speed", 1, "on the pad above this speed: hard_landing [m/s]"),
    ("approach_height", 1, "touchdown_speed counts from this height above the pad down [m]"),
), start=kn.CONF_LAYOUT.size)  # fmt: skip
_C = CONFIG.at


@dataclass(frozen=True)
class LandWeights:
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

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in TERMS])


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    pass  # no fields of its own: every step's terms follow from the state and the pad


@njit(inline="always")
def _evaluate(i, s, R, a, a_hover, code, elapsed, fbuf, ibuf, goals, fconf):
    ex, ey, ez = goals[i, 0, 0] - s[0], goals[i, 0, 1] - s[1], goals[i, 0, 2] - s[2]
    height = -ez  # above the pad [m]
    speed = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8])
    if (code == kn.RUNNING and ex * ex + ey * ey <= fconf[_C.pad_radius] ** 2
            and height <= fconf[_C.landing_height]):  # fmt: skip
        if speed <= fconf[_C.landing_speed]:
            code = kn.SUCCESS
        elif speed > fconf[_C.hard_landing_speed]:
            code = HARD_LANDING
    ramp = min(max(1.0 - height / fconf[_C.approach_height], 0.0), 1.0)
    effort = 0.0
    for j in range(4):
        effort += (a[j] - a_hover[j]) * (a[j] - a_hover[j])
    w = _C.weights
    crashed = (code == kn.OUT_OF_BOUNDS or code == kn.TILT or code == kn.NON_FINITE
               or code == HARD_LANDING)  # fmt: skip
    return code, (
        fconf[w],
        -fconf[w + 1] * math.sqrt(ex * ex + ey * ey + ez * ez),
        -fconf[w + 2] * ramp * speed,
        -fconf[w + 3] * 0.5 * (3.0 - (R[0] + R[4] + R[8])),
        -fconf[w + 4] * effort,
        -fconf[w + 5] if crashed else 0.0,
        fconf[w + 6] if code == kn.SUCCESS else 0.0,
    )


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, OBS.pad_error + j] = goals[i, 0, j] - s[j]
    return kn.observe_body(obs, i, OBS.velocity, s, R)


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
    kernel = TaskKernel(kn.fixed_course, _begin, _evaluate, _observe)  # the pad: a course of one
    reset_options: ClassVar[dict[str, int]] = {
        "pad": 1
    }  # one env's pad is a vector (a vector env's: one row per env)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pad", check_vector("pad", self.pad))
        for name in ("start_height", "pad_radius", "landing_height", "landing_speed",
                     "hard_landing_speed", "approach_height", "arena_half_extent",
                     "floor_margin"):  # fmt: skip
            object.__setattr__(self, name, check_number(name, getattr(self, name), low=0.0,
                                                        low_open=True))  # fmt: skip
        object.__setattr__(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))
        if self.hard_landing_speed < self.landing_speed:
            raise ValueError(f"hard_landing_speed ({self.hard_landing_speed}) must be at least "
                             f"landing_speed ({self.landing_speed})")  # fmt: skip
        if self.start.position >= min(self.start_height, self.arena_half_extent):
            raise ValueError(f"start.position ({self.start.position}) must be below start_height "
                             "and arena_half_extent")  # fmt: skip

    def config_values(self, dt: float) -> np.ndarray:
        return np.array([*self.reward.as_array(), self.pad_radius, self.landing_height,
                         self.landing_speed, self.hard_landing_speed,
                         self.approach_height])  # fmt: skip

    def fixed_episode(self):
        return self.plan(None, {})

    def start_center(self) -> np.ndarray:
        return np.array([*self.pad[:2], self.pad[2] + self.start_height, *np.zeros(9)])

    def plan(self, rng, options: dict):
        pad = np.array(check_vector("options['pad']", options.pop("pad", self.pad)))
        half = self.arena_half_extent
        lo = pad - np.array([half, half, self.floor_margin])
        hi = pad + np.array([half, half, self.start_height + 1.0])
        return pad[None, :], lo, hi

    def sample_start(self, rng: np.random.Generator, course: np.ndarray) -> np.ndarray:
        return self.start.sample(rng, course[0] + (0.0, 0.0, self.start_height))

    def info(self, ints: np.ndarray, code: int) -> dict:
        return {"is_success": code == kn.SUCCESS}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        return {"is_success": codes == kn.SUCCESS}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"target": course[0]}


class LandOnPadEnv(QuadEnv):
    """
    ## Description

    Land softly on a pad from a hover about 1.5 m above it (docs/examples/land_on_pad.py).

    ## Observation Space

    {observation_space}

    {observation_table}

    ## Episode End

    ``success`` on the pad (within ``pad_radius``, below ``landing_height``, slower than
    ``landing_speed``); ``hard_landing`` there faster than ``hard_landing_speed`` (a crash);
    ``out_of_bounds`` (the floor is ``floor_margin`` below the pad), ``tilt``, ``non_finite``;
    truncated after 1000 steps (10 s).
    """

    TASK = LandTask


LandOnPadEnv.__doc__ = fill_card(LandOnPadEnv.__doc__, LandTask())


class LandOnPadVectorEnv(QuadVectorEnv):
    TASK = LandTask


def register() -> None:
    """Register ``landing/LandOnPad-v0`` (single and native vector env) with gymnasium."""
    if "landing/LandOnPad-v0" not in gym.registry:
        gym.register("landing/LandOnPad-v0", entry_point=f"{__name__}:LandOnPadEnv",
                     vector_entry_point=f"{__name__}:LandOnPadVectorEnv",
                     max_episode_steps=1000)  # fmt: skip
