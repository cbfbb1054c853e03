"""The batch of N simulated quadcopters that both the single and the vector env drive.

It owns every per-env array (preallocated, EnvPool-style), one random generator per env, and the
task; :meth:`QuadBatch.step` runs the fused kernel of :mod:`quadenv.envs.kernel` over the batch.
The single env is a batch of one.
"""

from __future__ import annotations

import numpy as np

from quadenv import actions as act
from quadenv._threads import may_run_parallel, thread_count
from quadenv.config import check_count, check_number, from_mapping
from quadenv.disturbances import Disturbances
from quadenv.envs import kernel as kn
from quadenv.params import MODEL_FIELDS, QuadParams
from quadenv.tasks.base import cos_deg
from quadenv.tasks.checkpoint import CheckpointTask
from quadenv.tasks.hover import HoverTask
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

_IDX = {name: MODEL_FIELDS.index(name) for name in MODEL_FIELDS}
_TERMS = slice(kn.B_TERMS, kn.B_TERMS + len(REWARD_TERMS))
_STATE = slice(kn.B_STATE, kn.B_STATE + 12)
_ROTOR = slice(kn.B_ROTOR, kn.B_ROTOR + 4)


def observation_layout(task, include_last_action: bool) -> dict[str, slice]:
    """Name -> slice of the observation vector (documented in each env card)."""
    names: list[tuple[str, int]]
    if isinstance(task, HoverTask):
        names = [("target_error", 3)]
    else:
        names = [("checkpoint_error", 3), ("next_checkpoint_error", 3), ("checkpoint_progress", 1)]
    names += [("velocity", 3), ("rotation", 9), ("rates", 3)]
    if include_last_action:
        names.append(("last_action", 4))
    layout, start = {}, 0
    for name, size in names:
        layout[name] = slice(start, start + size)
        start += size
    return layout


def _params(params) -> QuadParams:
    if params is None:
        return QuadParams()
    if isinstance(params, QuadParams):
        return params
    return QuadParams.from_dict(params)


# The keyword arguments of QuadBatch besides the task: every env takes them.
CONFIG_KEYS = (
    "params", "action_mode", "dt", "substeps", "integrator", "include_last_action",
    "disturbances", "rate_loop", "drag", "gyroscopic", "num_threads",
)  # fmt: skip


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


class QuadBatch:
    """N quadcopters, one task, one configuration (see the env cards for the arguments)."""

    def __init__(
        self,
        num_envs: int,
        task: HoverTask | CheckpointTask,
        *,
        params: QuadParams | dict | None = None,
        action_mode: str = "thrust_torque",
        dt: float = 0.01,
        substeps: int = 1,
        integrator: str = "rk4",
        include_last_action: bool = False,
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
        self.task = task
        self.params = _params(params)
        self.action_mode = action_mode
        mode = act.check_mode(action_mode)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.include_last_action = bool(include_last_action)
        self.disturbances = from_mapping(Disturbances, disturbances, "disturbances")
        self.rate_loop = from_mapping(act.RateLoop, rate_loop, "rate_loop")
        self.is_checkpoint = isinstance(task, CheckpointTask)
        self.observation_layout = observation_layout(task, self.include_last_action)
        self.obs_size = max(s.stop for s in self.observation_layout.values())
        self._noise_mask = np.ones(self.obs_size, dtype=bool)
        for name in ("checkpoint_progress", "last_action"):
            if name in self.observation_layout:
                self._noise_mask[self.observation_layout[name]] = False

        # The simulated vehicle: nominal parameters with the disturbances' motor lag.
        true = self.params
        if self.disturbances.motor_tau is not None:
            true = true.replace(motor_tau=self.disturbances.motor_tau)
        self.true_params = true

        self.action_hover = self._hover_action()
        self.fconf = np.zeros(kn.F_SIZE)
        self.fconf[kn.F_RATE_GAIN : kn.F_RATE_GAIN + 3] = self.rate_loop.gain
        self.fconf[kn.F_RATE_MAX : kn.F_RATE_MAX + 3] = self.rate_loop.rate_max
        self.fconf[kn.F_ACTION_HOVER : kn.F_ACTION_HOVER + 4] = self.action_hover
        self.fconf[kn.F_WEIGHTS : kn.F_WEIGHTS + len(REWARD_TERMS)] = task.reward.as_array()
        self.fconf[kn.F_H] = self.dt / self.substeps
        self.fconf[kn.F_COS_TILT] = cos_deg(task.tilt_limit_deg)
        self.fconf[kn.F_REACH] = task.reach_radius if self.is_checkpoint else 0.0
        self.fconf[kn.F_NOMINAL : kn.F_NOMINAL + len(MODEL_FIELDS)] = self.params.as_array()
        self.iconf = np.zeros(kn.I_SIZE, dtype=np.int64)
        self.iconf[kn.I_MODE] = mode
        self.iconf[kn.I_SUBSTEPS] = self.substeps
        self.iconf[kn.I_METHOD] = 0 if integrator == "rk4" else 1
        self.iconf[kn.I_TASK] = kn.TASK_CHECKPOINT if self.is_checkpoint else kn.TASK_HOVER
        self.iconf[kn.I_DRAG] = int(bool(drag))
        self.iconf[kn.I_GYRO] = int(bool(gyroscopic))
        self.iconf[kn.I_LAST_ACTION] = int(self.include_last_action)

        capacity = task.max_checkpoints if self.is_checkpoint else 1
        # One float row and one integer row per env (layouts in quadenv.envs.kernel); the named
        # arrays below are views into them.
        self.fbuf = np.zeros((n, kn.FBUF_SIZE))
        self.ibuf = np.zeros((n, kn.IBUF_SIZE), dtype=np.int64)
        self._bind_views()
        self.model[:] = true.as_array()
        self.active[:] = 1
        self.action = np.zeros((n, 4))
        self.goals = np.zeros((n, capacity, 3))
        self.obs = np.zeros((n, self.obs_size), dtype=np.float32)
        self.info_rows = np.zeros((n, kn.INFO_SIZE))  # the last step's info arrays (kernel layout)
        self.gust = np.zeros((n, 3))
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._has_wind = self.disturbances.has_wind
        self._noise = self.disturbances.observation_noise_std > 0.0
        self._gusts = self.disturbances.gust_std > 0.0
        self._randomises = self.disturbances.randomises
        self._hover_rotors = np.full(4, self.params.hover_omega)
        self._start_half = task.start.half_widths
        self._fixed_goals = None  # (goals, lo, hi, start centre) when every episode has the same
        if not (self.is_checkpoint and task.checkpoints is None and task.layout == "random"):
            goals = task.goals(None) if self.is_checkpoint else task.goals()
            lo, hi = task.bounds(goals)
            center = np.zeros(12)
            center[0:3] = task.start_position if self.is_checkpoint else goals[0]
            self._fixed_goals = (goals, lo, hi, center)
        self.draws_per_step = self._has_wind or self._noise  # the step uses the generators
        self.threads = thread_count(n, num_threads)  # threads that step the batch
        self._args = None  # the kernel's arguments (rebuilt when obs or goals is replaced)
        self._blocks = kn.num_blocks(n)

    _VIEWS = ("state", "rotor", "model", "force", "reward", "terms", "goal_index", "code", "active",
              "_row0")  # fmt: skip

    def _bind_views(self) -> None:
        self.state = self.fbuf[:, kn.B_STATE : kn.B_STATE + 12]
        self.rotor = self.fbuf[:, kn.B_ROTOR : kn.B_ROTOR + 4]
        self.model = self.fbuf[:, kn.B_MODEL : kn.B_MODEL + len(MODEL_FIELDS)]  # simulated vehicles
        self.force = self.fbuf[:, kn.B_FORCE : kn.B_FORCE + 3]  # wind force [N]
        self.reward = self.fbuf[:, kn.B_REWARD]
        self.terms = self.fbuf[:, kn.B_TERMS : kn.B_TERMS + len(REWARD_TERMS)]
        self.goal_index = self.ibuf[:, kn.J_GOAL]
        self.code = self.ibuf[:, kn.J_CODE]
        self.active = self.ibuf[:, kn.J_ACTIVE]
        # env 0's rows, for the single env's per-step info without re-slicing
        self._row0 = (self.fbuf[0, : kn.B_ROTOR + 4], self.fbuf[0, _TERMS], self.ibuf[0])

    def __getstate__(self) -> dict:
        # pickle would turn the views into copies; they are rebuilt on load
        state = {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}
        state["_args"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------------------------------------
    def _hover_action(self) -> np.ndarray:
        p = self.params
        if self.action_mode == "rotor_speeds":
            return act.encode_rotor_speeds(np.full(4, p.hover_omega), p).astype(np.float64)
        hover = act.encode_thrust_torque([p.hover_thrust, 0.0, 0.0, 0.0], p).astype(np.float64)
        return hover

    def _draw_model(self, i: int, rng: np.random.Generator) -> None:
        d = self.disturbances
        row = self.true_params.as_array()
        if d.randomises:
            factors = rng.uniform(-1.0, 1.0, 4) * [d.mass_range, d.inertia_range, d.k_range, d.b_range]
            row[_IDX["m"]] *= 1.0 + factors[0]
            for name in ("Ixx", "Iyy", "Izz"):
                row[_IDX[name]] *= 1.0 + factors[1]
            row[_IDX["k"]] *= 1.0 + factors[2]
            row[_IDX["b"]] *= 1.0 + factors[3]
        self.model[i] = row

    def reset_env(self, i: int, rng: np.random.Generator, options: dict | None = None) -> None:
        """Start episode of env i: draws from ``rng`` (kept as env i's generator) in a fixed order:
        course, start state, vehicle parameters, gusts."""
        self.rngs[i] = rng
        if not options and self._fixed_goals is not None:  # the common case, on the hot path
            self.reset_envs(np.array([i], dtype=np.int64))
            return
        options = dict(options or {})
        state = options.pop("state", None)
        if self.is_checkpoint:
            goals = self.task.goals(rng, options.pop("checkpoints", None))
        else:
            goals = self.task.goals(options.pop("target", None))
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}")
        if goals.shape[0] > self.goals.shape[1]:  # a longer course than the batch holds: grow
            grown = np.zeros((self.num_envs, goals.shape[0], 3))
            grown[:, : self.goals.shape[1]] = self.goals
            self.goals = grown
        if state is None:
            start = self.task.sample_start(rng, goals)
        else:
            start = np.asarray(state, dtype=np.float64)
            if start.shape != (12,) or not np.all(np.isfinite(start)):
                raise ValueError(f"options['state'] must be 12 finite numbers, got {state!r}")
            if abs(start[4]) >= np.pi / 2:
                raise ValueError("options['state'] has |theta| >= 90 degrees, where W_eta is singular")
        lo, hi = self.task.bounds(goals)
        self._begin(i, rng, goals, start, lo, hi)

    def reset_envs(self, index: np.ndarray) -> None:
        """:meth:`reset_env` without options for the envs in ``index``, each with its own
        generator: the same draws in the same order, with the rows written all at once."""
        if self._fixed_goals is None:  # a course per episode: one at a time
            for i in index:
                self.reset_env(int(i), self.rngs[i])
            return
        goals, lo, hi, center = self._fixed_goals
        starts = np.empty((len(index), 12))
        rngs = self.rngs
        if self._randomises or self._gusts:
            for row, i in enumerate(index):
                rng = rngs[i]
                rng.random(out=starts[row])
                if self._randomises:
                    self._draw_model(int(i), rng)
                if self._gusts:
                    self.gust[i] = self.disturbances.gust_std * rng.standard_normal(3)
        else:
            for row, i in enumerate(index):
                rngs[i].random(out=starts[row])
        kn.reset_rows(np.asarray(index, dtype=np.int64), starts, center, self._start_half,
                      self._hover_rotors, lo, hi, goals, self.action_hover, self.fbuf, self.ibuf,
                      self.action, self.goals)  # fmt: skip

    def _begin(self, i, rng, goals, start, lo, hi) -> None:
        """Write env i's new episode (after the course and start draws, so that the draws keep
        their order: course, start, vehicle parameters, gusts)."""
        if self._randomises:
            self._draw_model(i, rng)
        # the row writer of the common case, given the start itself: start + 0 (2 * 0 - 1) = start
        kn.reset_rows(np.array([i], dtype=np.int64), np.zeros((1, 12)), start, np.zeros(12),
                      self._hover_rotors, lo, hi, goals, self.action_hover, self.fbuf, self.ibuf,
                      self.action, self.goals)  # fmt: skip
        if self._gusts:
            self.gust[i] = self.disturbances.gust_std * rng.standard_normal(3)

    def observe(self, index: np.ndarray) -> None:
        """Fill the observations of the envs in ``index`` (after their reset)."""
        index = np.asarray(index, dtype=np.int64)
        kn.observe_batch(index, self.fbuf, self.ibuf, self.goals, self.iconf, self.action, self.obs)
        if self._noise:
            for i in index:
                self._add_noise(i)

    def _add_noise(self, i: int) -> None:
        noise = self.rngs[i].standard_normal(self.obs_size) * self.disturbances.observation_noise_std
        self.obs[i] += np.where(self._noise_mask, noise, 0.0).astype(np.float32)

    def _update_wind(self) -> None:
        d = self.disturbances
        if d.gust_std > 0.0:
            decay = np.exp(-self.dt / d.gust_timescale)
            spread = d.gust_std * np.sqrt(1.0 - decay**2)
            for i in np.flatnonzero(self.active):
                self.gust[i] = self.gust[i] * decay + spread * self.rngs[i].standard_normal(3)
        air = np.asarray(d.wind_velocity) + self.gust  # (N, 3)
        drag = self.model[:, [_IDX["Ax"], _IDX["Ay"], _IDX["Az"]]]
        np.multiply(drag, air, out=self.force)  # the drag of Eq. 21 on the air-relative velocity

    def step(self, actions=None, fresh: bool = False) -> None:
        """Advance the active envs by one control period; fills obs, reward, terms, code and the
        info rows.

        ``actions`` (N, 4) must be finite (the callers check); a non-finite one leaves its env
        unchanged with code ``INVALID_ACTION``. ``fresh``: write the observations and info rows
        into new arrays, which the caller may hand out without a copy (the vector env); the rows
        of envs that are not stepped (inactive ones) are then the caller's to fill, after their
        reset (:meth:`observe`, :meth:`info_snapshot`).
        """
        if actions is not None:  # else the caller has filled self.action
            self.action[...] = actions
        if self._has_wind:
            self._update_wind()
        if fresh:
            self.obs = np.empty_like(self.obs)
            self.info_rows = np.empty_like(self.info_rows)
        args = self._args
        if (
            args is None
            or args[5] is not self.goals
            or args[6] is not self.obs
            or args[7] is not self.info_rows
        ):
            self._args = (self.fbuf, self.ibuf, self.action, self.fconf, self.iconf, self.goals,
                          self.obs, self.info_rows)  # fmt: skip
        if self.threads > 1 and may_run_parallel():
            kn.step_blocks_parallel(self.threads, *self._args)
        else:
            kn.step_blocks(0, self._blocks, *self._args)
        if self._noise:
            for i in np.flatnonzero(self.active):
                self._add_noise(i)

    def info_snapshot(self, index=None) -> np.ndarray:
        """Info rows (kernel layout) from the envs' present state: for all envs in a new array, or,
        with ``index``, written into ``info_rows`` for those envs (after their reset)."""
        rows = self.info_rows if index is not None else np.empty_like(self.info_rows)
        index = slice(None) if index is None else index
        rows[index, kn.INFO_STATE : kn.INFO_ROTOR + 4] = self.fbuf[index, kn.B_STATE : kn.B_ROTOR + 4]
        rows[index, kn.INFO_TERMS :] = self.fbuf[index, _TERMS]
        return rows

    def vehicle_params(self, i: int) -> QuadParams:
        """The simulated vehicle of env i this episode (differs from ``params`` under domain
        randomisation or a disturbance motor lag)."""
        return QuadParams(**dict(zip(MODEL_FIELDS, self.model[i].tolist())))

    # The single env's info --------------------------------------------------------------------
    def info(self) -> dict:
        """The info dict of env 0 after its last reset or step (the single env's)."""
        physical, terms, meta = self._row0
        physical = physical.copy()  # one copy; the entries are views of it
        info = {
            "state": physical[_STATE],
            "rotor_speeds": physical[_ROTOR],
            "reward_terms": dict(zip(REWARD_TERMS, terms.tolist())),
        }
        code = meta.item(kn.J_CODE)
        if code:
            info["termination_reason"] = TERMINATION_REASONS[code]
        if self.is_checkpoint:
            info["checkpoint_index"] = int(meta[kn.J_GOAL])
            info["is_success"] = code == kn.SUCCESS
        if self._has_wind:
            info["wind_force"] = self.force[0].copy()
        return info
