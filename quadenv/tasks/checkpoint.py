"""Checkpoint: fly through a sequence of checkpoints in order (the paper's Figure 14)."""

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
from quadenv.tasks.courses import COURSE, COURSE_FIELDS, course_config, draw_course, draw_into
from quadenv.tasks.terms import REWARD_TERMS

LAYOUTS = ("L", "random")

# The default course: an L in the horizontal plane at 1 m altitude, like Figure 14's (which has no
# numbers): two 1.5 m legs along x, then two along y.
L_COURSE = ((1.5, 0.0, 1.0), (3.0, 0.0, 1.0), (3.0, 1.5, 1.0), (3.0, 3.0, 1.0))


OBSERVATION = (
    ObservationEntry("checkpoint_error", 3, "m", "current checkpoint minus position, inertial",
                     labels=("x_c - x (current checkpoint)", "y_c - y", "z_c - z")),
    ObservationEntry("next_checkpoint_error", 3, "m",
                     "the checkpoint after it (the last one on the last leg) minus position",
                     labels=("x_n - x (the one after; the current at the last)", "y_n - y",
                             "z_n - z")),
    ObservationEntry("checkpoint_progress", 1, "1",
                     "index of the current checkpoint / number of checkpoints", 0.0, 1.0,
                     noisy=False),
    *BODY_ENTRIES,
)  # fmt: skip
OBS = Layout("obs", [(e.name, e.size, e.description) for e in OBSERVATION]).at
FLOATS = Layout("fbuf", (("prev_dist", 1, "distance to the current checkpoint after the step [m]"),),
                start=kn.ROW_LAYOUT.size)  # fmt: skip
INTS = Layout("ibuf", (("goal", 1, "index of the current checkpoint"),), start=kn.IROW_LAYOUT.size)
CONFIG = Layout("fconf", (
    ("weights", len(REWARD_TERMS), "the reward weights (REWARD_TERMS order)"),
    ("inv_scale2", 1, "1 / proximity_scale^2 [1/m^2]"),
    ("reach", 1, "reach radius [m]"),
    ("course", sum(size for _, size, _ in COURSE_FIELDS), "a random course's (COURSE_FIELDS)"),
), start=kn.CONF_LAYOUT.size)  # fmt: skip
_F, _I, _C = FLOATS.at, INTS.at, CONFIG.at


@njit(inline="always")
def _course(i, fbuf, ibuf, goals, fconf, draws, course_at, count):
    """The fixed course, or a random one drawn from the env's generator state (layout random):
    the checkpoints of :meth:`CheckpointTask.random_course` and the flight volume of
    :meth:`CheckpointTask.bounds`."""
    if fconf[_C.course + COURSE.random] == 0.0:
        kn.fixed_course(i, fbuf, ibuf, goals, fconf, draws, course_at, count)
    else:
        draw_into(i, fbuf, ibuf, goals, fconf, draws, _C.course, 0, kn.ROW.lo, kn.ROW.hi,
                  kn.IROW.count)  # fmt: skip


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    s = (fbuf[i, kn.ROW.state], fbuf[i, kn.ROW.state + 1], fbuf[i, kn.ROW.state + 2])
    fbuf[i, _F.prev_dist] = kn.distance_to(kn.goal_point(goals, i, 0), s)
    ibuf[i, _I.goal] = 0


@njit(inline="always")
def _evaluate(i, s, R, a, a_hover, code, elapsed, fbuf, ibuf, goals, fconf):
    code, g, dist, terms = goal_step(s, R, a, a_hover, code, goals, i, ibuf[i, _I.goal],
                                     ibuf[i, kn.IROW.count], fbuf[i, _F.prev_dist], fconf[_C.reach],
                                     fconf, _C.weights, fconf[_C.inv_scale2])  # fmt: skip
    ibuf[i, _I.goal] = g
    fbuf[i, _F.prev_dist] = dist
    return code, terms


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    g, count = ibuf[i, _I.goal], ibuf[i, kn.IROW.count]
    nxt = min(g + 1, count - 1)
    for j in range(3):
        obs[i, OBS.checkpoint_error + j] = goals[i, g, j] - s[POS_START + j]
        obs[i, OBS.next_checkpoint_error + j] = goals[i, nxt, j] - s[POS_START + j]
    obs[i, OBS.checkpoint_progress] = g / count
    return kn.observe_body(obs, i, OBS.velocity, s, R)


def _checkpoint_weights() -> RewardWeights:
    # what PPO trains to fly every course with (docs/training.md): progress and reach pay for the
    # course, approach (potential-based) for the last centimetres into each checkpoint, a crash
    # costs more than rushing gains, and no alive bonus pays to dawdle before the finish
    return RewardWeights(
        position=0.05, progress=10.0, reach=10.0, approach=10.0, proximity_scale=0.2,
        attitude=0.2, rates=0.01, effort=0.02, crash=50.0,
    )  # fmt: skip


def check_checkpoints(name: str, checkpoints) -> np.ndarray:
    array = np.asarray(checkpoints, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ValueError(f"{name} must have shape (K, 3) with K >= 1, got {np.shape(checkpoints)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf")
    return array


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
        check_number("arena_margin", self.arena_margin, high=kn.POSITION_LIMIT)
        if self.checkpoints is not None:
            check_position("checkpoints", self.checkpoints)
        reach = abs(np.asarray(self.start_position)).max() + self.num_checkpoints * self.leg_length[1]
        if self.layout == "random" and reach > kn.POSITION_LIMIT:
            raise ValueError(
                f"a random course of num_checkpoints={self.num_checkpoints} legs of up to "
                f"leg_length={self.leg_length[1]} m reaches beyond {kn.POSITION_LIMIT:g} m"
            )

    def config_values(self, dt: float) -> np.ndarray:
        course = course_config(self.kernel_draws_course(), self.num_checkpoints, self.leg_length,
                               self.max_climb, self.start_position, self.arena_margin)  # fmt: skip
        return np.array([*goal_config(self), self.reach_radius, *course])

    @property
    def capacity(self) -> int:
        return self.max_checkpoints

    def fixed_episode(self):
        if self.kernel_draws_course():
            return None
        goals = self.goals(None)
        return (goals, *self.bounds(goals))

    def kernel_draws_course(self) -> bool:
        return self.checkpoints is None and self.layout == "random"

    def plan(self, rng: np.random.Generator, options: dict):
        course = options.pop("checkpoints", None)
        if course is not None:
            course = option_array("checkpoints", course)
            check_position("options['checkpoints']", course)
        goals = self.goals(rng, course)
        return (goals, *self.bounds(goals))

    def info(self, ints: np.ndarray, code: int) -> dict:
        return {"checkpoint_index": ints.item(_I.goal), "is_success": code == kn.SUCCESS}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        return {"checkpoint_index": ibuf[:, _I.goal].copy(), "is_success": codes == kn.SUCCESS}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"checkpoints": course, "current_checkpoint": int(ints[_I.goal])}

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
        return draw_course(rng, self.num_checkpoints, self.start_position, self.leg_length,
                           self.max_climb)  # fmt: skip

    def bounds(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = np.vstack([goals, np.asarray(self.start_position)[None, :]])
        return points.min(axis=0) - self.arena_margin, points.max(axis=0) + self.arena_margin

    def sample_start(self, rng: np.random.Generator, goals: np.ndarray) -> np.ndarray:
        return self.start.sample(rng, self.start_position)
