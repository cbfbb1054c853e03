"""The task interface, and what the tasks share: reward weights and terms, the start
distribution, the flight limits, the observation entries every task ends with, the evaluation.

A task is one module of :mod:`quadenv.tasks` (or of a user's package) that declares, in one place:

* its configuration: a frozen dataclass that also derives from :class:`Task`;
* its observation entries (:class:`ObservationEntry`: name, size, bounds, unit, description),
  from which the observation layout, the observation space's bounds, what the observation noise
  reaches and the env card's table follow;
* its named reward terms and the termination reasons it can end an episode with;
* its own per-env and configuration fields (:class:`quadenv.sim.layout.Layout`, after the step's);
* its goal logic, termination, reward terms and course, as compiled functions
  (:class:`TaskKernel`), around which :func:`quadenv.sim.kernel.assemble` builds its step;
* its evaluation (:class:`Evaluation`): headline metric, success rule, default benchmark suites,
  reference policy, and what the scripted baselines read of its observation;
* its env card (``card``), the docstring of the env classes made for it.

docs/tasks.md walks through writing one.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

import numpy as np

from quadenv._jit import njit  # public here: what a task's compiled functions are decorated with
from quadenv.config import check_number, from_mapping
from quadenv.sim.blocks import distance_to, goal_point, hover_action_distance
from quadenv.sim.conventions import POS, RATES_START, STATE_SIZE, VEL_START
from quadenv.sim.layout import Layout
from quadenv.sim.rows import (
    CONF_LAYOUT,
    IROW_LAYOUT,
    NON_FINITE,
    OUT_OF_BOUNDS,
    POSITION_LIMIT,
    ROW_LAYOUT,
    RUNNING,
    START_RATE_LIMIT,
    START_SPEED_LIMIT,
    SUCCESS,
    TERMINATION_REASONS,
    TILT,
    WEIGHT_LIMIT,
)
from quadenv.tasks.terms import REWARD_TERMS


class Weights:
    """What a task's frozen dataclass of reward weights shares: the weights of the terms ``TERMS``
    (each at least 0, in the order of the task's ``reward_terms``) and the length scales named in
    ``SCALES`` [m] (1 mm to 1e6 m), checked at construction; :meth:`as_array` gives the weights
    in ``TERMS`` order."""

    TERMS: ClassVar[tuple[str, ...]]
    SCALES: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for name in self.TERMS:
            weight = check_number(f"reward weight {name}", getattr(self, name), low=0.0)
            object.__setattr__(self, name, weight)
        # a millimetre at least: 1 / scale^2 stays finite, so a proximity is never 0 * inf at d = 0
        for name in self.SCALES:
            scale = check_number(f"reward.{name}", getattr(self, name), low=1e-3, high=1e6)
            object.__setattr__(self, name, scale)

    def as_array(self) -> np.ndarray:
        """The weights in ``TERMS`` order."""
        return np.array([getattr(self, name) for name in self.TERMS])


@dataclass(frozen=True)
class RewardWeights(Weights):
    """Weights of the named reward terms of the goal-seeking tasks; the reward is their weighted
    sum.

    Per control step: ``alive`` (constant), ``position`` (minus the distance to the goal [m]),
    ``progress`` (the decrease of that distance over the step [m]), ``reach`` (1 when a checkpoint
    is reached), ``attitude`` (minus ``1 - cos`` of the rotation angle between the body and the
    level, yaw-0 attitude), ``rates`` (minus the norm of the body rates [rad/s]), ``effort``
    (minus the squared distance of the action from the hover action), ``crash`` (minus 1 on a
    crash termination), ``proximity`` (``1 / (1 + (d / proximity_scale)^2)`` of the distance d
    to the goal: a bounded shaping of the squared error, ``1 - d^2 / proximity_scale^2`` near the
    goal, so it ranks flights by the mean-square error that the RMS position error measures;
    between 0 and 1, so it never pays a vehicle to end its episode, and its slope only fades as
    ``1 / d^3`` far away), ``velocity`` (minus the speed [m/s]), ``approach`` (the increase of
    the proximity over the step, to the goal of the step's start: a potential-based shaping,
    which changes no optimal policy, yet pays for the last centimetres to a checkpoint).

    ``proximity_scale`` [m] is the length scale of ``proximity`` and ``approach`` (1 mm to 1e6 m),
    not a weight.
    """

    alive: float = 0.0
    position: float = 0.0
    progress: float = 0.0
    reach: float = 0.0
    attitude: float = 0.0
    rates: float = 0.0
    effort: float = 0.0
    crash: float = 0.0
    proximity: float = 0.0
    velocity: float = 0.0
    approach: float = 0.0
    proximity_scale: float = 1.0

    TERMS = REWARD_TERMS
    SCALES = ("proximity_scale",)


@dataclass(frozen=True)
class StartDistribution:
    """Uniform perturbation of the start state around the nominal start (each component drawn
    independently from the env's generator): position per axis within ``position`` [m], each
    Euler angle within ``angle_deg`` [deg], each velocity component within ``velocity`` [m/s],
    each body rate within ``rate`` [rad/s]."""

    position: float = 1.0
    angle_deg: float = 10.0
    velocity: float = 0.1
    rate: float = 0.1

    def __post_init__(self) -> None:
        for name in ("position", "angle_deg", "velocity", "rate"):
            value = check_number(f"start.{name}", getattr(self, name), low=0.0)
            object.__setattr__(self, name, value)
        if self.angle_deg >= 45.0:
            raise ValueError(f"start.angle_deg must be below 45, got {self.angle_deg}")

    @property
    def half_widths(self) -> np.ndarray:
        """Half-width of the uniform perturbation of each of the 12 state components."""
        angle = np.deg2rad(self.angle_deg)
        return np.repeat([self.position, angle, self.velocity, self.rate], 3).astype(np.float64)


def check_tilt_limit(tilt_limit_deg: float) -> float:
    """Validated tilt limit; below 90 degrees, where W_eta is singular (erratum E1)."""
    value = check_number("tilt_limit_deg", tilt_limit_deg, low=0.0, low_open=True)
    if value >= 90.0:
        raise ValueError(f"tilt_limit_deg must be below 90 (W_eta is singular there), got {value}")
    return value


def cos_deg(angle_deg: float) -> float:
    return math.cos(math.radians(angle_deg))


def at_rest(position) -> np.ndarray:
    """The 12-state at rest and level at yaw 0 at ``position``: a start's centre."""
    center = np.zeros(STATE_SIZE)
    center[POS] = np.asarray(position, dtype=np.float64)
    return center


# ------------------------------------------------------------------------------------------------
# Observation entries and the env card


class ObservationEntry(NamedTuple):
    """One entry of a task's observation vector."""

    name: str
    size: int
    unit: str
    description: str
    low: float = -np.inf
    high: float = np.inf
    noisy: bool = True  # the observation noise reaches it (a measured quantity)
    labels: tuple[str, ...] = ()  # what each component is, for the env card (default: description)


def entry_layout(entries) -> Layout:
    """The layout of an observation of ``entries``: ``entry_layout(OBSERVATION).at.pad_error`` is
    where compiled code writes the entry."""
    return Layout("obs", [(e.name, e.size, e.description) for e in entries])


# the entries an env's keywords add after the task's (include_last_action, action_history,
# error_integral)
OPTIONAL_ENTRIES = ("last_action", "action_history", "error_integral")


def observation_table(entries) -> str:
    """The env card's table of observation entries (Markdown), as the entries declare them."""

    def number(x: float) -> str:
        return ("-Inf" if x < 0 else "Inf") if np.isinf(x) else f"{x:g}"

    rows = ["| Num | Name | Observation | Min | Max | Unit |"]
    rows.append("|-----|------|-------------|-----|-----|------|")
    k = 0
    for e in entries:
        optional = " (optional)" if e.name in OPTIONAL_ENTRIES else ""
        for j in range(e.size):
            if e.labels:
                label = e.labels[j]
            else:
                label = e.description if e.size == 1 else f"{e.description} [{j}]"
            unit = "-" if e.unit == "1" else e.unit
            low, high = number(e.low), number(e.high)
            rows.append(f"| {k} | {e.name} | {label}{optional} | {low} | {high} | {unit} |")
            k += 1
    return "\n".join(rows)


# The Action Space section every env card shares (``{action_space}`` in a card).
ACTION_SPACE = """``Box(-1, 1, (4,), float32)`` in every ``action_mode``; out-of-range actions are
clipped; NaN or inf actions, bool, complex or string actions and wrong shapes raise
``ValueError`` and leave the env unchanged. ``step()`` before ``reset()`` raises ``ResetNeeded``.

| Num | rotor_speeds | thrust_torque | thrust_rates | Min | Max |
|-----|--------------|---------------|--------------|-----|-----|
| 0 | rotor 1 speed | collective thrust T | collective thrust T | -1 | 1 |
| 1 | rotor 2 speed | roll torque tau_phi | roll rate set-point p_c | -1 | 1 |
| 2 | rotor 3 speed | pitch torque tau_theta | pitch rate set-point q_c | -1 | 1 |
| 3 | rotor 4 speed | yaw torque tau_psi | yaw rate set-point r_c | -1 | 1 |

The mappings (:mod:`quadenv.sim.actions`): ``rotor_speeds``: ``omega_i = omega_min + (a_i + 1)/2
(omega_max - omega_min)``, 0 to 880 rad/s. ``thrust_torque`` (default): ``T = T_min + (a_0 +
1)/2 (T_max - T_min)``, 0 to 9.23 N, where a_0 = 0 is 1.005 times the weight, and ``tau =
a_1:4 tau_max``, tau_max = (0.519, 0.519, 0.177) N m, through the Eq. 24 mixer and its
``attitude_first`` saturation (roll and pitch kept first, then yaw, then thrust).
``thrust_rates``: thrust as above and body-rate set-points ``a_1:4 rate_max``, rate_max = (6, 6,
3) rad/s, tracked at every physics step by the inner loop ``tau = I K (nu_c - nu) + nu x I nu``,
K = (20, 20, 10) 1/s (:class:`quadenv.sim.actions.RateLoop`)."""


def fill_card(doc: str, task: Task, indent: str = "    ") -> str:
    """An env card with its action space, observation space and observation table filled in (the
    ``{action_space}``, ``{observation_space}`` and ``{observation_table}`` marks of its text;
    ``task``: the default configuration, whose declared entries give the table)."""
    entries = task.observation_entries(True)
    n = sum(e.size for e in task.observation)
    bounded = [e.name for e in entries if np.isfinite(e.low) or np.isfinite(e.high)]
    space = (
        f"``Box`` of {n} float32 entries, {n + LAST_ACTION.size} with "
        f"``include_last_action=True``, {n} + 4 K with ``action_history=K`` (the last action, "
        f"then ``action_history``: the K - 1 before it)"
    )
    evaluation = type(task).evaluation
    if evaluation is not None:
        space += (
            f", and 3 more after them with ``error_integral=L`` (``error_integral``: the integral"
            f" of ``{evaluation.goal_error}`` over the episode, clipped to +-L m s)"
        )
    space += (
        f"; bounded: {', '.join(bounded)} (as below), the rest unbounded (every observation is finite)."
    )
    table = observation_table(entries).replace("\n", "\n" + indent)
    actions = ACTION_SPACE.replace("\n", "\n" + indent)
    doc = doc.replace("{action_space}", actions)
    return doc.replace("{observation_space}", space).replace("{observation_table}", table)


# The entries every task's observation ends with (written by sim.blocks.observe_body), and the
# last action that follows where the env is made with include_last_action=True.
BODY_ENTRIES = (
    ObservationEntry(
        "velocity",
        3,
        "m/s",
        "xi_dot, inertial",
        labels=("vx (inertial)", "vy (inertial)", "vz (inertial)"),
    ),
    ObservationEntry(
        "rotation",
        9,
        "1",
        "R_IB (Eq. 3), row-major",
        labels=tuple(f"R_IB[{r}, {c}]" for r in range(3) for c in range(3)),
    ),
    ObservationEntry(
        "rates",
        3,
        "rad/s",
        "body rates nu = (p, q, r)",
        labels=("body roll rate p", "body pitch rate q", "body yaw rate r"),
    ),
)
# What replaces BODY_ENTRIES in an env made with observation_mode="imu" (sim.blocks.observe_imu):
# what an inertial measurement unit and its attitude filter give a flight controller.
IMU_ENTRIES = (
    ObservationEntry(
        "attitude",
        4,
        "1",
        "unit quaternion of R_IB, (q_w, q_x, q_y, q_z) with q_w >= 0",
        -1.0,
        1.0,
        labels=("q_w", "q_x", "q_y", "q_z"),
    ),
    ObservationEntry(
        "gyro",
        3,
        "rad/s",
        "body rates nu = (p, q, r), with the episode's gyro bias",
        labels=("gyro roll rate p", "gyro pitch rate q", "gyro yaw rate r"),
    ),
)
# observation_mode: "state", the task's own entries; "imu", IMU_ENTRIES in place of BODY_ENTRIES
OBSERVATION_MODES = ("state", "imu")
LAST_ACTION = ObservationEntry(
    "last_action",
    4,
    "1",
    "the last action applied (after clipping)",
    -1.0,
    1.0,
    noisy=False,
    labels=tuple(f"previous action a_{j}" for j in range(4)),
)


def action_history_entry(actions: int) -> ObservationEntry:
    """The entry that follows :data:`LAST_ACTION` in an observation ending with ``actions`` > 1
    actions (``action_history``): the ``actions - 1`` actions before the last, the latest first,
    4 entries each."""
    return ObservationEntry(
        "action_history",
        4 * (actions - 1),
        "1",
        f"the {actions - 1} actions before the last, the latest first (after clipping)",
        -1.0,
        1.0,
        noisy=False,
        labels=tuple(f"action a_{j} of step t-{b}" for b in range(2, actions + 1) for j in range(4)),
    )


def error_integral_entry(goal_error: str, limit: float) -> ObservationEntry:
    """The entry that ends an observation made with ``error_integral=limit``
    (``error_integral``): the sum over the episode's observations of the control period times the
    observed ``goal_error`` entry (the goal minus the position, inertial), each component clipped
    to +-``limit`` after every addition (the observation noise and delay reach it through the
    entry it sums; none is added to it)."""
    return ObservationEntry(
        "error_integral",
        3,
        "m s",
        f"the integral of {goal_error} over the episode, clipped to +-{limit:g} m s",
        -float(limit),
        float(limit),
        noisy=False,
        labels=tuple(f"integral of {goal_error} {axis}" for axis in "xyz"),
    )


# A task's compiled functions, each ``@njit(inline="always")``, with these signatures:
#   course(i, fbuf, ibuf, goals, fconf, draws, course_at, count): env i's episode data at a start
#       drawn in the step (TODO_RESET), before its start state is drawn: its course into goals[i]
#       and ibuf[i, IROW.count], its flight volume into fbuf[i, ROW.lo / ROW.hi]; the fixed course
#       (sim.blocks.fixed_course: ``count`` points in fconf from ``course_at``) or one drawn from
#       the env's generator state in ``draws`` (quadenv.sim.pcg64).
#   begin(i, fbuf, ibuf, goals, fconf): the task's own fields at the start of an episode, whose
#       state is in fbuf[i, ROW.state].
#   evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf) -> (code, terms): after a step
#       to state s (12-tuple; R: R_IB, a 9-tuple; a: the clipped action, a 4-tuple; elapsed: steps
#       of the episode so far, this one included), given the flight-safety code (RUNNING,
#       OUT_OF_BOUNDS, TILT or NON_FINITE): the step's termination code and its weighted reward
#       terms (a tuple of floats, in ``reward_terms`` order); updates the task's fields.
#   observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf) -> n: writes the task's observation
#       entries into obs[i, 0:n] in ``observation`` order (sim.blocks.observe_body writes the
#       BODY_ENTRIES) and returns n; the step appends the last action.
TaskKernel = namedtuple("TaskKernel", "course begin evaluate observe")


# ------------------------------------------------------------------------------------------------
# The evaluation a task declares

HEADLINES = ("rms_error", "completion_time")
SUCCESS_RULES = ("holds_goal", "reason")
ERROR_TARGETS = ("course_point", "current_point", "reference")


@dataclass(frozen=True)
class Evaluation:
    """How a task is scored and flown by scripted controllers: what the benchmark, ``quadenv
    eval``, training's evaluation and the baselines read of the task.

    ``goal_error``: the observation entry (3) holding the goal minus the position, inertial [m]
    (the reference's present point, where the goal moves). ``headline``: how policies rank on the
    task, lower first: ``"rms_error"`` (the crash rate, then the mean RMS error) or
    ``"completion_time"`` (the share of episodes that fail, then the mean completion time).
    ``success``: ``"holds_goal"`` (no crash, the full episode, and within the benchmark's success
    radius of the goal over its last success window; settling time measured) or ``"reason"`` (the
    episode ended with the reason ``success``; completion time measured). ``error_to``: what the
    position error is measured to, from the true state: ``"course_point"`` (point 0 of the
    episode's course), ``"current_point"`` (the course point whose index the info entry
    ``current_point`` holds after each step) or ``"reference"`` (the task's ``reference(t,
    course)``, position first, at each step's time). ``goal_switch``: an observation entry that
    changes where the goal moves on to another point (a scripted tracker replans then).
    ``reference_entries``: the observation entries (3 each) of the moving reference's velocity
    minus the velocity and of its acceleration (``error_to="reference"``). ``suites``: the
    task's default benchmark suites, name -> ``{"kwargs": env keywords, "vehicle": factors}``
    (:class:`quadenv.train.benchmark.SuiteConfig` without its env id, which is the one the task is
    registered under). ``reference_policy``: the name of the policy the task is measured against
    (a baseline of ``quadenv.train.policies``, or ``module:Class`` of a scripted policy), or None.
    """

    goal_error: str
    headline: str = "rms_error"
    success: str = "holds_goal"
    error_to: str = "course_point"
    current_point: str | None = None
    goal_switch: str | None = None
    reference_entries: tuple[str, str] | None = None
    suites: Mapping[str, Mapping] = field(default_factory=dict)
    reference_policy: str | None = None

    def __post_init__(self) -> None:
        for name, allowed in (
            ("headline", HEADLINES),
            ("success", SUCCESS_RULES),
            ("error_to", ERROR_TARGETS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"Evaluation.{name} must be one of {allowed}, got {getattr(self, name)!r}"
                )
        if self.headline == "completion_time" and self.success != "reason":
            raise ValueError("Evaluation: a completion_time headline needs success='reason'")
        if (self.error_to == "current_point") != (self.current_point is not None):
            raise ValueError(
                "Evaluation: current_point names the info entry of error_to='current_point'"
            )
        if (self.error_to == "reference") != (self.reference_entries is not None):
            raise ValueError("Evaluation: reference_entries go with error_to='reference'")
        for name, suite in self.suites.items():
            if not isinstance(suite, Mapping) or set(suite) - {"kwargs", "vehicle"}:
                raise ValueError(
                    f"Evaluation.suites[{name!r}] must be a mapping of 'kwargs' and 'vehicle',"
                    f" got {suite!r}"
                )

    @property
    def moving_goal(self) -> bool:
        """Whether the goal is a reference that moves with time (the trackers of a reference fly
        it), rather than points held still."""
        return self.error_to == "reference"

    @property
    def time_metric(self) -> str:
        """``completion_time`` where success is by reason, else ``settling_time``."""
        return "completion_time" if self.success == "reason" else "settling_time"

    def entries(self) -> tuple[str, ...]:
        """The observation entries it names."""
        names = [self.goal_error, self.goal_switch, *(self.reference_entries or ())]
        return tuple(n for n in names if n is not None)


def reason_names(termination_reasons) -> tuple:
    """Termination code -> reason, for a task whose reasons are ``termination_reasons``: the
    shared codes first (``TERMINATION_REASONS``: None for a running episode, then ``success``,
    ``out_of_bounds``, ``tilt``, ``non_finite``, the codes ``sim.rows.SUCCESS`` ...), then the
    task's own reasons (those not shared) in the order declared."""
    own = tuple(r for r in termination_reasons if r not in TERMINATION_REASONS)
    return TERMINATION_REASONS + own


def termination_code(termination_reasons, reason: str) -> int:
    """The code a task's ``evaluate`` returns to end an episode with ``reason``, one of its
    ``termination_reasons`` (a reason of its own gets a code after the shared ones): a
    constant for its compiled functions, ``HARD_LANDING = termination_code(REASONS,
    "hard_landing")``."""
    if reason not in termination_reasons:
        raise ValueError(f"reason must be one of {tuple(termination_reasons)}, got {reason!r}")
    return reason_names(termination_reasons).index(reason)


def _check_reasons(task: type) -> None:
    reasons = task.__dict__.get("termination_reasons")
    if reasons is None:
        return
    distinct = isinstance(reasons, tuple) and len(set(reasons)) == len(reasons)
    if not distinct or not all(isinstance(r, str) and r for r in reasons):
        raise ValueError(
            f"{task.__name__}.termination_reasons must be a tuple of distinct non-empty strings,"
            f" got {reasons!r}"
        )


class Task:
    """What every task declares (its configuration dataclass derives from this class).

    Class attributes: ``observation`` (its entries, BODY_ENTRIES last), ``reward_terms``,
    ``termination_reasons`` (besides running: shared ones of TERMINATION_REASONS, and reasons of
    its own, coded by :func:`termination_code`), the layouts of its own fields (``float_fields``:
    per env, after sim.rows.ROW_LAYOUT; ``int_fields``: after sim.rows.IROW_LAYOUT;
    ``config_fields``: after sim.rows.CONF_LAYOUT), ``kernel`` (a :class:`TaskKernel`),
    ``reset_options``, ``evaluation`` (an :class:`Evaluation`) and ``card`` (the env card's
    text). Methods: what Python does for the task at construction and at a reset (below).
    ``tilt_limit_deg``, ``start`` and ``reward`` are fields of every task's dataclass.
    """

    observation: ClassVar[tuple[ObservationEntry, ...]]
    reward_terms: ClassVar[tuple[str, ...]]
    termination_reasons: ClassVar[tuple[str, ...]] = ("out_of_bounds", "tilt", "non_finite")
    float_fields: ClassVar[Layout] = Layout("fbuf", (), start=ROW_LAYOUT.size)
    int_fields: ClassVar[Layout] = Layout("ibuf", (), start=IROW_LAYOUT.size)
    config_fields: ClassVar[Layout] = Layout("fconf", (), start=CONF_LAYOUT.size)
    kernel: ClassVar[TaskKernel]
    # the reset options it takes besides "state", each with the number of dimensions of one env's
    # value (a vector env's batched option has one more: a row per env)
    reset_options: ClassVar[dict[str, int]] = {}
    evaluation: ClassVar[Evaluation | None] = None
    card: ClassVar[str] = """
    ## Description

    A quadenv task ({task}).

    ## Action Space

    {action_space}

    ## Observation Space

    {observation_space}

    {observation_table}
    """

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        _check_reasons(cls)
        evaluation = cls.__dict__.get("evaluation")
        if evaluation is not None and not isinstance(evaluation, Evaluation):
            raise ValueError(f"{cls.__name__}.evaluation must be an Evaluation, got {evaluation!r}")

    @classmethod
    def reason_names(cls) -> tuple:
        """Termination code -> reason for this task (:func:`reason_names`): what
        ``info["termination_reason"]`` reports for the code its step ended with."""
        return reason_names(cls.termination_reasons)

    # -- construction --------------------------------------------------------------------------
    def observation_layout(
        self, actions: int, observation_mode: str = "state", error_integral: float = 0.0
    ) -> dict[str, slice]:
        """Name -> slice of the observation vector."""
        layout = entry_layout(self.observation_entries(actions, observation_mode, error_integral))
        return {name: layout.slice(name) for name in layout.names()}

    def observation_entries(
        self, actions: int, observation_mode: str = "state", error_integral: float = 0.0
    ) -> tuple[ObservationEntry, ...]:
        """The observation's entries, in order: ``observation`` (with ``observation_mode="imu"``,
        :data:`IMU_ENTRIES` in place of the :data:`BODY_ENTRIES` it ends with), then the last
        ``actions`` actions: for 1 or more (True is 1) the last action, for more the action
        history (:func:`action_history_entry`), then where ``error_integral`` (its bound [m s])
        is above 0 the integral of the goal error (:func:`error_integral_entry`). ``ValueError``
        for another mode, "imu" for a task whose observation does not end with the body entries,
        or an error integral for a task that declares no goal error (``evaluation``)."""
        entries = tuple(self.observation)
        if observation_mode == "imu":
            body = len(BODY_ENTRIES)
            if entries[-body:] != BODY_ENTRIES:
                raise ValueError(
                    f"observation_mode='imu' replaces the body entries (velocity, rotation, rates:"
                    f" quadenv.tasks.base.BODY_ENTRIES) that a task's observation ends with;"
                    f" {type(self).__name__}'s ends with"
                    f" {', '.join(e.name for e in entries[-body:])}"
                )
            entries = entries[:-body] + IMU_ENTRIES
        elif observation_mode != "state":
            raise ValueError(
                f"observation_mode must be one of {', '.join(map(repr, OBSERVATION_MODES))},"
                f" got {observation_mode!r}"
            )
        actions = int(actions)
        if actions >= 1:
            entries += (LAST_ACTION,)
        if actions > 1:
            entries += (action_history_entry(actions),)
        if error_integral > 0.0:
            evaluation = type(self).evaluation
            if evaluation is None:
                raise ValueError(
                    f"error_integral integrates the goal error entry that a task's evaluation"
                    f" names (Evaluation.goal_error); {type(self).__name__} declares no evaluation"
                )
            entries += (error_integral_entry(evaluation.goal_error, error_integral),)
        return entries

    def check_limits(self) -> None:
        """Refuse (``ValueError`` naming the field) what would take an observation or a reward
        beyond the step's finite limits: positions, start speeds, weights."""
        for name, limit in (("velocity", START_SPEED_LIMIT), ("rate", START_RATE_LIMIT)):
            check_number(f"start.{name}", getattr(self.start, name), high=limit)
        weights = self.reward.as_array().tolist()
        if len(weights) != len(self.reward_terms):
            raise ValueError(
                f"{type(self).__name__}.reward gives {len(weights)} weights for the"
                f" {len(self.reward_terms)} reward_terms {tuple(self.reward_terms)}"
            )
        for name, weight in zip(self.reward_terms, weights):
            check_number(f"reward weight {name}", weight, high=WEIGHT_LIMIT)

    def config_values(self, dt: float) -> np.ndarray:
        """The task's configuration fields (``config_fields`` order), for a control period dt."""
        return np.zeros(self.config_fields.size - self.config_fields.start)

    def config_tail(self, dt: float) -> np.ndarray:
        """Floats the task's step reads after the fixed course in fconf (a table computed once
        per batch; where it starts is for ``config_values`` to record: ``config_fields.size``
        plus 3 per point of the fixed course)."""
        return np.zeros(0)

    @classmethod
    def from_dict(cls, values):
        """The task from a mapping of its fields (unknown keys raise ``ValueError``)."""
        return from_mapping(cls, values, cls.__name__)

    @property
    def capacity(self) -> int:
        """Rows of the per-env course array the task needs (its longest course)."""
        return 1

    def fixed_episode(self):
        """(course, lo, hi) where every episode has the same course (K, 3) and flight volume,
        else None: the task's compiled ``course`` then draws one per episode from the env's
        generator (:meth:`plan` draws the same numbers in Python, for a reset option)."""
        raise NotImplementedError

    def start_center(self, course: np.ndarray | None = None) -> np.ndarray:
        """The 12-state around which an episode's start is drawn (``start`` gives the
        half-widths): of the episode whose course :meth:`plan` gave (``course``), or, with None,
        of the episodes the step starts alone (the fixed course, or a course its ``course``
        draws). Default: at rest and level at the task's ``start_position``."""
        return at_rest(self.start_position)

    def plan(self, rng: np.random.Generator, options: dict):
        """An episode's course and flight volume (course, lo, hi) from the reset options the task
        takes (``reset_options``, popped from ``options``; ``ValueError`` if bad) and ``rng`` (a
        course drawn per episode: the numbers the compiled ``course`` draws from the same
        generator state, by the same compiled function)."""
        raise NotImplementedError

    def info(self, ints: np.ndarray, code: int) -> dict:
        """The task's entries of a single env's info dict (Python scalars), from its integer row
        (ibuf[i]) and termination code (on the single env's hot path: keep it short)."""
        return {}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        """The same entries for a vector env: arrays over all envs, from ibuf and the codes."""
        return {}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        """What the renderer draws of the task (keywords of ``quadenv.envs.render.Renderer.draw``),
        from env 0's course, integer row and time into the episode [s]."""
        return {}


def check_position(name: str, value) -> None:
    """Coordinates [m] within ``sim.rows.POSITION_LIMIT`` (``ValueError`` naming ``name``)."""
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.abs(array) <= POSITION_LIMIT):
        raise ValueError(f"{name} must be within +-{POSITION_LIMIT:g} m, got {value!r}")


def option_array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"options[{name!r}] must be numbers, got {value!r}") from None


# ------------------------------------------------------------------------------------------------
# Compiled parts the goal-seeking tasks (hover, checkpoint) share


@njit(inline="always")
def proximity(dist, inv_scale2):
    """1 / (1 + (d / proximity_scale)^2)."""
    return 1.0 / (1.0 + (dist * dist) * inv_scale2)


@njit(inline="always")
def norm3(s, k):
    """The norm of the state's three entries from index k (velocity, body rates)."""
    return math.sqrt(s[k] * s[k] + s[k + 1] * s[k + 1] + s[k + 2] * s[k + 2])


@njit(inline="always")
def crashed(code):
    """Whether a termination code is a crash of the flight-safety check."""
    return (code == OUT_OF_BOUNDS) | (code == TILT) | (code == NON_FINITE)


@njit(inline="always")
def tilt_cost(R):
    """1 - cos of the rotation angle from the level, yaw-0 attitude, of R_IB (a 9-tuple)."""
    return 0.5 * (3.0 - (R[0] + R[4] + R[8]))


@njit(inline="always")
def goal_terms(fconf, weight, inv_scale2, dist, progress, approach, reached, R, s, a, crash):
    """The weighted terms of RewardWeights (a tuple in REWARD_TERMS order), the weights in
    fconf at the offsets ``weight`` (a namedtuple by term name)."""
    return (
        fconf[weight.alive],
        -fconf[weight.position] * dist,
        fconf[weight.progress] * progress,
        fconf[weight.reach] * (1.0 if reached else 0.0),
        -fconf[weight.attitude] * tilt_cost(R),
        -fconf[weight.rates] * norm3(s, RATES_START),
        -fconf[weight.effort] * hover_action_distance(a, fconf),
        -fconf[weight.crash] if crash else 0.0,
        fconf[weight.proximity] * proximity(dist, inv_scale2),
        -fconf[weight.velocity] * norm3(s, VEL_START),
        fconf[weight.approach] * approach,
    )


@njit(inline="always")
def goal_step(s, R, a, code, goals, i, g, count, prev_dist, reach, fconf, weight, inv_scale2):
    """A step towards goal g of env i's course (``count`` goals): the termination code (SUCCESS
    where the last goal is reached within ``reach``, 0: never), the goal index after the step
    (the next one where goal g was reached), the distance to it and the weighted reward terms."""
    dist = distance_to(goal_point(goals, i, g), s)
    progress = prev_dist - dist
    reached = (code == RUNNING) & (reach > 0.0) & (dist <= reach)  # branch-free: & not and
    last = g + 1 >= count
    crash = crashed(code)
    code = SUCCESS if reached and last else code
    # to the goal of the step's start, as progress
    approach = proximity(dist, inv_scale2) - proximity(prev_dist, inv_scale2)
    if reached and not last:  # on to the next checkpoint
        g += 1
        dist = distance_to(goal_point(goals, i, g), s)
    terms = goal_terms(fconf, weight, inv_scale2, dist, progress, approach, reached, R, s, a, crash)
    return code, g, dist, terms


def goal_config(task) -> list[float]:
    """The configuration values of a goal-seeking task: its weights, then 1 / proximity_scale^2."""
    return [*task.reward.as_array().tolist(), 1.0 / task.reward.proximity_scale**2]


GOAL_CONFIG = (
    ("weights", REWARD_TERMS, "the reward weights (REWARD_TERMS order)"),
    ("inv_scale2", 1, "1 / proximity_scale^2 [1/m^2]"),
)  # the first fields of a goal-seeking task's configuration (goal_config gives their values)
