"""Checkpoint: fly through a sequence of checkpoints in order (the paper's Figure 14)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping
from quadenv.sim.blocks import distance_to, fixed_course, goal_point, observe_body
from quadenv.sim.conventions import POS_START
from quadenv.sim.layout import Layout
from quadenv.sim.rows import (
    CONF_LAYOUT,
    IROW,
    IROW_LAYOUT,
    POSITION_LIMIT,
    ROW,
    ROW_LAYOUT,
    SUCCESS,
)
from quadenv.tasks.base import (
    BODY_ENTRIES,
    GOAL_CONFIG,
    Evaluation,
    ObservationEntry,
    RewardWeights,
    StartDistribution,
    Task,
    TaskKernel,
    check_position,
    check_tilt_limit,
    entry_layout,
    goal_config,
    goal_step,
    njit,
    option_array,
)
from quadenv.tasks.courses import COURSE, COURSE_SIZE, course_config, draw_course, draw_into
from quadenv.tasks.hover import WIND
from quadenv.tasks.terms import REWARD_TERMS

LAYOUTS = ("L", "random")

# The default course: an L in the horizontal plane at 1 m altitude, like Figure 14's (which has no
# numbers): two 1.5 m legs along x, then two along y.
L_COURSE = ((1.5, 0.0, 1.0), (3.0, 0.0, 1.0), (3.0, 1.5, 1.0), (3.0, 3.0, 1.0))


OBSERVATION = (
    ObservationEntry(
        "checkpoint_error",
        3,
        "m",
        "current checkpoint minus position, inertial",
        labels=("x_c - x (current checkpoint)", "y_c - y", "z_c - z"),
    ),
    ObservationEntry(
        "next_checkpoint_error",
        3,
        "m",
        "the checkpoint after it (the last one on the last leg) minus position",
        labels=("x_n - x (the one after; the current at the last)", "y_n - y", "z_n - z"),
    ),
    ObservationEntry(
        "checkpoint_progress",
        1,
        "1",
        "index of the current checkpoint / number of checkpoints",
        0.0,
        1.0,
        noisy=False,
    ),
    *BODY_ENTRIES,
)
OBS_AT = entry_layout(OBSERVATION).at
FLOATS = Layout(
    "fbuf",
    (("prev_dist", 1, "distance to the current checkpoint after the step [m]"),),
    start=ROW_LAYOUT.size,
)
INTS = Layout("ibuf", (("goal", 1, "index of the current checkpoint"),), start=IROW_LAYOUT.size)
CONFIG = Layout(
    "fconf",
    (
        *GOAL_CONFIG,
        ("reach", 1, "reach radius [m]"),
        ("course", COURSE_SIZE, "a random course's (COURSE_FIELDS)"),
    ),
    start=CONF_LAYOUT.size,
)
FLOAT_AT, INT_AT, CONFIG_AT = FLOATS.at, INTS.at, CONFIG.at


@njit(inline="always")
def _course(i, fbuf, ibuf, goals, fconf, draws, course_at, count):
    """The fixed course, or a random one drawn from the env's generator state (layout random):
    the checkpoints of :meth:`CheckpointTask.random_course` and the flight volume of
    :meth:`CheckpointTask.bounds`."""
    if fconf[CONFIG_AT.course + COURSE.random] == 0.0:
        fixed_course(i, fbuf, ibuf, goals, fconf, draws, course_at, count)
    else:
        at = CONFIG_AT.course
        draw_into(i, fbuf, ibuf, goals, fconf, draws, at, 0, ROW.lo, ROW.hi, IROW.count)


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    s = (fbuf[i, ROW.state], fbuf[i, ROW.state + 1], fbuf[i, ROW.state + 2])
    fbuf[i, FLOAT_AT.prev_dist] = distance_to(goal_point(goals, i, 0), s)
    ibuf[i, INT_AT.goal] = 0


@njit(inline="always")
def _evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    goal, count = ibuf[i, INT_AT.goal], ibuf[i, IROW.count]
    prev_dist, reach = fbuf[i, FLOAT_AT.prev_dist], fconf[CONFIG_AT.reach]
    weight, inv_scale2 = CONFIG_AT.weights, fconf[CONFIG_AT.inv_scale2]
    code, goal, dist, terms = goal_step(
        s, R, a, code, goals, i, goal, count, prev_dist, reach, fconf, weight, inv_scale2
    )
    ibuf[i, INT_AT.goal] = goal
    fbuf[i, FLOAT_AT.prev_dist] = dist
    return code, terms


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    goal, count = ibuf[i, INT_AT.goal], ibuf[i, IROW.count]
    after = min(goal + 1, count - 1)
    for j in range(3):
        obs[i, OBS_AT.checkpoint_error + j] = goals[i, goal, j] - s[POS_START + j]
        obs[i, OBS_AT.next_checkpoint_error + j] = goals[i, after, j] - s[POS_START + j]
    obs[i, OBS_AT.checkpoint_progress] = goal / count
    return observe_body(obs, i, OBS_AT.velocity, s, R)


def _checkpoint_weights() -> RewardWeights:
    # what PPO trains to fly every course with (docs/training.md): progress and reach pay for the
    # course, approach (potential-based) for the last centimetres into each checkpoint, a crash
    # costs more than rushing gains, and no alive bonus pays to dawdle before the finish
    return RewardWeights(
        position=0.05,
        progress=10.0,
        reach=10.0,
        approach=10.0,
        proximity_scale=0.2,
        attitude=0.2,
        rates=0.01,
        effort=0.02,
        crash=50.0,
    )


def check_checkpoints(name: str, checkpoints) -> np.ndarray:
    array = np.asarray(checkpoints, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ValueError(f"{name} must have shape (K, 3) with K >= 1, got {np.shape(checkpoints)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf")
    return array


CARD = """
    ## Description

    Fly through a sequence of checkpoints in order, as in the paper's Figure 14. The current
    checkpoint switches to the next when the vehicle comes within ``reach_radius`` = 0.2 m of it;
    reaching the last one is success. Physics, control period and action modes as in
    :class:`HoverEnv` (the paper's model with its errata fixed, RK4, 100 Hz control).

    The default course is an L at 1 m altitude like Figure 14's (our numbers, which the figure
    lacks): from (0, 0, 1) through (1.5, 0, 1), (3, 0, 1), (3, 1.5, 1) to (3, 3, 1).
    ``layout="random"`` draws a course of ``num_checkpoints`` = 4 legs of 1 to 2 m from
    ``np_random`` at every reset; ``checkpoints=[[x, y, z], ...]`` fixes a course of one's own.

    ## Action Space

    {action_space}

    ## Observation Space

    {observation_space} Names and
    slices: ``env.unwrapped.observation_layout``.

    {observation_table}

    ``info`` holds ``state``, ``reward_terms``, ``checkpoint_index``, ``is_success`` and, where the
    episode ended, ``termination_reason``.

    ## Rewards

    Weighted named terms as in :class:`HoverEnv`, logged weighted in ``info["reward_terms"]``:

    | Term | Per step | Weight |
    |------|----------|--------|
    | progress | decrease of the distance d to the current checkpoint over the step [m] | 10.0 |
    | reach | 1 when a checkpoint is reached | 10.0 |
    | approach | increase of 1 / (1 + (d / proximity_scale)^2) over the step (scale 0.2 m) | 10.0 |
    | position | -distance to the current checkpoint [m] | 0.05 |
    | attitude | -(1 - cos of the rotation angle from level, yaw 0) | 0.2 |
    | rates | -norm of the body rates [rad/s] | 0.01 |
    | effort | -squared distance of the action from the hover action | 0.02 |
    | crash | -1 on a crash termination | 50.0 |
    | alive, proximity, velocity | (terms of :class:`quadenv.tasks.RewardWeights`) | 0 |

    Flying the default course (6 m) earns about 60 in progress, 40 in reach bonuses and about 20
    in approach. Progress and approach are potential-based (the change of a function of the
    distance over the step; at a checkpoint switch the distance is taken to the new one only from
    the next step on), so they pay for getting closer, never for lingering; there is no alive
    bonus, which would pay for delaying the finish that ends the episode (docs/training.md).

    ## Starting State

    At rest and level at (0, 0, 1), perturbed within 0.1 m per axis, 5 degrees per Euler angle,
    0.1 m/s and 0.1 rad/s per component (the paper's method assumes a level, still start).
    ``reset(options={"state": s})`` starts from a given 12-state (within the limits of
    :class:`HoverEnv`'s), ``options={"checkpoints": (K, 3)}`` flies a given course.

    ## Episode End

    ### Termination
    1. ``success``: the last checkpoint is reached (``info["is_success"] = True``);
    2. ``out_of_bounds``: the vehicle leaves the bounding box of start and course grown by 2 m;
    3. ``tilt``: the tilt exceeds ``tilt_limit_deg`` = 75 degrees (below 90, where W_eta is
       singular, erratum E1);
    4. ``non_finite``: the integration produced a non-finite or diverging state (the last one is
       kept).

    ### Truncation
    The time limit: 2000 steps (20 s).

    ## Arguments

    ``gymnasium.make("quadenv/Checkpoint-v0", action_mode="thrust_torque", ..., **task)`` with the
    arguments of :class:`HoverEnv` and the task keywords of :class:`quadenv.tasks.CheckpointTask`:
    ``start_position``, ``start``, ``layout`` (``"L"`` or ``"random"``), ``checkpoints``,
    ``num_checkpoints``, ``leg_length``, ``max_climb``, ``reach_radius``, ``arena_margin``,
    ``tilt_limit_deg``, ``reward``; or ``task=CheckpointTask(...)``.

    ## Version History

    * v0: initial release.
    """


@dataclass(frozen=True)
class CheckpointTask(Task):
    """Configuration of the checkpoint task.

    start_position: nominal start [m] (at rest, level); start: its perturbation (small by default:
    the paper's method assumes a level, still start).
    layout: ``"L"`` (the default course ``L_COURSE``) or ``"random"`` (``num_checkpoints`` legs
    of length within ``leg_length`` [m], headings turning by at most 90 degrees between legs and
    climbing at most ``max_climb`` [m] per leg, drawn from ``np_random`` at every reset).
    checkpoints: a fixed course (K, 3) [m]; overrides ``layout``.
    reach_radius: the current checkpoint counts as reached within this distance [m].
    arena_margin: the flight volume is the bounding box of start and course grown by this [m].
    """

    start_position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start: StartDistribution = field(
        default_factory=lambda: StartDistribution(position=0.1, angle_deg=5.0, velocity=0.1, rate=0.1)
    )
    layout: str = "L"
    checkpoints: tuple | None = None
    num_checkpoints: int = 4
    leg_length: tuple[float, float] = (1.0, 2.0)
    max_climb: float = 0.5
    reach_radius: float = 0.2
    arena_margin: float = 2.0
    tilt_limit_deg: float = 75.0
    reward: RewardWeights = field(default_factory=_checkpoint_weights)

    observation = OBSERVATION
    reward_terms = REWARD_TERMS
    termination_reasons = ("success", *Task.termination_reasons)
    float_fields = FLOATS
    int_fields = INTS
    config_fields = CONFIG
    kernel = TaskKernel(_course, _begin, _evaluate, _observe)
    reset_options: ClassVar[dict[str, int]] = {"checkpoints": 2}
    evaluation = Evaluation(
        goal_error="checkpoint_error",
        headline="completion_time",
        success="reason",
        error_to="current_point",
        current_point="checkpoint_index",
        goal_switch="checkpoint_progress",
        suites={
            "checkpoint_L": {},  # the default L course of Figure 14's kind
            "checkpoint_random": {"kwargs": {"layout": "random"}},  # 4 random legs per episode
            "checkpoint_wind": {"kwargs": {"disturbances": dict(WIND)}},  # the L course in wind
        },
        reference_policy="tracker",
    )
    card = CARD

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "start_position", check_vector("start_position", self.start_position))
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        if self.checkpoints is not None:
            course = check_checkpoints("checkpoints", self.checkpoints)
            set_(self, "checkpoints", tuple(tuple(row) for row in course.tolist()))
        if (
            isinstance(self.num_checkpoints, bool)
            or not isinstance(self.num_checkpoints, int)
            or (self.num_checkpoints < 1)
        ):
            raise ValueError(f"num_checkpoints must be a positive integer, got {self.num_checkpoints!r}")
        lo, hi = check_vector("leg_length", self.leg_length, 2)
        if not 0.0 < lo <= hi:
            raise ValueError(f"leg_length must be (min, max) with 0 < min <= max, got {self.leg_length}")
        set_(self, "leg_length", (lo, hi))
        set_(self, "max_climb", check_number("max_climb", self.max_climb, low=0.0))
        for name in ("reach_radius", "arena_margin"):
            set_(self, name, check_number(name, getattr(self, name), low=0.0, low_open=True))
        set_(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))

    @classmethod
    def from_dict(cls, values) -> CheckpointTask:
        return from_mapping(cls, values, "checkpoint task")

    def check_limits(self) -> None:
        super().check_limits()
        check_position("start_position", self.start_position)
        check_number("arena_margin", self.arena_margin, high=POSITION_LIMIT)
        if self.checkpoints is not None:
            check_position("checkpoints", self.checkpoints)
        reach = abs(np.asarray(self.start_position)).max() + self.num_checkpoints * self.leg_length[1]
        if self.layout == "random" and reach > POSITION_LIMIT:
            raise ValueError(
                f"a random course of num_checkpoints={self.num_checkpoints} legs of up to "
                f"leg_length={self.leg_length[1]} m reaches beyond {POSITION_LIMIT:g} m"
            )

    def config_values(self, dt: float) -> np.ndarray:
        course = course_config(
            self.draws_course,
            self.num_checkpoints,
            self.leg_length,
            self.max_climb,
            self.start_position,
            self.arena_margin,
        )
        return np.array([*goal_config(self), self.reach_radius, *course])

    @property
    def capacity(self) -> int:
        return self.max_checkpoints

    def fixed_episode(self):
        if self.draws_course:
            return None
        goals = self.goals(None)
        return (goals, *self.bounds(goals))

    @property
    def draws_course(self) -> bool:
        """Whether every episode flies a course of its own (layout random, no checkpoints)."""
        return self.checkpoints is None and self.layout == "random"

    def plan(self, rng: np.random.Generator, options: dict):
        course = options.pop("checkpoints", None)
        if course is not None:
            course = option_array("checkpoints", course)
            check_position("options['checkpoints']", course)
        goals = self.goals(rng, course)
        return (goals, *self.bounds(goals))

    def info(self, ints: np.ndarray, code: int) -> dict:
        return {"checkpoint_index": ints.item(INT_AT.goal), "is_success": code == SUCCESS}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        return {"checkpoint_index": ibuf[:, INT_AT.goal].copy(), "is_success": codes == SUCCESS}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"checkpoints": course, "current_checkpoint": int(ints[INT_AT.goal])}

    @property
    def max_checkpoints(self) -> int:
        if self.checkpoints is not None:
            return len(self.checkpoints)
        return len(L_COURSE) if self.layout == "L" else self.num_checkpoints

    def goals(self, rng: np.random.Generator, checkpoints=None) -> np.ndarray:
        """The course for an episode (K, 3): given, fixed, or drawn from ``rng``."""
        if checkpoints is not None:
            return check_checkpoints("options['checkpoints']", checkpoints)
        if self.checkpoints is not None:
            return np.array(self.checkpoints)
        if self.layout == "L":
            return np.array(L_COURSE)
        return self.random_course(rng)

    def random_course(self, rng: np.random.Generator) -> np.ndarray:
        """A course of ``num_checkpoints`` legs: the first heading uniform in [-pi, pi), each
        later one turned by a uniform in [-pi/2, pi/2), each leg's length and climb uniform in
        ``leg_length`` and +-``max_climb``, from ``3 num_checkpoints`` doubles of ``rng``
        (:func:`quadenv.tasks.courses.random_course`, which the kernel runs on the generator's
        state: the same course)."""
        start, legs, climb = self.start_position, self.leg_length, self.max_climb
        return draw_course(rng, self.num_checkpoints, start, legs, climb)

    def bounds(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = np.vstack([goals, np.asarray(self.start_position)[None, :]])
        return points.min(axis=0) - self.arena_margin, points.max(axis=0) + self.arena_margin
