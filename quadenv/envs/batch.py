"""The batch of N simulated quadcopters that both the single and the vector env drive.

It owns every per-env array (preallocated, EnvPool-style), one random generator per env, and the
task; :meth:`QuadBatch.run` calls the task's compiled step (:mod:`quadenv.sim.kernel`) over the
batch, which steps each env or starts its next episode as the env's ``todo`` entry says. The
single env is a batch of one.

Every random number of an env comes from its own generator, drawn in the compiled step: each
new episode's course (where the task draws one), start state, vehicle (domain randomisation) and
gust, and each step's gust and observation noise, in that order. The generator's state lives in
the env's row of ``draws`` (:mod:`quadenv.sim.pcg64`: numpy's PCG64, the numbers its Generator
gives); the env's ``numpy.random.Generator`` is brought up to date from the row when Python asks
for it (:meth:`QuadBatch.generator`: a reset option's plan, ``np_random``), and the row from the
Generator before the next step, so that either may draw and the other goes on from there.
"""

from __future__ import annotations

import inspect
import sys
from time import perf_counter

import numpy as np

from quadenv import _jit
from quadenv._threads import PARALLEL_LOCK, ThreadChoice, may_run_parallel, thread_count
from quadenv.config import check_bool, check_config_value, check_count, check_number, from_mapping
from quadenv.shipped import SHIPPED_TASKS
from quadenv.sim import actions as act
from quadenv.sim import pcg64
from quadenv.sim.blocks import BODY_SIZE, IMU_SIZE
from quadenv.sim.conventions import ETA, PHI, POS, RATES, STATE_SIZE, THETA, VEL
from quadenv.sim.disturbances import Disturbances
from quadenv.sim.dynamics import BLOCK
from quadenv.sim.kernel import TaskKernels, assemble, num_blocks
from quadenv.sim.params import MODEL_FIELDS, QuadParams
from quadenv.sim.rotors import lag_factors
from quadenv.sim.rows import (
    CONF,
    CONF_LAYOUT,
    DRAW_SIZE,
    ERROR_INTEGRAL_SIZE,
    ICONF,
    ICONF_LAYOUT,
    INFO_LAYOUT,
    INFO_TERMS,
    IROW,
    MAX_ACTION_HISTORY,
    MAX_ERROR_INTEGRAL,
    OUT,
    OUT_LAYOUT,
    QUEUE_LAYOUT,
    ROW_LAYOUT,
    START_RATE_LIMIT,
    START_SPEED_LIMIT,
    TODO_GIVEN_COURSE,
    TODO_GIVEN_STATE,
    TODO_RESET,
    TODO_STEP,
    WORK_SIZE,
    action_history_size,
)
from quadenv.tasks.base import Task, cos_deg, option_array
from quadenv.tasks.checks import check_task

_SHIPPED = {path for _, path, _ in SHIPPED_TASKS}  # "module:Class" of the shipped tasks


def _row_width(task: Task, disturbances: Disturbances, actions: int, integral: bool) -> int:
    """The floats of an env's row: the step's and the task's fields, then the delays' queues
    where the disturbances delay anything (quadenv.sim.rows.QUEUE_LAYOUT), then the action
    history where the observation ends with more than one action (``actions``), then the error
    integral where it ends with one (``integral``)."""
    return _integral_at(task, disturbances, actions) + (ERROR_INTEGRAL_SIZE if integral else 0)


def _integral_at(task: Task, disturbances: Disturbances, actions: int) -> int:
    """Where the error integral starts in an env's row: after the action history, if any."""
    return _history_at(task, disturbances) + action_history_size(actions)


def _history_at(task: Task, disturbances: Disturbances) -> int:
    """Where the action history starts in an env's row: after the delays' queues, if any."""
    delays = disturbances.action_delay[1] + disturbances.observation_delay[1] > 0
    return task.float_fields.size + (QUEUE_LAYOUT.size if delays else 0)


def task_kernels(task: type) -> TaskKernels:
    """A task class's compiled step (:func:`quadenv.sim.kernel.assemble`), one per class: named
    after the class, and for a task outside quadenv after its module too, whose source file then
    joins the cache's freshness stamp (an edit of it recompiles)."""
    module = inspect.getmodule(task)
    inside = module is not None and module.__name__.startswith("quadenv.")
    sources = () if inside or module is None or not hasattr(module, "__file__") else (module.__file__,)
    tag = task.__name__ if inside else f"{task.__module__.replace('.', '_')}_{task.__name__}"
    course_at = task.config_fields.size
    return assemble(task.kernel, tag, len(task.reward_terms), course_at, sources)


_NOTIFIED: set[type] = set()  # the tasks whose first compile this process has announced
# what a task's first compile takes on a 2-core machine (docs/performance.md), for the notice
COMPILE_SECONDS = {"serial": "15-40", "parallel": "5-10"}


def compile_notice(task: type, kernels: TaskKernels, parallel: bool) -> str | None:
    """The line announcing the compile of a task of one's own at its first step (where numba's
    cache holds none of its step): what compiles, about how long it takes, where it is cached;
    None where nothing compiles (a shipped task, a cached step, interpreted)."""
    if not _jit.ENABLED or task in _NOTIFIED or f"{task.__module__}:{task.__name__}" in _SHIPPED:
        return None
    steps = [kernels.step_blocks] + ([kernels.step_blocks_parallel] if parallel else [])
    caches = [getattr(step, "_cache", None) for step in steps]
    if any(cache is None or not hasattr(cache, "has_entries") for cache in caches):
        return None  # numba's cache is off: nothing to say of it
    missing = [step for step, cache in zip(("serial", "parallel"), caches) if not cache.has_entries()]
    if not missing:
        return None
    _NOTIFIED.add(task)
    what = " and ".join(
        {"serial": "its step", "parallel": "its parallel step (a batch on threads)"}[m] for m in missing
    )
    seconds = " plus ".join(f"{COMPILE_SECONDS[m]} s" for m in missing)
    return (
        f"quadenv: compiling {what} of {task.__module__}.{task.__name__} for this machine at the"
        f" first step, about {seconds} on a 2-core machine, once: numba caches it in"
        f" {caches[0].cache_path} for the processes after this one"
    )


def installed_kernel(task: type):
    """The step of a shipped task compiled at install (:mod:`quadenv._aot`), or None."""
    if f"{task.__module__}:{task.__name__}" not in _SHIPPED:
        return None
    return _jit.aot_function(f"step_blocks_{task.__name__}")


_INFO_STATE = INFO_LAYOUT.slice("state")
_INFO_ROTOR = INFO_LAYOUT.slice("rotor")
_INFO_FORCE = INFO_LAYOUT.slice("force")
# CPython with its global interpreter lock: a reference count is exact, and no other thread
# takes a reference while the batch reads it (elsewhere every output array is new each call)
_EXACT_REFCOUNTS = (
    sys.implementation.name == "cpython" and getattr(sys, "_is_gil_enabled", lambda: True)()
)


# the action arrays the step reads as they are (QuadBatch.step_in_place); others are copied
ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))

_OUTPUTS = ("obs", "info_rows", "out")  # the batch's output arrays (QuadBatch.new_outputs)


def refcount(array: np.ndarray) -> int | None:
    """The reference count of an array the envs hand out, where it is exact (else None).

    Taken once while only the env refers to the array and again before the env writes it anew:
    the same count means no caller holds it any more (every name, container, view through its
    ``base``, buffer export and DLPack capsule counts), so writing it again cannot change what a
    caller sees. Both counts must be taken the same way (the same names bound)."""
    return sys.getrefcount(array) if _EXACT_REFCOUNTS else None


def _callable_step(function):
    """A step as the batch calls it: as it is where compiled; interpreted, under the
    ``numpy.errstate`` in which the generators' uint64 arithmetic wraps without a warning
    (quadenv.sim.pcg64)."""
    if _jit.ENABLED:
        return function

    def interpreted(*args):
        with np.errstate(**pcg64.WRAP):
            return function(*args)

    return interpreted


def _refcount_in_dict() -> int | None:
    spares = {"array": np.empty(0)}
    return refcount(spares["array"])


_SPARE_FREE = _refcount_in_dict()  # the count of an array that only a dict entry refers to


# The keyword arguments of QuadBatch besides the task: every env takes them.
CONFIG_KEYS = (
    "params",
    "action_mode",
    "dt",
    "substeps",
    "integrator",
    "include_last_action",
    "action_history",
    "error_integral",
    "error_integral_radius",
    "observation_mode",
    "disturbances",
    "rate_loop",
    "drag",
    "gyroscopic",
    "num_threads",
)


class BatchConfig:
    """The configuration of an env's batch, as read-only attributes: what a controller acting
    through the env knows (the baselines read these)."""

    _batch: QuadBatch

    @property
    def params(self) -> QuadParams:
        """The nominal parameters (the physics may randomise them: ``vehicle_params``)."""
        return self._batch.params

    @property
    def action_mode(self) -> str:
        return self._batch.action_mode

    @property
    def rate_loop(self) -> act.RateLoop:
        return self._batch.rate_loop

    @property
    def dt(self) -> float:
        """The control period [s]."""
        return self._batch.dt

    @property
    def disturbances(self) -> Disturbances:
        return self._batch.disturbances

    @property
    def observation_layout(self) -> dict[str, slice]:
        """Name -> slice of the observation vector."""
        return dict(self._batch.observation_layout)

    @property
    def observation_mode(self) -> str:
        """``"state"`` (the task's entries) or ``"imu"`` (a quaternion and the body rates in place
        of the velocity, R_IB and rates)."""
        return self._batch.observation_mode

    @property
    def evaluation(self):
        """The task's declared evaluation (:class:`quadenv.tasks.base.Evaluation`), or None."""
        return type(self._batch.task).evaluation


class QuadBatch:
    """N quadcopters, one task, one configuration (see the env cards for the arguments)."""

    def __init__(
        self,
        num_envs: int,
        task: Task,
        *,
        params: QuadParams | str | dict | None = None,
        action_mode: str = "thrust_torque",
        dt: float = 0.01,
        substeps: int = 1,
        integrator: str = "rk4",
        include_last_action: bool = False,
        action_history: int = 0,
        error_integral: float = 0.0,
        error_integral_radius: float | None = None,
        observation_mode: str = "state",
        disturbances: Disturbances | dict | None = None,
        rate_loop: act.RateLoop | dict | None = None,
        drag: bool = True,
        gyroscopic: bool = True,
        num_threads: int | None = None,
    ) -> None:
        num_envs = check_count("num_envs", num_envs)
        dt = check_number("dt", dt, low=0.0, low_open=True)
        substeps = check_count("substeps", substeps)
        if integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
        self.num_envs = n = int(num_envs)
        drag = check_bool("drag", drag)
        gyroscopic = check_bool("gyroscopic", gyroscopic)
        include_last_action = check_bool("include_last_action", include_last_action)
        if (
            isinstance(action_history, bool)
            or not isinstance(action_history, (int, np.integer))
            or not 0 <= action_history <= MAX_ACTION_HISTORY
        ):
            raise ValueError(
                f"action_history must be an integer from 0 to {MAX_ACTION_HISTORY} (the last"
                f" actions the observation ends with), got {action_history!r}"
            )
        # the actions the observation ends with: the last action is the history's first
        actions = max(int(action_history), int(include_last_action))
        error_integral = check_number("error_integral", error_integral, low=0.0, high=MAX_ERROR_INTEGRAL)
        if error_integral_radius is not None:
            error_integral_radius = check_number(
                "error_integral_radius", error_integral_radius, low=0.0, low_open=True
            )
            if error_integral == 0.0:
                raise ValueError(
                    "error_integral_radius bounds where the error integral sums: it needs"
                    " error_integral (the integral's bound, m s) above 0"
                )
        if not isinstance(task, Task):
            raise ValueError(f"task must be a quadenv task (quadenv.tasks.base.Task), got {task!r}")
        task.check_limits()
        self.task = task
        self.params = QuadParams.resolve(params)
        self.action_mode = action_mode
        mode = act.check_mode(action_mode)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.action_history = actions
        self.error_integral = error_integral
        self.error_integral_radius = error_integral_radius
        check_config_value("disturbances", Disturbances, disturbances)
        self.disturbances = d = from_mapping(Disturbances, disturbances, "disturbances")
        check_config_value("rate_loop", act.RateLoop, rate_loop)
        self.rate_loop = from_mapping(act.RateLoop, rate_loop, "rate_loop")
        if mode == act.THRUST_RATES:
            act.check_rate_loop_stable(self.rate_loop, self.dt / self.substeps)
        entries = task.observation_entries(actions, observation_mode, error_integral)
        self.observation_mode = observation_mode
        self.observation_layout = task.observation_layout(actions, observation_mode, error_integral)
        integral = error_integral > 0.0
        self.obs_size = max(s.stop for s in self.observation_layout.values())
        # the rows the step writes: the task's entries, where the IMU observation is made of them
        imu = observation_mode == "imu"
        row_size = self.obs_size + (BODY_SIZE - IMU_SIZE if imu else 0)
        # what the observation noise reaches (the measured entries) and the observation bounds
        sizes = [e.size for e in entries]
        noise_mask = np.repeat([e.noisy for e in entries], sizes)
        # the noise draws for every entry but the error integral (the last, where there is one),
        # so that the integral leaves the other entries' noise as it is
        noise_size = self.obs_size - (ERROR_INTEGRAL_SIZE if integral else 0)
        self.observation_low = np.repeat([e.low for e in entries], sizes).astype(np.float32)
        self.observation_high = np.repeat([e.high for e in entries], sizes).astype(np.float32)
        if d.observation_noise_std > 0.0:  # noise takes a measured entry anywhere
            self.observation_low[noise_mask] = -np.inf
            self.observation_high[noise_mask] = np.inf
        self.num_terms = len(task.reward_terms)
        self._term_names = tuple(task.reward_terms)
        self.reasons = type(task).reason_names()  # termination code -> reason
        # the task's info entries (None: it has none), called at every single-env step
        self._task_info = None if type(task).info is Task.info else task.info
        self._info_terms = slice(INFO_TERMS, INFO_TERMS + self.num_terms)

        # The simulated vehicle: nominal parameters with the disturbances' motor lag.
        true = self.params
        if d.motor_tau is not None:
            true = true.replace(motor_tau=d.motor_tau)
        self.true_params = true

        self.action_hover = self._hover_action()
        # (course, lo, hi) when every episode has the same; else the task's compiled course
        # draws each episode's
        self._fixed_goals = task.fixed_episode()
        course = self._fixed_goals[0] if self._fixed_goals is not None else np.zeros((0, 3))
        task_conf = task.config_fields
        tail = task.config_tail(self.dt)  # what the task's step reads after the course
        # fconf: the step's fields, the task's, the fixed course, the task's tail, the noise mask
        noise_at = task_conf.size + course.size + tail.size
        self.fconf = fconf = np.zeros(noise_at + self.obs_size)

        def conf(name, value):
            fconf[CONF_LAYOUT.slice(name)] = value

        conf("rate_gain", self.rate_loop.gain)
        conf("rate_max", self.rate_loop.rate_max)
        conf("action_hover", self.action_hover)
        conf("h", self.dt / self.substeps)
        conf("cos_tilt", cos_deg(task.tilt_limit_deg))
        conf("nominal", self.params.as_array())
        conf("true", true.as_array())
        conf("center", task.start_center())
        conf("half", task.start.half_widths)
        conf("hover_omega", self.params.hover_omega)
        conf("ranges", (d.mass_range, d.inertia_range, d.k_range, d.b_range))
        conf("wind", d.wind_velocity)
        if d.gust_std > 0.0:  # the Ornstein-Uhlenbeck step over a control period
            decay = np.exp(-self.dt / d.gust_timescale)
            conf("gust_std", d.gust_std)
            conf("gust_decay", decay)
            conf("gust_spread", d.gust_std * np.sqrt(1.0 - decay**2))
        conf("noise_std", d.observation_noise_std)
        if d.motor_tau_range is not None:
            conf("motor_tau_range", d.motor_tau_range)
        conf("gyro_bias_std", d.gyro_bias_std)
        conf("ground_radius", d.ground_effect_radius)
        conf("dt", self.dt)
        conf("integral_limit", error_integral)
        radius = np.inf if error_integral_radius is None else error_integral_radius
        conf("integral_radius2", radius**2)
        fconf[task_conf.start : task_conf.size] = task.config_values(self.dt)
        if self._fixed_goals is not None:
            _, lo, hi = self._fixed_goals
            conf("lo", lo)
            conf("hi", hi)
            fconf[task_conf.size : task_conf.size + course.size] = course.ravel()
        fconf[task_conf.size + course.size : noise_at] = tail
        fconf[noise_at:] = noise_mask
        self.iconf = iconf = np.zeros(ICONF_LAYOUT.size, dtype=np.int64)
        for name, value in (
            ("mode", mode),
            ("substeps", self.substeps),
            ("method", 0 if integrator == "rk4" else 1),
            ("drag", drag),
            ("gyro", gyroscopic),
            ("last_action", actions),
            ("course", course.shape[0]),
            ("vehicles", d.vehicles_differ),
            ("motor_taus", d.motor_tau_range is not None),
            ("gyro_bias", d.gyro_bias_std > 0.0),
            ("imu", imu),
            ("obs_size", self.obs_size),
            ("wind", d.has_wind),
            ("gusts", d.gust_std > 0.0),
            ("noise", d.observation_noise_std > 0.0),
            ("noise_at", noise_at),
            ("noise_size", noise_size),
            ("noise_masked", not noise_mask[:noise_size].all()),
            ("integral", integral),
        ):
            iconf[ICONF_LAYOUT.offsets[name]] = int(value)
        iconf[ICONF_LAYOUT.slice("action_delay")] = d.action_delay
        iconf[ICONF_LAYOUT.slice("observation_delay")] = d.observation_delay
        iconf[ICONF.queues_at] = task.float_fields.size  # the delays' queues, where there are any
        iconf[ICONF.history_at] = _history_at(task, d)  # the action history, where there is one
        iconf[ICONF.integral_at] = _integral_at(task, d, actions)  # the error integral's, likewise
        if integral:  # the goal error entry it sums, in the rows the step writes
            iconf[ICONF.integral_from] = self.observation_layout[task.evaluation.goal_error].start

        capacity = task.capacity
        # One float row and one integer row per env (layouts in quadenv.sim.rows); the named
        # arrays below are views into them.
        self.fbuf = np.zeros((n, _row_width(task, d, actions, integral)))
        self.ibuf = np.zeros((n, task.int_fields.size), dtype=np.int64)
        self._bind_views()
        self.model[:] = true.as_array()
        lag = getattr(lag_factors, "py_func", lag_factors)  # nothing to compile
        self.fbuf[:, ROW_LAYOUT.slice("lag")] = lag(true.motor_tau, self.fconf[CONF.h])
        self.todo[:] = TODO_STEP
        self.draws = np.zeros((n, DRAW_SIZE), dtype=np.uint64)  # each env's generator state
        self.action = np.zeros((n, 4))  # the next step's actions
        self._action32 = np.zeros((n, 4), dtype=np.float32)  # no actions (run_starts)
        self._action0 = self.action[0]
        self.goals = np.zeros((n, capacity, 3))
        self.obs = np.zeros((n, self.obs_size), dtype=np.float32)
        # what the step writes into: the observations themselves, or rows wide enough for the
        # task's entries, whose IMU observations the step copies out
        self._obs_rows = None if not imu else np.zeros((n, row_size), dtype=np.float32)
        # the last step's info arrays (layout sim.rows.INFO_LAYOUT, then the terms)
        self.info_rows = np.zeros((n, INFO_TERMS + self.num_terms))
        self.out = np.zeros((OUT_LAYOUT.size, n))  # the last step's rewards and flags (sim.rows.OUT)
        self._spares: dict[str, np.ndarray] = {}  # output arrays set aside (new_outputs)
        self.rngs: list[np.random.Generator | None] = [None] * n
        # the envs whose Generator Python may have drawn from since the step last did: their rows
        # are brought up to date from it before the next step (generator, _reclaim)
        self._lent: set[int] = set()
        self._has_wind = d.has_wind
        self.threads = thread_count(n, num_threads)  # threads that step the batch
        # on its threads or on one, as measured (the default thread count), else on its threads
        self.thread_choice = ThreadChoice(adaptive=num_threads is None and self.threads > 1)
        # the step's scratch: a work block per thread (allocated once, not at each call)
        self.scratch = np.zeros((self.threads, WORK_SIZE * BLOCK))
        self._counts = np.zeros(self.threads, dtype=np.int64)  # ended episodes per thread
        self._blocks = getattr(num_blocks, "py_func", num_blocks)(n)  # nothing to compile
        # the task's functions checked before anything compiles them (quadenv.tasks.checks)
        task_rows = self.fbuf[:, : task.float_fields.size]  # without the delays' queues
        check_task(task, task_rows, self.ibuf, self.goals, self.fconf, self.obs, self._fixed_goals)
        self._kernels = task_kernels(type(task))
        notice = compile_notice(type(task), self._kernels, self.threads > 1)
        if notice is not None:
            print(notice, file=sys.stderr, flush=True)
        self._bind_args()  # the step's arguments, rebound whenever an array is replaced

    _VIEWS = (
        "state",
        "rotor",
        "model",
        "force",
        "gust",
        "code",
        "todo",
        "_action0",
        "_meta0",
        "_obs0",
        "_info0",
    )

    def _bind_views(self) -> None:
        self.state = self.fbuf[:, ROW_LAYOUT.slice("state")]
        self.rotor = self.fbuf[:, ROW_LAYOUT.slice("rotor")]
        self.model = self.fbuf[:, ROW_LAYOUT.slice("model")]  # simulated vehicles
        self.force = self.fbuf[:, ROW_LAYOUT.slice("force")]  # wind force [N]
        self.gust = self.fbuf[:, ROW_LAYOUT.slice("gust")]  # gust velocity [m/s]
        self._meta0 = self.ibuf[0]  # the single env's integer row
        self.code = self.ibuf[:, IROW.code]
        self.todo = self.ibuf[:, IROW.todo]  # what the next call of the step does (rows.TODO_*)

    def __getstate__(self) -> dict:
        self._reclaim()  # the rows hold every generator's state
        # pickle would turn the views into copies; they are rebuilt on load
        state = {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}
        for name in ("_args", "_parallel_args", "_serial", "_parallel", "_kernels"):
            del state[name]
        state["_spares"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        # rows laid out by another version of quadenv would be read past their ends by the step
        task = state["task"]
        # older rows: the iconf check below refuses them
        actions = state.get("action_history", 0)
        integral = state.get("error_integral", 0.0) > 0.0
        for name, size in (
            ("fbuf", _row_width(task, state["disturbances"], actions, integral)),
            ("ibuf", task.int_fields.size),
            ("draws", DRAW_SIZE),
            ("iconf", ICONF_LAYOUT.size),
        ):
            if state[name].shape[-1] != size:
                raise ValueError(
                    f"this env was pickled by another version of quadenv: its {name} rows hold "
                    f"{state[name].shape[-1]} values, this version's {size}"
                )
        self.__dict__.update(state)
        self._bind_views()
        self._action0 = self.action[0]
        self._kernels = task_kernels(type(self.task))
        self._bind_args()

    # ------------------------------------------------------------------------------------------
    def _hover_action(self) -> np.ndarray:
        p = self.params
        if self.action_mode == "rotor_speeds":
            return act.encode_rotor_speeds(np.full(4, p.hover_omega), p).astype(np.float64)
        hover = act.encode_thrust_torque([p.hover_thrust, 0.0, 0.0, 0.0], p).astype(np.float64)
        return hover

    def generator(self, i: int) -> np.random.Generator | None:
        """Env i's Generator, brought up to date from its row of ``draws`` (where the step has
        drawn from it since). Python may draw from it: the row follows it before the next step."""
        rng = self.rngs[i]
        if rng is not None and i not in self._lent:
            pcg64.store(self.draws, i, rng)
            self._lent.add(i)
        return rng

    def _reclaim(self) -> None:
        """The rows of the envs whose Generator Python may have drawn from, from the Generator."""
        for i in self._lent:
            pcg64.load(self.rngs[i], self.draws, i)
        self._lent.clear()

    def start_episode(self, i: int, rng: np.random.Generator, options: dict | None = None) -> None:
        """Have the next call of the step (:meth:`run`, :meth:`step`) start a new episode of env
        i, drawn from ``rng`` (kept as env i's generator) in a fixed order: course, start state,
        vehicle parameters, gusts. Bad options raise ``ValueError`` and change nothing."""
        # without options nothing can fail once drawn: no state is kept to undo the draws
        self.begin_episode(i, rng, self.plan_episode(i, rng, options, undoable=bool(options)))

    def plan_episode(
        self, i: int, rng: np.random.Generator, options: dict | None = None, undoable: bool = True
    ):
        """The first half of :meth:`start_episode`: check env i's reset options and draw from
        ``rng`` what they leave to Python (the course of a task that draws one per episode, where
        the options give no other: the numbers its compiled course would draw), writing nothing;
        None without options (the step draws the whole episode). ``ValueError`` if an option is
        bad, with ``rng`` as it was. :meth:`undo_plan` puts ``rng`` back as it was before
        (``undoable``; else the plan keeps no state to put back)."""
        if not options:
            return None  # the common case, on the hot path
        if rng is self.rngs[i]:
            self.generator(i)  # Python draws: the Generator follows the row first
        saved = rng.bit_generator.state if undoable else None
        try:
            options = dict(options)
            state = options.pop("state", None)
            goals, lo, hi = self.task.plan(rng, options)  # pops the task's options
            if options:
                raise ValueError(f"unknown reset option(s) {sorted(options)}")
            if state is None:
                start, todo = self.task.start_center(goals), TODO_GIVEN_COURSE
            else:
                start = self._check_start(option_array("state", state), state, lo, hi)
                todo = TODO_GIVEN_STATE
        except BaseException:
            if saved is not None:
                rng.bit_generator.state = saved
            raise
        return goals, start, lo, hi, todo, saved

    def _check_start(self, start: np.ndarray, state, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """A reset state of options['state'], refused with ``ValueError`` unless it is a state
        the episode may start from: finite, inside the flight volume, within the tilt limit, with
        Euler angles within +-pi and speeds and rates within the start limits."""
        where = "options['state']"
        if start.shape != (STATE_SIZE,) or not np.all(np.isfinite(start)):
            raise ValueError(f"{where} must be {STATE_SIZE} finite numbers, got {state!r}")
        if np.any(start[POS] < lo) or np.any(start[POS] > hi):
            raise ValueError(
                f"{where} position {start[POS].tolist()} is outside the flight volume "
                f"{lo.tolist()} to {hi.tolist()}"
            )
        if abs(start[THETA]) >= np.pi / 2:
            raise ValueError(f"{where} has |theta| >= 90 degrees, where W_eta is singular")
        if np.any(np.abs(start[ETA]) > np.pi):
            raise ValueError(f"{where} Euler angles must be within +-pi, got {start[ETA].tolist()}")
        if np.cos(start[PHI]) * np.cos(start[THETA]) < self.fconf[CONF.cos_tilt]:
            raise ValueError(
                f"{where} tilts past tilt_limit_deg = {self.task.tilt_limit_deg} (the episode "
                "would end before it begins)"
            )
        if np.any(np.abs(start[VEL]) > START_SPEED_LIMIT):
            raise ValueError(
                f"{where} velocity must be within +-{START_SPEED_LIMIT:g} m/s per axis, "
                f"got {start[VEL].tolist()}"
            )
        if np.any(np.abs(start[RATES]) > START_RATE_LIMIT):
            raise ValueError(
                f"{where} body rates must be within +-{START_RATE_LIMIT:g} rad/s, "
                f"got {start[RATES].tolist()}"
            )
        return start

    def undo_plan(self, rng: np.random.Generator, plan) -> None:
        """Put ``rng`` back as it was before :meth:`plan_episode` drew ``plan``: an episode that
        does not go ahead."""
        if plan is not None and plan[-1] is not None:
            rng.bit_generator.state = plan[-1]

    def begin_episode(self, i: int, rng: np.random.Generator, plan) -> None:
        """The second half of :meth:`start_episode`, which cannot fail: write the episode that
        :meth:`plan_episode` planned (``plan``) for the next call of the step, with ``rng`` as
        env i's generator from here on."""
        if self.rngs[i] is not rng or i in self._lent:  # the row follows the Generator
            self.rngs[i] = rng
            pcg64.load(rng, self.draws, i)
            self._lent.discard(i)
        if plan is None:
            self.todo[i] = TODO_RESET
            return
        goals, start, lo, hi, todo, _ = plan
        if goals.shape[0] > self.goals.shape[1]:  # a longer course than the batch holds: grow
            grown = np.zeros((self.num_envs, goals.shape[0], 3))
            grown[:, : self.goals.shape[1]] = self.goals
            self.goals = grown
            self._bind_args()
        self.state[i] = start  # the start itself, or the centre the step draws it around
        self.fbuf[i, ROW_LAYOUT.slice("lo")] = lo
        self.fbuf[i, ROW_LAYOUT.slice("hi")] = hi
        self.goals[i, : goals.shape[0]] = goals
        self.ibuf[i, IROW.count] = goals.shape[0]
        self.todo[i] = todo

    def start_episodes(self, index: np.ndarray) -> None:
        """:meth:`start_episode` without options for the envs in ``index``, each from its own
        generator: the step draws them."""
        self.todo[index] = TODO_RESET

    def run(self, fresh: bool = False, action: np.ndarray | None = None, timed: bool = False) -> int:
        """One call of the step: each env is stepped with its action in ``action``, starts the
        episode :meth:`start_episode` prepared, or is left alone (``todo``: ``rows.TODO_*``);
        stepped envs and new episodes get their observation, reward terms, reward, terminated and
        truncated flags, code and info row. Returns the number of envs whose episode the step
        ended (:meth:`ended` lists them); under ``autoreset`` each is marked to start the next
        one at the next call.

        A non-finite action leaves its env unchanged with code ``INVALID_ACTION`` (the callers
        check actions first). ``fresh``: write the observations, info rows, rewards and flags into
        arrays that no caller holds (:meth:`new_outputs`), which the caller may hand out without a
        copy; the rows of envs left alone are then undefined. ``action``: the step reads the
        actions from there instead (:meth:`step_in_place`). ``timed``: a step of every env, which
        :attr:`thread_choice` times to choose between the threads and one.
        """
        if self._lent:
            self._reclaim()
        if fresh:
            self.new_outputs()
        if self.threads > 1 and may_run_parallel():
            choice = self.thread_choice
            parallel = choice.use_parallel() if timed else choice.parallel
            start = perf_counter()
            if parallel:
                with PARALLEL_LOCK:  # numba's workqueue layer aborts on concurrent launches
                    if action is None:
                        marked = self._parallel(*self._parallel_args)
                    else:  # the same arguments with another action array
                        head, tail = self._parallel_args[:3], self._parallel_args[4:]
                        marked = self._parallel(*head, action, *tail)
            else:
                marked = self._run_serial(action)
            if timed:
                choice.record(perf_counter() - start)
        elif action is None:  # the single env's step, kept short
            marked = self._serial(*self._args)
        else:
            marked = self._run_serial(action)
        return marked

    def _run_serial(self, action: np.ndarray | None) -> int:
        if action is None:
            return self._serial(*self._args)
        head, tail = self._args[:4], self._args[5:]  # the same arguments with another action array
        return self._serial(*head, action, *tail)

    def _bind_args(self) -> None:
        arrays = (
            self.fbuf,
            self.ibuf,
            self.action,
            self.fconf,
            self.iconf,
            self.goals,
            self.draws,
            self.obs,
            self.obs if self._obs_rows is None else self._obs_rows,  # where the step writes them
            self.info_rows,
            self.out,
        )
        self._args = (0, self._blocks, *arrays, self.scratch[0])  # step_blocks
        # a batch of one steps with the step compiled at install, where it is built (quadenv._aot)
        aot = installed_kernel(type(self.task)) if self.num_envs == 1 else None
        kernels = self._kernels
        self._serial = _callable_step(kernels.step_blocks if aot is None else aot)
        self._parallel = _callable_step(kernels.step_blocks_parallel)
        self._serial_is_aot = aot is not None
        self._no_action = self.action if aot is not None else self._action32  # run_starts
        self._parallel_args = (self.threads, *arrays, self.scratch, self._counts)
        self._obs0, self._info0 = self.obs[0], self.info_rows[0]  # the single env's rows
        del arrays
        # the output arrays' reference counts with nobody else holding them (new_outputs)
        self._own_refs = (refcount(self.obs), refcount(self.info_rows), refcount(self.out))

    def new_outputs(self, keep: bool = False) -> None:
        """Let the next kernel call write its observations, info rows, rewards and flags into
        arrays that no caller holds, so that the arrays handed out so far stay the caller's.

        An output array that nothing outside the batch refers to any more is written again (a
        caller that dropped it cannot tell, and its memory is still in the cache). One that a
        caller still holds, itself or through a view, an export or a dict, is set aside and
        replaced by the one set aside before, if the caller has let go of that one by now (a loop
        that keeps a step's results until the next step's return), else by a new one. CPython's
        reference count tells them apart: every reference, view (through its ``base``), buffer
        export and DLPack capsule counts. ``keep``: the observations and info rows start as
        copies of the last (the rows of envs left alone keep their values); else they are
        undefined until written. The flags and rewards are always written anew."""
        held = self._held_outputs()
        if not any(held):
            return
        spares = self._spares
        for name, is_held in zip(_OUTPUTS, held):
            if not is_held:
                continue
            last = getattr(self, name)
            if _SPARE_FREE is not None and name in spares and refcount(spares[name]) == _SPARE_FREE:
                array = spares[name]
                if keep and name != "out":
                    np.copyto(array, last)
            else:
                array = last.copy() if keep and name != "out" else np.empty_like(last)
            spares[name] = last  # until its caller lets go of it
            setattr(self, name, array)
            del last, array
        self._bind_args()

    def _held_outputs(self) -> tuple[bool, bool, bool]:
        """Whether anything outside the batch refers to its observation, info-row and output
        arrays (True where the reference counts cannot tell)."""
        free = self._own_refs
        if free[0] is None:
            return True, True, True
        return (
            refcount(self.obs) != free[0],
            refcount(self.info_rows) != free[1],
            refcount(self.out) != free[2],
        )

    @property
    def rewards(self) -> np.ndarray:
        """The last call's rewards (N,), a view of its outputs."""
        return self.out[OUT.reward]

    def flags(self) -> tuple[np.ndarray, np.ndarray]:
        """The last call's terminated and truncated flags: bool arrays (N,), views of its
        outputs."""
        flags, n = self.out[OUT.flags].view(np.bool_), self.num_envs
        return flags[:n], flags[n : 2 * n]

    def ended(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """The envs whose episode the last call ended (terminated or truncated), first to last,
        and their termination codes (``reasons`` indices, 0 where truncated): integer arrays
        (count,) (``count``: what :meth:`run` returned)."""
        lists = self.out[OUT.ended : OUT.ended_code + 1, :count].astype(np.intp)
        return lists[0], lists[1]

    def step(self, actions=None, fresh: bool = False) -> int:
        """Set the actions (N, 4) and :meth:`run` the step."""
        if actions is not None:  # else the caller has filled self.action
            self.action[...] = actions
        return self.run(fresh, timed=True)

    def run_starts(self) -> int:
        """:meth:`run` where no env is stepped (only episode starts): the step then reads no
        action, and is handed a float32 array, the action space's type, so that a vector env's
        resets and steps share one compiled step (the other type compiles on first use)."""
        return self.run(False, self._no_action)

    def step_in_place(self, actions: np.ndarray) -> int:
        """:meth:`step` into fresh outputs with the step reading ``actions`` where they are,
        without a copy: a C-contiguous, writeable, aligned ``ACTION_DTYPES`` array (N, 4) of
        finite actions (``sim.kernel.actions_finite``)."""
        if self._serial_is_aot and actions.dtype != np.float64:  # compiled for float64 only
            self.action[...] = actions
            actions = self.action
        return self.run(True, actions, timed=True)

    def set_autoreset(self, enabled: bool, max_episode_steps: int | None) -> None:
        """Truncation after ``max_episode_steps`` (None: never), counted in the step, and
        whether the step marks an ended episode to start at the next call (a vector env in
        NEXT_STEP mode), drawn from the env's generator."""
        self.iconf[ICONF.max_steps] = max_episode_steps or 0
        self.iconf[ICONF.autoreset] = int(enabled)

    def vehicle_params(self, i: int) -> QuadParams:
        """The simulated vehicle of env i this episode (differs from ``params`` under domain
        randomisation, a disturbance motor lag or a motor-lag range)."""
        return QuadParams(**dict(zip(MODEL_FIELDS, self.model[i].tolist())))

    def episode_delays(self, i: int) -> tuple[int, int]:
        """Env i's action latency and observation delay this episode [control steps]."""
        return int(self.ibuf[i, IROW.action_delay]), int(self.ibuf[i, IROW.observation_delay])

    # The single env's info --------------------------------------------------------------------
    def info(self) -> dict:
        """The info dict of env 0 after its last reset or step (the single env's)."""
        row = self._info0.copy()  # one copy; the arrays are views of it
        info = {
            "state": row[_INFO_STATE],
            "rotor_speeds": row[_INFO_ROTOR],
            "reward_terms": dict(zip(self._term_names, row[self._info_terms].tolist())),
        }
        meta = self._meta0
        code = meta.item(IROW.code)
        if code:
            info["termination_reason"] = self.reasons[code]
        if self._task_info is not None:
            info.update(self._task_info(meta, code))
        if self._has_wind:
            info["wind_force"] = row[_INFO_FORCE]
        return info
