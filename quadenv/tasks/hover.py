"""Hover: hold a target position, level and at yaw 0, from a perturbed start (the paper's Section 4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from quadenv._jit import njit
from quadenv.config import check_number, check_vector, from_mapping
from quadenv.conventions import POS_START
from quadenv.envs import kernel as kn
from quadenv.layout import Layout
from quadenv.tasks.base import (
    BODY_ENTRIES,
    ObservationEntry,
    RewardWeights,
    StartDistribution,
    Task,
    TaskKernel,
    check_position,
    check_tilt_limit,
    goal_config,
    goal_step,
    option_array,
)
from quadenv.tasks.terms import REWARD_TERMS

OBSERVATION = (
    ObservationEntry(
        "target_error",
        3,
        "m",
        "target position minus position, inertial",
        labels=("x_target - x", "y_target - y", "z_target - z"),
    ),
    *BODY_ENTRIES,
)
OBS = Layout("obs", [(e.name, e.size, e.description) for e in OBSERVATION]).at
FLOATS = Layout("fbuf", (("prev_dist", 1, "distance to the target after the last step [m]"),),
                start=kn.ROW_LAYOUT.size)  # fmt: skip
CONFIG = Layout("fconf", (
    ("weights", len(REWARD_TERMS), "the reward weights (REWARD_TERMS order)"),
    ("inv_scale2", 1, "1 / proximity_scale^2 [1/m^2]"),
), start=kn.CONF_LAYOUT.size)  # fmt: skip
_F, _C = FLOATS.at, CONFIG.at


def _hover_weights() -> RewardWeights:
    # what PPO trains past the PD cascade with (docs/training.md): every step of flight pays (alive
    # outweighs the position term within 1 m), the linear term pulls from anywhere, proximity
    # ranks the approach by its squared error and rewards holding the target exactly
    return RewardWeights(
        alive=0.5, position=0.5, proximity=1.0, proximity_scale=0.5, attitude=0.2, rates=0.01,
        effort=0.02, crash=10.0,
    )  # fmt: skip


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    s = (fbuf[i, kn.ROW.state], fbuf[i, kn.ROW.state + 1], fbuf[i, kn.ROW.state + 2])
    fbuf[i, _F.prev_dist] = kn.distance_to(kn.goal_point(goals, i, 0), s)


@njit(inline="always")
def _evaluate(i, s, R, a, a_hover, code, elapsed, fbuf, ibuf, goals, fconf):
    code, _, dist, terms = goal_step(s, R, a, a_hover, code, goals, i, 0, 1, fbuf[i, _F.prev_dist],
                                     0.0, fconf, _C.weights, fconf[_C.inv_scale2])  # fmt: skip
    fbuf[i, _F.prev_dist] = dist
    return code, terms


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, OBS.target_error + j] = goals[i, 0, j] - s[POS_START + j]
    return kn.observe_body(obs, i, OBS.velocity, s, R)


@dataclass(frozen=True)
class HoverTask(Task):
    """Configuration of the hover task.

    target: target position [m]. start: the perturbation of the start around the target.
    arena_half_extent: the flight volume is the box target +- this [m] per axis.
    tilt_limit_deg: tilt (angle between body z and inertial z) that ends the episode [deg].
    reward: the weights of the reward terms.
    """

    target: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start: StartDistribution = field(default_factory=StartDistribution)
    arena_half_extent: float = 4.0
    tilt_limit_deg: float = 75.0
    reward: RewardWeights = field(default_factory=_hover_weights)

    observation = OBSERVATION
    reward_terms = REWARD_TERMS
    float_fields = FLOATS
    config_fields = CONFIG
    kernel = TaskKernel(kn.fixed_course, _begin, _evaluate, _observe)
    reset_options: ClassVar[dict[str, int]] = {"target": 1}

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", check_vector("target", self.target))
        object.__setattr__(
            self,
            "arena_half_extent",
            check_number("arena_half_extent", self.arena_half_extent, low=0.0, low_open=True),
        )
        object.__setattr__(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))
        if self.start.position >= self.arena_half_extent:
            raise ValueError(
                f"start.position ({self.start.position}) must be below arena_half_extent "
                f"({self.arena_half_extent})"
            )

    @classmethod
    def from_dict(cls, values) -> HoverTask:
        return from_mapping(cls, values, "hover task")

    def check_limits(self) -> None:
        super().check_limits()
        check_position("target", self.target)
        check_number("arena_half_extent", self.arena_half_extent, high=kn.POSITION_LIMIT)

    def config_values(self, dt: float) -> np.ndarray:
        return np.array(goal_config(self))

    def fixed_episode(self):
        goals = self.goals()
        return (goals, *self.bounds(goals))

    def start_center(self) -> np.ndarray:
        center = np.zeros(12)
        center[0:3] = self.target
        return center

    def plan(self, rng: np.random.Generator, options: dict):
        target = options.pop("target", None)
        if target is not None:
            target = option_array("target", target)
            check_position("options['target']", target)
        goals = self.goals(target)
        return (goals, *self.bounds(goals))

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"target": course[0]}

    def goals(self, target=None) -> np.ndarray:
        """The goal array (1, 3) for a target (default: the configured one)."""
        target = self.target if target is None else check_vector("options['target']", target)
        return np.asarray(target, dtype=np.float64)[None, :]

    def bounds(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return goals[0] - self.arena_half_extent, goals[0] + self.arena_half_extent

    def sample_start(self, rng: np.random.Generator, goals: np.ndarray) -> np.ndarray:
        return self.start.sample(rng, goals[0])
