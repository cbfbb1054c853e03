"""Track: follow a time-parameterised reference trajectory (the paper's Section 5 as a task).

The reference (:mod:`quadenv.trajectory`) is jounce legs through waypoints (Eq. 28 with E9,
Section 5.1), a figure eight or a helix. Observation entries of the task, in this order, before
the entries every task ends with (``velocity``, ``rotation``, ``rates``, optionally
``last_action``), at t = (steps elapsed in the episode) * dt:

* ``position_error`` (3): r_ref(t) - r [m];
* ``velocity_error`` (3): v_ref(t) - v [m/s];
* ``reference_acceleration`` (3): a_ref(t) [m/s^2], the feed-forward of Eqs. 25-27;
* ``lookahead_error`` (3 per look-ahead time tau_k): r_ref(t + tau_k) - r [m].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping
from quadenv.tasks.base import StartDistribution, check_tilt_limit
from quadenv.tasks.checkpoint import L_COURSE, CheckpointTask, check_checkpoints
from quadenv.trajectory import (
    TRAJECTORY_KINDS,
    duration,
    kind_index,
    pack_parameters,
    phase_warp,
    reference_states,
)

TRACK_REWARD_TERMS = (
    "alive", "tracking", "proximity", "velocity_error", "attitude", "rates", "effort", "crash",
)  # fmt: skip

# The task's own observation entries (name, size per look-ahead time or fixed), in order.
TRACK_OBSERVATION = (("position_error", 3), ("velocity_error", 3), ("reference_acceleration", 3))
COMMON_OBSERVATION = (("velocity", 3), ("rotation", 9), ("rates", 3))

_PERIODIC = ("figure_eight", "helix")
_MAX_LOOKAHEAD = 10.0  # [s]


@dataclass(frozen=True)
class TrackRewardWeights:
    """Weights of the Track task's reward terms; the reward is their weighted sum per step.

    ``alive`` (constant), ``tracking`` (minus the position error |r_ref(t) - r| [m]),
    ``proximity`` (``1 / (1 + (e / proximity_scale)^2)`` of that error: bounded, ~ minus the
    squared error near the reference, so it ranks flights by their RMS error), ``velocity_error``
    (minus |v_ref(t) - v| [m/s]), ``attitude`` (minus ``1 - cos`` of the rotation angle from the
    level, yaw-0 attitude), ``rates`` (minus the norm of the body rates [rad/s]), ``effort``
    (minus the squared distance of the action from the hover action), ``crash`` (minus 1 on a
    crash termination). ``proximity_scale`` [m] (1 mm to 1e6 m) is a length, not a weight.
    """

    alive: float = 0.5
    tracking: float = 0.5
    proximity: float = 1.0
    velocity_error: float = 0.1
    attitude: float = 0.2
    rates: float = 0.01
    effort: float = 0.02
    crash: float = 10.0
    proximity_scale: float = 0.2

    def __post_init__(self) -> None:
        for name in TRACK_REWARD_TERMS:
            object.__setattr__(
                self, name, check_number(f"reward weight {name}", getattr(self, name), low=0.0)
            )
        scale = check_number("reward.proximity_scale", self.proximity_scale, low=1e-3, high=1e6)
        object.__setattr__(self, "proximity_scale", scale)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in TRACK_REWARD_TERMS])


def _positive(name: str, value) -> float:
    return check_number(name, value, low=0.0, low_open=True)


@dataclass(frozen=True)
class TrackTask:
    """Configuration of the track task.

    trajectory: ``"course"`` (jounce legs from ``start_position`` through ``checkpoints``, default
    an L like the checkpoint task's ``L_COURSE``), ``"random"`` (a course drawn per episode as
    :meth:`CheckpointTask.random_course` draws it: ``num_checkpoints`` legs of length within
    ``leg_length`` [m], climbing at most ``max_climb`` [m] each), ``"figure_eight"`` or ``"helix"``.
    jounce_b, jounce_c: the lobe length b [s] and coast c [s] of every leg (Section 5.1's example
    values); max_speed: when above 0, a leg coasts longer where its plateau speed would exceed it
    [m/s]; final_hold: the episode goes on this long after the course ends [s].
    figure_eight_size: its half-widths along x and y [m]; helix_radius [m]; helix_climb: per turn
    [m]; period: of both periodic shapes [s]; ramp: the time in which their phase rate rises from
    rest to full [s]; duration: their episode length [s].
    start_position: where the reference starts [m]; start: the vehicle's perturbation around it
    (small, as the checkpoint task's). lookahead: times tau_k [s] of the ``lookahead_error``
    entries. arena_margin: the flight volume is the box around the whole reference grown by this
    [m]. tilt_limit_deg: tilt that ends the episode [deg]. reward: :class:`TrackRewardWeights`.
    """

    trajectory: str = "course"
    checkpoints: tuple | None = None
    num_checkpoints: int = 4
    leg_length: tuple[float, float] = (1.0, 2.0)
    max_climb: float = 0.5
    jounce_b: float = 0.5
    jounce_c: float = 2.0
    max_speed: float = 0.0
    final_hold: float = 1.0
    figure_eight_size: tuple[float, float] = (1.5, 0.75)
    helix_radius: float = 1.0
    helix_climb: float = 0.25
    period: float = 10.0
    ramp: float = 2.0
    duration: float = 20.0
    start_position: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start: StartDistribution = field(
        default_factory=lambda: StartDistribution(position=0.1, angle_deg=5.0, velocity=0.1, rate=0.1)
    )
    lookahead: tuple[float, ...] = (0.25, 0.5, 1.0)
    arena_margin: float = 2.0
    tilt_limit_deg: float = 75.0
    reward: TrackRewardWeights = field(default_factory=TrackRewardWeights)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.trajectory not in TRAJECTORY_KINDS:
            raise ValueError(f"trajectory must be one of {TRAJECTORY_KINDS}, got {self.trajectory!r}")
        set_(self, "start_position", check_vector("start_position", self.start_position))
        if self.checkpoints is not None:
            course = check_checkpoints("checkpoints", self.checkpoints)
            set_(self, "checkpoints", tuple(tuple(row) for row in course.tolist()))
        # the random course's settings, checked as the checkpoint task checks them
        self._random_course_task()
        lo, hi = check_vector("leg_length", self.leg_length, 2)
        set_(self, "leg_length", (lo, hi))
        set_(self, "max_climb", check_number("max_climb", self.max_climb, low=0.0))
        for name in ("jounce_b", "helix_radius", "period", "duration", "arena_margin"):
            set_(self, name, _positive(name, getattr(self, name)))
        for name in ("jounce_c", "max_speed", "final_hold", "ramp"):
            set_(self, name, check_number(name, getattr(self, name), low=0.0))
        set_(self, "helix_climb", check_number("helix_climb", self.helix_climb))
        size = check_vector("figure_eight_size", self.figure_eight_size, 2)
        if min(size) <= 0.0:
            raise ValueError(f"figure_eight_size must be two positive numbers, got {size!r}")
        set_(self, "figure_eight_size", size)
        lookahead = self.lookahead
        if isinstance(lookahead, (int, float)) or not hasattr(lookahead, "__len__"):
            raise ValueError(f"lookahead must be a sequence of times [s], got {lookahead!r}")
        times = [check_number(f"lookahead[{k}]", tau, low=0.0, high=_MAX_LOOKAHEAD)
                 for k, tau in enumerate(lookahead)]  # fmt: skip
        set_(self, "lookahead", tuple(times))
        set_(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))

    @classmethod
    def from_dict(cls, values) -> TrackTask:
        return from_mapping(cls, values, "track task")

    def _random_course_task(self) -> CheckpointTask:
        return CheckpointTask(
            start_position=self.start_position, layout="random", num_checkpoints=self.num_checkpoints,
            leg_length=self.leg_length, max_climb=self.max_climb,
        )  # fmt: skip

    # The reference -------------------------------------------------------------------------
    @property
    def kind(self) -> int:
        """The index of ``trajectory`` in :data:`~quadenv.trajectory.TRAJECTORY_KINDS`."""
        return kind_index(self.trajectory)

    @property
    def periodic(self) -> bool:
        return self.trajectory in _PERIODIC

    @property
    def max_points(self) -> int:
        """The most rows :meth:`points` returns (start included)."""
        if self.periodic:
            return 1
        if self.trajectory == "random":
            return self.num_checkpoints + 1
        return 1 + len(self.checkpoints if self.checkpoints is not None else L_COURSE)

    def parameters(self) -> np.ndarray:
        """The packed trajectory parameters (TCONF_SIZE,), laid out as ``trajectory.TCONF_FIELDS``."""
        return pack_parameters(self)

    def points(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The episode's points (count, 3): the start first, then the waypoints of a course (drawn
        from ``rng`` for ``"random"``, the numbers CheckpointTask.random_course draws); the start
        alone for the periodic shapes."""
        start = np.asarray(self.start_position, dtype=np.float64)[None, :]
        if self.periodic:
            return start.copy()
        if self.trajectory == "random":
            if rng is None:
                raise ValueError("trajectory 'random' needs an rng to draw the course from")
            waypoints = self._random_course_task().random_course(rng)
        else:
            waypoints = np.array(self.checkpoints if self.checkpoints is not None else L_COURSE)
        return np.vstack([start, waypoints])

    def reference(self, t, points: np.ndarray) -> np.ndarray:
        """The reference (..., 9) at times t [s]: position, velocity, acceleration."""
        return reference_states(t, points, self.kind, self.parameters())

    def trajectory_duration(self, points: np.ndarray) -> float:
        """The course's flight time, or the periodic shapes' ``duration`` [s]."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        return float(duration(points, points.shape[0], self.kind, self.parameters(), 0))

    def episode_duration(self, points: np.ndarray) -> float:
        """How long an episode lasts [s]: the trajectory, plus ``final_hold`` after a course."""
        extra = 0.0 if self.periodic else self.final_hold
        return self.trajectory_duration(points) + extra

    def bounds(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The flight volume (lo, hi) (3,) [m]: the box around the whole reference over the
        episode, look-ahead included, grown by ``arena_margin``. Closed form: a jounce leg moves
        monotonically from one waypoint to the next; the figure eight spans +-its half-widths;
        the helix spans its circle and climbs to its height at the episode's end."""
        points = np.asarray(points, dtype=np.float64)
        if not self.periodic:
            lo, hi = points.min(axis=0), points.max(axis=0)
        else:
            r0 = points[0]
            if self.trajectory == "figure_eight":
                half = np.array([*self.figure_eight_size, 0.0])
                lo, hi = r0 - half, r0 + half
            else:
                radius = self.helix_radius
                horizon = self.episode_duration(points) + max(self.lookahead, default=0.0)
                turns = phase_warp(horizon, self.ramp)[0] / self.period
                rise = self.helix_climb * turns
                lo = r0 + np.array([-radius, 0.0, min(rise, 0.0)])
                hi = r0 + np.array([radius, 2.0 * radius, max(rise, 0.0)])
        return lo - self.arena_margin, hi + self.arena_margin

    def sample_start(self, rng: np.random.Generator, points: np.ndarray) -> np.ndarray:
        """The 12-state of an episode's start: the perturbation around the reference's start."""
        return self.start.sample(rng, points[0])

    # The observation -----------------------------------------------------------------------
    def observation_entries(self) -> tuple[tuple[str, int], ...]:
        """The task's own observation entries (name, size) in order, before the common ones."""
        return (*TRACK_OBSERVATION, ("lookahead_error", 3 * len(self.lookahead)))


def observation_layout(task: TrackTask, include_last_action: bool) -> dict[str, slice]:
    """Name -> slice of the Track observation vector (the task's entries, then the common ones)."""
    names = [*task.observation_entries(), *COMMON_OBSERVATION]
    if include_last_action:
        names.append(("last_action", 4))
    layout, start = {}, 0
    for name, size in names:
        layout[name] = slice(start, start + size)
        start += size
    return layout
