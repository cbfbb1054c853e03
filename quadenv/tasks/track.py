"""Track: follow a time-parameterised reference trajectory (the paper's Section 5 as a task).

The reference (:mod:`quadenv.sim.trajectory`) is jounce legs through waypoints (Eq. 28 with E9,
Section 5.1), a figure eight or a helix. Observation entries of the task, in this order, before
the entries every task ends with (``velocity``, ``rotation``, ``rates``, optionally
``last_action``), at t = (steps elapsed in the episode) * dt:

* ``position_error`` (3): r_ref(t) - r [m];
* ``velocity_error`` (3): v_ref(t) - v [m/s];
* ``reference_acceleration`` (3): a_ref(t) [m/s^2], the feed-forward of Eqs. 25-27;
* ``lookahead_error`` (3 per look-ahead time tau_k): r_ref(t + tau_k) - r [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping
from quadenv.sim.blocks import fixed_course, hover_action_distance, observe_body
from quadenv.sim.conventions import POS_START, RATES_START, VEL_START
from quadenv.sim.layout import Layout
from quadenv.sim.rows import CONF_LAYOUT, IROW, POSITION_LIMIT, ROW
from quadenv.sim.trajectory import (
    TCONF_SIZE,
    TRAJECTORY_KINDS,
    duration,
    kind_index,
    pack_parameters,
    phase_warp,
    reference_state,
    reference_states,
)
from quadenv.tasks.base import (
    BODY_ENTRIES,
    Evaluation,
    ObservationEntry,
    StartDistribution,
    Task,
    TaskKernel,
    Weights,
    check_position,
    check_tilt_limit,
    crashed,
    entry_layout,
    njit,
    norm3,
    proximity,
    tilt_cost,
)
from quadenv.tasks.checkpoint import L_COURSE, CheckpointTask, check_checkpoints
from quadenv.tasks.courses import COURSE, COURSE_SIZE, course_config, draw_into
from quadenv.tasks.hover import WIND

TRACK_REWARD_TERMS = (
    "alive",
    "tracking",
    "proximity",
    "velocity_error",
    "attitude",
    "rates",
    "effort",
    "crash",
)


_PERIODIC = ("figure_eight", "helix")
_MAX_LOOKAHEAD = 10.0  # [s]
MAX_LOOKAHEAD_TIMES = 8

_ENTRIES = (
    ObservationEntry(
        "position_error",
        3,
        "m",
        "r_ref(t) - r, inertial",
        labels=("x_ref(t) - x", "y_ref(t) - y", "z_ref(t) - z"),
    ),
    ObservationEntry(
        "velocity_error",
        3,
        "m/s",
        "v_ref(t) - v, inertial",
        labels=("vx_ref(t) - vx", "vy_ref(t) - vy", "vz_ref(t) - vz"),
    ),
    ObservationEntry(
        "reference_acceleration",
        3,
        "m/s^2",
        "a_ref(t), inertial (the feed-forward)",
        labels=("ax_ref(t)", "ay_ref(t)", "az_ref(t)"),
    ),
)
# where the entries before the look-ahead errors go (the look-ahead errors follow them)
OBS_AT = entry_layout(_ENTRIES).at
LOOKAHEAD_AT = entry_layout(_ENTRIES).size
REFERENCE_WIDTH = 9  # the reference now in a row of the table: position, velocity, acceleration

# The task's configuration in fconf, after the step's.
CONFIG = Layout(
    "fconf",
    (
        ("weights", TRACK_REWARD_TERMS, "the reward weights (TRACK_REWARD_TERMS order)"),
        ("inv_scale2", 1, "1 / proximity_scale^2 [1/m^2]"),
        ("dt", 1, "the control period [s]: the reference's time is the episode's steps times dt"),
        ("kind", 1, "the trajectory kind, an index of TRAJECTORY_KINDS (as a float)"),
        ("lookaheads", 1, "look-ahead times in use (as a float)"),
        ("lookahead", MAX_LOOKAHEAD_TIMES, "the look-ahead times [s]"),
        ("trajectory", TCONF_SIZE, "the trajectory's parameters (quadenv.sim.trajectory.TCONF_FIELDS)"),
        ("table_at", 1, "where the reference table starts in fconf (after the fixed course)"),
        (
            "table_rows",
            1,
            "its rows, one per step of the episode (0: no table, the reference is computed at"
            " every step: a course drawn per episode)",
        ),
        ("table_width", 1, "floats per row: the reference now (9), then the look-ahead points (3 each)"),
        ("course", COURSE_SIZE, "a random course's (COURSE_FIELDS)"),
    ),
    start=CONF_LAYOUT.size,
)
CONFIG_AT = CONFIG.at
WEIGHT = CONFIG_AT.weights


@njit(nogil=True)
def _reference(t, i, ibuf, goals, fconf):
    """Env i's reference at time t: position, velocity, acceleration (a 9-tuple). Not inlined:
    the batch loops read the table where they can, and this function's code would crowd them."""
    kind = int(fconf[CONFIG_AT.kind])
    return reference_state(t, goals[i], ibuf[i, IROW.count], kind, fconf, CONFIG_AT.trajectory)


@njit(inline="always")
def _now(elapsed, i, ibuf, goals, fconf):
    """The reference at the episode's step ``elapsed``: from the table where the batch flies one
    reference (the values computed at batch construction, by the same function at the same
    times), else computed."""
    if elapsed < int(fconf[CONFIG_AT.table_rows]):
        p = int(fconf[CONFIG_AT.table_at]) + elapsed * int(fconf[CONFIG_AT.table_width])
        return (
            fconf[p],
            fconf[p + 1],
            fconf[p + 2],
            fconf[p + 3],
            fconf[p + 4],
            fconf[p + 5],
            fconf[p + 6],
            fconf[p + 7],
            fconf[p + 8],
        )
    return _reference(elapsed * fconf[CONFIG_AT.dt], i, ibuf, goals, fconf)


@njit(inline="always")
def _ahead(elapsed, k, i, ibuf, goals, fconf):
    """The reference's position at look-ahead time k after the step ``elapsed``."""
    if elapsed < int(fconf[CONFIG_AT.table_rows]):
        row = int(fconf[CONFIG_AT.table_at]) + elapsed * int(fconf[CONFIG_AT.table_width])
        p = row + REFERENCE_WIDTH + 3 * k
        return fconf[p], fconf[p + 1], fconf[p + 2]
    t = elapsed * fconf[CONFIG_AT.dt] + fconf[CONFIG_AT.lookahead + k]
    q = _reference(t, i, ibuf, goals, fconf)
    return q[0], q[1], q[2]


@njit(inline="always")
def _course(i, fbuf, ibuf, goals, fconf, draws, course_at, count):
    """The fixed points, or a random course drawn from the env's generator state (trajectory
    random): the start, then the waypoints of CheckpointTask.random_course, and the flight
    volume of :meth:`TrackTask.bounds`."""
    at = CONFIG_AT.course
    if fconf[at + COURSE.random] == 0.0:
        fixed_course(i, fbuf, ibuf, goals, fconf, draws, course_at, count)
        return
    for j in range(3):  # the reference's start, then its waypoints
        goals[i, 0, j] = fconf[at + COURSE.start_position + j]
    draw_into(i, fbuf, ibuf, goals, fconf, draws, at, 1, ROW.lo, ROW.hi, IROW.count)


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    """Nothing of its own to set: the reference's clock is the episode's step count."""


@njit(inline="always")
def _evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    r = _now(elapsed, i, ibuf, goals, fconf)
    x = POS_START
    ex, ey, ez = r[0] - s[x], r[1] - s[x + 1], r[2] - s[x + 2]
    e_p = math.sqrt(ex * ex + ey * ey + ez * ez)
    v = VEL_START
    ux, uy, uz = r[3] - s[v], r[4] - s[v + 1], r[5] - s[v + 2]
    e_v = math.sqrt(ux * ux + uy * uy + uz * uz)
    terms = (
        fconf[WEIGHT.alive],
        -fconf[WEIGHT.tracking] * e_p,
        fconf[WEIGHT.proximity] * proximity(e_p, fconf[CONFIG_AT.inv_scale2]),
        -fconf[WEIGHT.velocity_error] * e_v,
        -fconf[WEIGHT.attitude] * tilt_cost(R),
        -fconf[WEIGHT.rates] * norm3(s, RATES_START),
        -fconf[WEIGHT.effort] * hover_action_distance(a, fconf),
        -fconf[WEIGHT.crash] if crashed(code) else 0.0,
    )
    return code, terms


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    r = _now(elapsed, i, ibuf, goals, fconf)
    for j in range(3):
        obs[i, OBS_AT.position_error + j] = r[j] - s[POS_START + j]
        obs[i, OBS_AT.velocity_error + j] = r[3 + j] - s[VEL_START + j]
        obs[i, OBS_AT.reference_acceleration + j] = r[6 + j]
    n = LOOKAHEAD_AT
    for k in range(int(fconf[CONFIG_AT.lookaheads])):  # lookahead_error
        q = _ahead(elapsed, k, i, ibuf, goals, fconf)
        for j in range(3):
            obs[i, n + j] = q[j] - s[POS_START + j]
        n += 3
    return observe_body(obs, i, n, s, R)


@dataclass(frozen=True)
class TrackRewardWeights(Weights):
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

    TERMS = TRACK_REWARD_TERMS
    SCALES = ("proximity_scale",)


def _positive(name: str, value) -> float:
    return check_number(name, value, low=0.0, low_open=True)


CARD = """
    ## Description

    Follow a time-parameterised reference trajectory: the paper's Section 5 as a task. The
    default reference flies jounce legs (Eq. 28 with erratum E9, Section 5.1) from (0, 0, 1)
    through the checkpoint task's L course, (1.5, 0, 1), (3, 0, 1), (3, 1.5, 1), (3, 3, 1), each
    leg from rest to rest in 8 b + c = 6 s (b = 0.5 s, c = 2 s), then holds the last point for
    ``final_hold`` = 1 s. ``trajectory="figure_eight"`` or ``"helix"`` follow a periodic shape
    from rest; ``"random"`` draws a course per episode from ``np_random`` as the checkpoint task's
    ``layout="random"`` does. The reference's time is the episode's steps times ``dt``. Physics,
    control period and action modes as in :class:`HoverEnv`.

    ## Action Space

    {action_space}

    ## Observation Space

    {observation_space} The reference's present
    point, velocity and acceleration, and its points at the look-ahead times ``lookahead`` =
    (0.25, 0.5, 1) s (three entries each), relative to the vehicle. Names and slices:
    ``env.unwrapped.observation_layout``.

    {observation_table}

    ``info`` holds ``state``, ``rotor_speeds``, ``reward_terms`` and, where the episode ended,
    ``termination_reason``.

    ## Rewards

    Weighted named terms (:class:`quadenv.tasks.track.TrackRewardWeights`), logged weighted in
    ``info["reward_terms"]``, with e = |r_ref(t) - r|:

    | Term | Per step | Weight |
    |------|----------|--------|
    | alive | 1 | 0.5 |
    | tracking | -e [m] | 0.5 |
    | proximity | 1 / (1 + (e / proximity_scale)^2), scale 0.2 m | 1.0 |
    | velocity_error | -norm of v_ref(t) - v [m/s] | 0.1 |
    | attitude | -(1 - cos of the rotation angle from level, yaw 0) | 0.2 |
    | rates | -norm of the body rates [rad/s] | 0.01 |
    | effort | -squared distance of the action from the hover action | 0.02 |
    | crash | -1 on a crash termination | 10.0 |

    The baseline ``TrackPolicy`` (the paper's integrated PD, Eqs. 29-30, fed the reference with
    the feed-forward of Eqs. 25-27) follows the default reference with an RMS error of a few
    millimetres (tests/test_track_env.py states the bound).

    ## Starting State

    At rest and level at the reference's start, perturbed within 0.1 m per axis, 5 degrees per
    Euler angle, 0.1 m/s and 0.1 rad/s per component. ``reset(options={"state": s})`` starts from
    a given 12-state (within the limits of :class:`HoverEnv`'s).

    ## Episode End

    ### Termination
    1. ``out_of_bounds``: the vehicle leaves the box around the whole reference (look-ahead
       included) grown by ``arena_margin`` = 2 m;
    2. ``tilt``: the tilt exceeds ``tilt_limit_deg`` = 75 degrees (below 90, where W_eta is
       singular, erratum E1);
    3. ``non_finite``: the integration produced a non-finite or diverging state (the last one is
       kept).

    ### Truncation
    The time limit: 2500 steps (25 s: the default course's 24 s and its final hold).

    ## Arguments

    ``gymnasium.make("quadenv/Track-v0", action_mode="thrust_torque", ..., **task)`` with the
    arguments of :class:`HoverEnv` and the task keywords of :class:`quadenv.tasks.track.TrackTask`:
    ``trajectory``, ``checkpoints``, ``num_checkpoints``, ``leg_length``, ``max_climb``,
    ``jounce_b``, ``jounce_c``, ``max_speed``, ``final_hold``, ``figure_eight_size``,
    ``helix_radius``, ``helix_climb``, ``period``, ``ramp``, ``duration``, ``start_position``,
    ``start``, ``lookahead``, ``arena_margin``, ``tilt_limit_deg``, ``reward``; or
    ``task=TrackTask(...)``. A reference other than the default usually wants its own
    ``max_episode_steps`` (``TrackTask.episode_duration`` / dt).

    ## Version History

    * v0: initial release.
    """


@dataclass(frozen=True)
class TrackTask(Task):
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

    reward_terms = TRACK_REWARD_TERMS
    config_fields = CONFIG
    kernel = TaskKernel(_course, _begin, _evaluate, _observe)
    evaluation = Evaluation(
        goal_error="position_error",
        error_to="reference",
        reference_entries=("velocity_error", "reference_acceleration"),
        suites={
            # Section 5's jounce legs through the L course (the tracking error to the reference)
            "track": {},
            "track_wind": {"kwargs": {"disturbances": dict(WIND)}},  # the same in wind and gusts
        },
        reference_policy="track_pd",
    )
    card = CARD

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
        times = [
            check_number(f"lookahead[{k}]", tau, low=0.0, high=_MAX_LOOKAHEAD)
            for k, tau in enumerate(lookahead)
        ]
        if len(times) > MAX_LOOKAHEAD_TIMES:
            raise ValueError(f"lookahead holds at most {MAX_LOOKAHEAD_TIMES} times, got {len(times)}")
        set_(self, "lookahead", tuple(times))
        set_(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))

    @classmethod
    def from_dict(cls, values) -> TrackTask:
        return from_mapping(cls, values, "track task")

    def _random_course_task(self) -> CheckpointTask:
        return CheckpointTask(
            start_position=self.start_position,
            layout="random",
            num_checkpoints=self.num_checkpoints,
            leg_length=self.leg_length,
            max_climb=self.max_climb,
        )

    # The reference -------------------------------------------------------------------------
    @property
    def kind(self) -> int:
        """The index of ``trajectory`` in :data:`~quadenv.sim.trajectory.TRAJECTORY_KINDS`."""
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

    # The task interface (quadenv.tasks.base.Task) ------------------------------------------
    @property
    def observation(self) -> tuple[ObservationEntry, ...]:
        """The entries: the reference now, then ``lookahead_error`` (3 per look-ahead time)."""
        labels = tuple(f"{axis}_ref(t + {tau:g} s) - {axis}" for tau in self.lookahead for axis in "xyz")
        ahead = ObservationEntry(
            "lookahead_error",
            3 * len(self.lookahead),
            "m",
            "r_ref(t + tau_k) - r per look-ahead time tau_k",
            labels=labels,
        )
        return (*_ENTRIES, ahead, *BODY_ENTRIES)

    def check_limits(self) -> None:
        super().check_limits()
        check_position("start_position", self.start_position)
        check_number("arena_margin", self.arena_margin, high=POSITION_LIMIT)
        if self.checkpoints is not None:
            check_position("checkpoints", self.checkpoints)
        if self.trajectory == "random":
            self._random_course_task().check_limits()
        else:
            check_position("the reference's flight volume", self.bounds(self.points()))

    def config_values(self, dt: float) -> np.ndarray:
        lookahead = np.zeros(MAX_LOOKAHEAD_TIMES)
        lookahead[: len(self.lookahead)] = self.lookahead
        table = self.config_tail(dt)
        width = REFERENCE_WIDTH + 3 * len(self.lookahead)
        at = CONFIG.size + (0 if self.trajectory == "random" else 3 * self.max_points)
        scale = 1.0 / self.reward.proximity_scale**2
        course = course_config(
            self.draws_course,
            self.num_checkpoints,
            self.leg_length,
            self.max_climb,
            self.start_position,
            self.arena_margin,
        )
        return np.concatenate(
            [
                self.reward.as_array(),
                [scale, dt, self.kind, len(self.lookahead)],
                lookahead,
                self.parameters(),
                [at, table.size // width, width],
                course,
            ]
        )

    def config_tail(self, dt: float) -> np.ndarray:
        """The reference table of a batch that flies one reference: per step k of the episode
        (0 to its duration), the reference at k dt and the positions at k dt + tau per
        look-ahead time, as the kernel would compute them (the same function, the same times)."""
        if self.trajectory == "random":
            return np.zeros(0)
        points = self.points()
        rows = math.ceil(self.episode_duration(points) / dt) + 2
        t = np.arange(rows) * dt
        columns = [self.reference(t, points)]
        columns += [self.reference(t + tau, points)[:, 0:3] for tau in self.lookahead]
        return np.concatenate(columns, axis=1).ravel()

    @property
    def capacity(self) -> int:
        return self.max_points

    def fixed_episode(self):
        if self.draws_course:
            return None
        points = self.points()
        return (points, *self.bounds(points))

    @property
    def draws_course(self) -> bool:
        """Whether every episode flies a course of its own (trajectory random)."""
        return self.trajectory == "random"

    def goal_positions(self, times, course: np.ndarray) -> np.ndarray:
        """Where the reference is at ``times`` [s] of an episode of ``course`` (..., 3)."""
        return self.reference(times, course)[..., 0:3]

    def plan(self, rng: np.random.Generator, options: dict):
        points = self.points(rng)
        return (points, *self.bounds(points))

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"target": self.reference(t, course)[0:3]}
