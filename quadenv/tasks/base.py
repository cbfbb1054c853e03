"""The task interface, and what the tasks share: reward weights and terms, the start
distribution, the flight limits, the observation entries every task ends with.

A task is one module of :mod:`quadenv.tasks` (or of a user's package) that declares, in one place:

* its configuration: a frozen dataclass that also derives from :class:`Task`;
* its observation entries (:class:`ObservationEntry`: name, size, bounds, unit, description),
  from which the observation layout, the observation space's bounds, what the observation noise
  reaches and the env card's table follow;
* its named reward terms and the termination reasons it can end an episode with;
* its own per-env and configuration fields (:class:`quadenv.layout.Layout`, after the kernel's);
* its goal logic, termination, reward terms and start, the per-env parts as compiled functions
  (:class:`TaskKernel`), around which :func:`quadenv.envs.kernel.assemble` builds its kernel.

docs/tasks.md walks through writing one.
"""

from __future__ import annotations

import inspect
import math
from collections import namedtuple
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from quadenv._jit import njit  # public here: what a task's compiled functions are decorated with
from quadenv.config import check_number, from_mapping
from quadenv.conventions import RATES_START, VEL_START
from quadenv.envs import kernel as kn
from quadenv.layout import Layout
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

(T_ALIVE, T_POSITION, T_PROGRESS, T_REACH, T_ATTITUDE, T_RATES, T_EFFORT, T_CRASH,
 T_PROXIMITY, T_VELOCITY, T_APPROACH) = range(len(REWARD_TERMS))  # fmt: skip


class Weights:
    """What a task's frozen dataclass of reward weights shares: the weights of the terms ``TERMS``
    (each at least 0) and ``proximity_scale`` [m], checked at construction."""

    TERMS: ClassVar[tuple[str, ...]]

    def __post_init__(self) -> None:
        for name in self.TERMS:
            object.__setattr__(
                self, name, check_number(f"reward weight {name}", getattr(self, name), low=0.0)
            )
        # a millimetre at least: 1 / scale^2 stays finite, so the term is never 0 * inf at d = 0
        scale = check_number("reward.proximity_scale", self.proximity_scale, low=1e-3, high=1e6)
        object.__setattr__(self, "proximity_scale", scale)

    def as_array(self) -> np.ndarray:
        """The weights in ``TERMS`` order."""
        return np.array([getattr(self, name) for name in self.TERMS])


@dataclass(frozen=True)
class RewardWeights(Weights):
    """Weights of the named reward terms; the reward is their weighted sum.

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


@dataclass(frozen=True)
class StartDistribution:
    """Uniform perturbation of the start state around the nominal start (each component drawn
    independently from ``np_random``): position per axis within ``position`` [m], each Euler angle
    within ``angle_deg`` [deg], each velocity component within ``velocity`` [m/s], each body rate
    within ``rate`` [rad/s]."""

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

    def sample(self, rng: np.random.Generator, position) -> np.ndarray:
        """A 12-state around ``position``, at rest and at yaw 0 but for the perturbation (one draw
        of 12 uniforms from ``rng``), by the kernel's start draw (``kernel.start_value``)."""
        center = np.zeros(12)
        center[0:3] = np.asarray(position, dtype=np.float64)
        start_value = getattr(kn.start_value, "py_func", kn.start_value)  # elementwise on arrays
        return start_value(center, self.half_widths, rng.random(12))


def check_tilt_limit(tilt_limit_deg: float) -> float:
    """Validated tilt limit; below 90 degrees, where W_eta is singular (erratum E1)."""
    value = check_number("tilt_limit_deg", tilt_limit_deg, low=0.0, low_open=True)
    if value >= 90.0:
        raise ValueError(f"tilt_limit_deg must be below 90 (W_eta is singular there), got {value}")
    return value


def cos_deg(angle_deg: float) -> float:
    return math.cos(math.radians(angle_deg))


# ------------------------------------------------------------------------------------------------
# The task interface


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


def observation_table(entries) -> str:
    """The env card's table of observation entries (Markdown), as the entries declare them."""

    def number(x: float) -> str:
        return ("-Inf" if x < 0 else "Inf") if np.isinf(x) else f"{x:g}"

    rows = ["| Num | Name | Observation | Min | Max | Unit |",
            "|-----|------|-------------|-----|-----|------|"]  # fmt: skip
    k = 0
    for e in entries:
        optional = " (optional)" if e.name == LAST_ACTION.name else ""
        for j in range(e.size):
            label = (
                e.labels[j] if e.labels else (e.description if e.size == 1 else f"{e.description} [{j}]")
            )
            unit = "-" if e.unit == "1" else e.unit
            rows.append(
                f"| {k} | {e.name} | {label}{optional} | {number(e.low)} | {number(e.high)} | {unit} |"
            )
            k += 1
    return "\n".join(rows)


def fill_card(doc: str, task: Task, indent: str = "    ") -> str:
    """An env card with its observation space and table filled in from a task's declared entries
    (the ``{observation_space}`` and ``{observation_table}`` marks of its docstring; ``task``: the
    default configuration)."""
    entries = task.observation_entries(True)
    n = sum(e.size for e in task.observation)
    bounded = [e.name for e in entries if np.isfinite(e.low) or np.isfinite(e.high)]
    space = (f"``Box`` of {n} float32 entries, {n + LAST_ACTION.size} with "
             f"``include_last_action=True``; bounded: {', '.join(bounded)} (as below), the rest "
             "unbounded (every observation is finite).")  # fmt: skip
    table = observation_table(entries).replace("\n", "\n" + indent)
    return doc.replace("{observation_space}", space).replace("{observation_table}", table)


# The entries every task's observation ends with (written by kernel.observe_body), and the last
# action that follows where the env is made with include_last_action=True.
BODY_ENTRIES = (
    ObservationEntry("velocity", 3, "m/s", "xi_dot, inertial",
                     labels=("vx (inertial)", "vy (inertial)", "vz (inertial)")),
    ObservationEntry("rotation", 9, "1", "R_IB (Eq. 3), row-major",
                     labels=tuple(f"R_IB[{r}, {c}]" for r in range(3) for c in range(3))),
    ObservationEntry("rates", 3, "rad/s", "body rates nu = (p, q, r)",
                     labels=("body roll rate p", "body pitch rate q", "body yaw rate r")),
)  # fmt: skip
LAST_ACTION = ObservationEntry("last_action", 4, "1", "the last action applied (after clipping)",
                               -1.0, 1.0, noisy=False,
                               labels=tuple(f"previous action a_{j}" for j in range(4)))  # fmt: skip

# A task's compiled functions, each ``@njit(inline="always")``, with these signatures:
#   course(i, fbuf, ibuf, goals, fconf, draws, course_at, count): env i's episode data at a start
#       in the kernel (TODO_RESET), before its start state is drawn: its course into goals[i] and
#       ibuf[i, IROW.count], its flight volume into fbuf[i, ROW.lo / ROW.hi]; the fixed course
#       (kernel.fixed_course: ``count`` points in fconf from ``course_at``) or one drawn from the
#       env's generator state in ``draws`` (quadenv.pcg64).
#   begin(i, fbuf, ibuf, goals, fconf): the task's own fields at the start of an episode, whose
#       state is in fbuf[i, ROW.state] (a start drawn in the kernel or written by Python).
#   evaluate(i, s, R, a, a_hover, code, elapsed, fbuf, ibuf, goals, fconf) -> (code, terms): after
#       a step to state s (12-tuple; R: R_IB, a 9-tuple; a: the clipped action; elapsed: steps of
#       the episode so far, this one included), given the flight-safety code (RUNNING,
#       OUT_OF_BOUNDS, TILT or NON_FINITE): the step's termination code and its weighted reward
#       terms (a tuple of floats, in ``reward_terms`` order); updates the task's fields.
#   observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf) -> n: writes the task's observation
#       entries into obs[i, 0:n] in ``observation`` order (kernel.observe_body writes the
#       BODY_ENTRIES) and returns n; the kernel appends the last action.
TaskKernel = namedtuple("TaskKernel", "course begin evaluate observe")


def reason_names(termination_reasons) -> tuple:
    """Termination code -> reason, for a task whose reasons are ``termination_reasons``: the
    shared codes first (``TERMINATION_REASONS``: None for a running episode, then ``success``,
    ``out_of_bounds``, ``tilt``, ``non_finite``, the codes ``kernel.SUCCESS`` ...), then the
    task's own reasons (those not shared) in the order declared."""
    return TERMINATION_REASONS + tuple(r for r in termination_reasons
                                       if r not in TERMINATION_REASONS)  # fmt: skip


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
    if (not isinstance(reasons, tuple) or not all(isinstance(r, str) and r for r in reasons)
            or len(set(reasons)) != len(reasons)):  # fmt: skip
        raise ValueError(f"{task.__name__}.termination_reasons must be a tuple of distinct "
                         f"non-empty strings, got {reasons!r}")  # fmt: skip


class Task:
    """What every task declares (its configuration dataclass derives from this class).

    Class attributes: ``observation`` (its entries, BODY_ENTRIES last), ``reward_terms``,
    ``termination_reasons`` (besides running: shared ones of TERMINATION_REASONS, and reasons of
    its own, coded by :func:`termination_code`), the layouts of its
    own fields (``float_fields``: per env, after kernel.ROW_LAYOUT; ``int_fields``: after
    kernel.IROW_LAYOUT; ``config_fields``: after kernel.CONF_LAYOUT) and ``kernel`` (a
    :class:`TaskKernel`). Methods: what Python does for the task at construction and at a reset
    (below). ``tilt_limit_deg``, ``start`` and ``reward`` are fields of every task's dataclass.
    """

    observation: ClassVar[tuple[ObservationEntry, ...]]
    reward_terms: ClassVar[tuple[str, ...]]
    termination_reasons: ClassVar[tuple[str, ...]] = ("out_of_bounds", "tilt", "non_finite")
    float_fields: ClassVar[Layout] = Layout("fbuf", (), start=kn.ROW_LAYOUT.size)
    int_fields: ClassVar[Layout] = Layout("ibuf", (), start=kn.IROW_LAYOUT.size)
    config_fields: ClassVar[Layout] = Layout("fconf", (), start=kn.CONF_LAYOUT.size)
    kernel: ClassVar[TaskKernel]
    # the reset options it takes besides "state", each with the number of dimensions of one env's
    # value (a vector env's batched option has one more: a row per env)
    reset_options: ClassVar[dict[str, int]] = {}

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        _check_reasons(cls)

    @classmethod
    def reason_names(cls) -> tuple:
        """Termination code -> reason for this task (:func:`reason_names`): what
        ``info["termination_reason"]`` reports for the code its step ended with."""
        return reason_names(cls.termination_reasons)

    # -- construction --------------------------------------------------------------------------
    def observation_layout(self, include_last_action: bool) -> dict[str, slice]:
        """Name -> slice of the observation vector."""
        layout = Layout("obs", [(e.name, e.size, e.description) for e in
                                self.observation_entries(include_last_action)])  # fmt: skip
        return {name: layout.slice(name) for name in layout.names()}

    def observation_entries(self, include_last_action: bool) -> tuple[ObservationEntry, ...]:
        """The observation's entries, in order (``observation``, then the last action)."""
        return tuple(self.observation) + ((LAST_ACTION,) if include_last_action else ())

    @classmethod
    def kernels(cls) -> kn.TaskKernels:
        """The task's compiled kernel (:func:`quadenv.envs.kernel.assemble`)."""
        module = inspect.getmodule(cls)
        inside = module is not None and module.__name__.startswith("quadenv.")
        sources = () if inside or module is None else (inspect.getfile(module),)
        tag = cls.__name__ if inside else f"{cls.__module__.replace('.', '_')}_{cls.__name__}"
        return kn.assemble(cls.kernel, tag, len(cls.reward_terms), cls.config_fields.size, sources)

    def check_limits(self) -> None:
        """Refuse (``ValueError`` naming the field) what would take an observation or a reward
        beyond the kernel's finite limits: positions, start speeds, weights."""
        for name, limit in (("velocity", kn.START_SPEED_LIMIT), ("rate", kn.START_RATE_LIMIT)):
            check_number(f"start.{name}", getattr(self.start, name), high=limit)
        weights = self.reward.as_array().tolist()
        for name, weight in zip(self.reward_terms, weights):
            check_number(f"reward weight {name}", weight, high=kn.WEIGHT_LIMIT)

    def config_values(self, dt: float) -> np.ndarray:
        """The task's configuration fields (``config_fields`` order), for a control period dt."""
        return np.zeros(self.config_fields.size - self.config_fields.start)

    def config_tail(self, dt: float) -> np.ndarray:
        """Floats the task's kernel reads after the fixed course in fconf (a table computed once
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
        else None (the course is drawn per episode: by the task's ``course`` function where
        :meth:`kernel_draws_course`, else by :meth:`plan`)."""
        raise NotImplementedError

    def start_center(self) -> np.ndarray:
        """The 12-state around which an episode the kernel starts is drawn (``start`` gives the
        half-widths): :meth:`sample_start`'s centre where the course is fixed or drawn in the
        kernel; by default at rest and level at the task's ``start_position``."""
        center = np.zeros(12)
        center[0:3] = self.start_position
        return center

    def kernel_draws_course(self) -> bool:
        """Whether the task's ``course`` function draws a course per episode from the env's
        generator state (the numbers :meth:`plan` draws from the generator in Python), so that a
        vector env's kernel starts those episodes without Python."""
        return False

    def plan(self, rng: np.random.Generator, options: dict):
        """An episode's course and flight volume (course, lo, hi) from the reset options the task
        takes (``reset_options``, popped from ``options``; ``ValueError`` if bad) and ``rng``."""
        raise NotImplementedError

    def sample_start(self, rng: np.random.Generator, course: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def info(self, ints: np.ndarray, code: int) -> dict:
        """The task's entries of a single env's info dict (Python scalars), from its integer row
        (ibuf[i]) and termination code (on the single env's hot path: keep it short)."""
        return {}

    def vector_info(self, ibuf: np.ndarray, codes: np.ndarray) -> dict:
        """The same entries for a vector env: arrays over all envs, from ibuf and the codes."""
        return {}

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        """What the renderer draws of the task (keywords of ``quadenv.render.Renderer.draw``),
        from env 0's course, integer row and time into the episode [s]."""
        return {}


def check_position(name: str, value) -> None:
    """Coordinates [m] within ``kernel.POSITION_LIMIT`` (``ValueError`` naming ``name``)."""
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.abs(array) <= kn.POSITION_LIMIT):
        raise ValueError(f"{name} must be within +-{kn.POSITION_LIMIT:g} m, got {value!r}")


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
def goal_terms(fconf, w, inv_scale2, dist, progress, approach, reached, R, s, a, a_hover, crashed):
    """The weighted terms of RewardWeights (a tuple in REWARD_TERMS order), the weights in
    fconf from ``w`` on."""
    effort = 0.0
    for j in range(4):
        d = a[j] - a_hover[j]
        effort += d * d
    return (
        fconf[w + T_ALIVE],
        -fconf[w + T_POSITION] * dist,
        fconf[w + T_PROGRESS] * progress,
        fconf[w + T_REACH] * (1.0 if reached else 0.0),
        -fconf[w + T_ATTITUDE] * 0.5 * (3.0 - (R[0] + R[4] + R[8])),  # 1 - cos(rotation angle)
        -fconf[w + T_RATES] * norm3(s, RATES_START),
        -fconf[w + T_EFFORT] * effort,
        -fconf[w + T_CRASH] if crashed else 0.0,
        fconf[w + T_PROXIMITY] * proximity(dist, inv_scale2),
        -fconf[w + T_VELOCITY] * norm3(s, VEL_START),
        fconf[w + T_APPROACH] * approach,
    )


@njit(inline="always")
def goal_step(s, R, a, a_hover, code, goals, i, g, count, prev_dist, reach, fconf, w, inv_scale2):
    """A step towards goal g of env i's course (``count`` goals): the termination code (SUCCESS
    where the last goal is reached within ``reach``, 0: never), the goal index after the step
    (the next one where goal g was reached), the distance to it and the weighted reward terms."""
    dist = kn.distance_to(kn.goal_point(goals, i, g), s)
    progress = prev_dist - dist
    reached = (code == kn.RUNNING) & (reach > 0.0) & (dist <= reach)  # branch-free: & not and
    last = g + 1 >= count
    crashed = (code == kn.OUT_OF_BOUNDS) | (code == kn.TILT) | (code == kn.NON_FINITE)
    code = kn.SUCCESS if reached and last else code
    # to the goal of the step's start, as progress
    approach = proximity(dist, inv_scale2) - proximity(prev_dist, inv_scale2)
    if reached and not last:  # on to the next checkpoint
        g += 1
        dist = kn.distance_to(kn.goal_point(goals, i, g), s)
    terms = goal_terms(fconf, w, inv_scale2, dist, progress, approach, reached, R, s, a, a_hover,
                       crashed)  # fmt: skip
    return code, g, dist, terms


def goal_config(task) -> list[float]:
    """The configuration values of a goal-seeking task: its weights, then 1 / proximity_scale^2."""
    return [*task.reward.as_array().tolist(), 1.0 / task.reward.proximity_scale**2]
