"""The batch of N simulated quadcopters that both the single and the vector env drive.

It owns every per-env array (preallocated, EnvPool-style), one random generator per env, and the
task; :meth:`QuadBatch.step` runs the fused kernel of :mod:`quadenv.envs.kernel` over the batch.
The single env is a batch of one.
"""

from __future__ import annotations

import numpy as np

from quadenv import actions as act
from quadenv.config import from_mapping
from quadenv.disturbances import Disturbances
from quadenv.envs import kernel as kn
from quadenv.params import MODEL_FIELDS, MODEL_SIZE, QuadParams
from quadenv.tasks.base import cos_deg
from quadenv.tasks.checkpoint import CheckpointTask
from quadenv.tasks.hover import HoverTask
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

# A batch at least this large runs its kernel on all cores.
PARALLEL_MIN_ENVS = 256

_IDX = {name: MODEL_FIELDS.index(name) for name in MODEL_FIELDS}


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
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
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
        self.model = np.tile(true.as_array(), (n, 1))

        self.action_hover = self._hover_action()
        self.fconf = np.zeros(kn.F_SIZE)
        self.fconf[kn.F_NOMINAL : kn.F_NOMINAL + MODEL_SIZE] = self.params.as_array()
        self.fconf[kn.F_RATE_GAIN : kn.F_RATE_GAIN + 3] = self.rate_loop.gain
        self.fconf[kn.F_RATE_MAX : kn.F_RATE_MAX + 3] = self.rate_loop.rate_max
        self.fconf[kn.F_ACTION_HOVER : kn.F_ACTION_HOVER + 4] = self.action_hover
        self.fconf[kn.F_WEIGHTS : kn.F_WEIGHTS + len(REWARD_TERMS)] = task.reward.as_array()
        self.fconf[kn.F_H] = self.dt / self.substeps
        self.fconf[kn.F_COS_TILT] = cos_deg(task.tilt_limit_deg)
        self.fconf[kn.F_REACH] = task.reach_radius if self.is_checkpoint else 0.0
        self.iconf = np.zeros(kn.I_SIZE, dtype=np.int64)
        self.iconf[kn.I_MODE] = mode
        self.iconf[kn.I_SUBSTEPS] = self.substeps
        self.iconf[kn.I_METHOD] = 0 if integrator == "rk4" else 1
        self.iconf[kn.I_TASK] = kn.TASK_CHECKPOINT if self.is_checkpoint else kn.TASK_HOVER
        self.iconf[kn.I_DRAG] = int(bool(drag))
        self.iconf[kn.I_GYRO] = int(bool(gyroscopic))
        self.iconf[kn.I_LAST_ACTION] = int(self.include_last_action)

        capacity = task.max_checkpoints if self.is_checkpoint else 1
        self.state = np.zeros((n, 12))
        self.rotor = np.zeros((n, 4))
        self.action = np.zeros((n, 4))
        self.goals = np.zeros((n, capacity, 3))
        self.goal_meta = np.zeros((n, 2), dtype=np.int64)
        self.track = np.zeros((n, kn.TRACK_SIZE))
        self.obs = np.zeros((n, self.obs_size), dtype=np.float32)
        self.reward = np.zeros(n)
        self.terms = np.zeros((n, len(REWARD_TERMS)))
        self.code = np.zeros(n, dtype=np.int64)
        self.scratch = np.zeros((n, kn.SCRATCH_SIZE))
        self.active = np.ones(n, dtype=np.bool_)
        self.gust = np.zeros((n, 3))
        self.force = np.zeros((n, 3)) if self.disturbances.has_wind else np.zeros((1, 3))
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._kernel = kn.step_batch_parallel if n >= PARALLEL_MIN_ENVS else kn.step_batch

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
        options = dict(options or {})
        self.rngs[i] = rng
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
        self._draw_model(i, rng)
        self.state[i] = start
        self.rotor[i] = self.params.hover_omega  # a vehicle that starts in the air spins at hover
        self.action[i] = self.action_hover
        self.goals[i, : goals.shape[0]] = goals
        self.goal_meta[i] = (0, goals.shape[0])
        lo, hi = self.task.bounds(goals)
        self.track[i, kn.K_LO : kn.K_LO + 3] = lo
        self.track[i, kn.K_HI : kn.K_HI + 3] = hi
        self.track[i, kn.K_PREV_DIST] = np.linalg.norm(goals[0] - start[0:3])
        d = self.disturbances
        if d.gust_std > 0.0:
            self.gust[i] = d.gust_std * rng.standard_normal(3)
        self.code[i] = kn.RUNNING
        self.reward[i] = 0.0
        self.terms[i] = 0.0

    def observe(self, index: np.ndarray) -> None:
        """Fill the observations of the envs in ``index`` (after their reset)."""
        index = np.asarray(index, dtype=np.int64)
        b = self
        kn.observe_batch(index, b.state, b.goals, b.goal_meta, b.iconf, b.action, b.obs)
        if self.disturbances.observation_noise_std > 0.0:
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

    def step(self, actions) -> None:
        """Advance the active envs by one control period; fills obs, reward, terms, code."""
        np.copyto(self.action, actions)
        if self.disturbances.has_wind:
            self._update_wind()
        self._kernel(self.active, self.state, self.rotor, self.action, self.model, self.fconf,
                     self.iconf, self.force, self.goals, self.goal_meta, self.track, self.obs,
                     self.reward, self.terms, self.code, self.scratch)  # fmt: skip
        if self.disturbances.observation_noise_std > 0.0:
            for i in np.flatnonzero(self.active):
                self._add_noise(i)

    def vehicle_params(self, i: int) -> QuadParams:
        """The simulated vehicle of env i this episode (differs from ``params`` under domain
        randomisation or a disturbance motor lag)."""
        return QuadParams(**dict(zip(MODEL_FIELDS, self.model[i].tolist())))

    # Per-env info ----------------------------------------------------------------------------
    def info(self, i: int) -> dict:
        """The info dict of env i after its last reset or step."""
        info = {
            "state": self.state[i].copy(),
            "rotor_speeds": self.rotor[i].copy(),
            "reward_terms": dict(zip(REWARD_TERMS, self.terms[i].tolist())),
        }
        code = int(self.code[i])
        if code != kn.RUNNING:
            info["termination_reason"] = TERMINATION_REASONS[code]
        if self.is_checkpoint:
            info["checkpoint_index"] = int(self.goal_meta[i, 0])
            info["is_success"] = code == kn.SUCCESS
        if self.disturbances.has_wind:
            info["wind_force"] = self.force[i].copy()
        return info
