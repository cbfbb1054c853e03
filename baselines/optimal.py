"""The optimal-control bound on hover: the least RMS position error that any policy can fly in an
episode, found by trajectory optimisation of the full nonlinear model.

For each episode of a hover suite whose dynamics are deterministic and known (no wind, gusts,
motor lag or randomised vehicle; observation noise changes what a policy sees, not what the
vehicle can do, so it is allowed), from the episode's exact start state (``env.reset(seed=s)``'s
``info["state"]``)::

    minimise    sum_{k=1..N} |xi_k - xi_target|^2       (N: the episode's steps)
    subject to  x_{k+1} = F(x_k, a_k)                    the env's own control step
                -1 <= a_k <= 1                           the rotor_speeds action: the rotor box
                cos(phi_k) cos(theta_k) >= cos(tilt_limit) + TILT_MARGIN
                |xi_k - xi_target| <= arena_half_extent - ARENA_MARGIN  (per axis)

``F`` is the env's step written again in CasADi: the Newton-Euler derivative of
:func:`quadenv.sim.dynamics.derivative` (drag and gyroscopic switches, the simulated vehicle's
parameters) under ``substeps`` steps of RK4 (or explicit Euler) with the rotor command held over
the control step, from the ``rotor_speeds`` action ``omega = omega_min + (a + 1) / 2 (omega_max
- omega_min)``. The sum is ``N * RMS^2`` of the benchmark's metric (the distance to the target of
the states after each step, :func:`quadenv.train.benchmark.episode_metrics`), so its minimum is
the least RMS. Multiple shooting: every state and action is a variable and the steps are equality
constraints; CasADi gives exact first and second derivatives and IPOPT solves, warm-started from
the LQR's closed-loop flight (:class:`quadenv.baselines.lqr.LQRPolicy`). The two margins keep the
solution off the env's termination rules by rounding. The actions found are replayed through the
env from the same seed; the replayed RMS is what is stored (it is flown by the env itself) beside
the optimiser's own.

Why it bounds every policy: the optimiser knows the start state exactly, flies the same
dynamics with nothing random, and may choose any rotor command in the box at every control step.
Every action mode gives one rotor command per control step within that box (``thrust_torque``
through the mixer, ``thrust_rates`` through its rate loop where ``substeps == 1``), and a policy,
however it uses its observations, flies one such sequence of commands; on deterministic dynamics
no feedback does better than the best open-loop sequence. IPOPT finds a local optimum, so the
figure is the least RMS found: achievable (the replay) and below every policy measured
(``tests/test_optimal_bound.py``). Episodes that crash are not comparable (their RMS covers only
the steps before the crash).

The figures live in ``baselines/data/optimal_bound.json`` (:data:`CACHE`), written by
``python -m quadenv.train.bound`` and read by :func:`optimal_bound`. docs/baselines.md has the
figures and the cache's format.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadenv.sim.params import QuadParams

HOVER_ID = "quadenv/Hover-v0"
CACHE = Path(__file__).resolve().parent / "data" / "optimal_bound.json"
CACHE_FORMAT = 1
TILT_MARGIN = 1e-6  # in cos(tilt): about 6e-5 degrees inside the limit
ARENA_MARGIN = 1e-6  # [m]
# The task's settings that the bound depends on (its reward, for one, changes nothing here)
TASK_KEYS = ("target", "start", "arena_half_extent", "tilt_limit_deg")
# The LQR whose flight starts the optimisation: the (Q 10 on position, 0.1 on the rest, R 1),
# fixed here so that the cache is regenerated from the same starts whatever the shipped weights
WARM_START_WEIGHTS = {"position": 10.0, "angle": 0.1, "yaw": 0.1, "velocity": 0.1, "rate": 0.1,
                      "thrust": 1.0, "torque": 1.0}  # fmt: skip
IPOPT_OPTIONS = {
    "tol": 1e-10,
    "acceptable_tol": 1e-8,
    "max_iter": 1000,
    "print_level": 0,
    "sb": "yes",
}


def _casadi():
    try:
        import casadi
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            'the optimal-control bound needs CasADi: pip install "quadenv[optimal]"'
        ) from None
    return casadi


def _plain(value):
    """JSON-ready copies of configuration values (dataclasses, tuples, numpy numbers)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class BoundSettings:
    """What the bound of an episode depends on: the simulated vehicle, the integration, the
    task's start, target and limits, the episode length; and the env keywords that build it."""

    params: QuadParams
    dt: float
    substeps: int
    integrator: str
    drag: bool
    gyroscopic: bool
    task: dict  # TASK_KEYS of the hover task
    steps: int
    env_kwargs: dict = field(compare=False, repr=False)

    def as_dict(self) -> dict:
        return {
            "params": _plain(self.params),
            "dt": self.dt,
            "substeps": self.substeps,
            "integrator": self.integrator,
            "drag": self.drag,
            "gyroscopic": self.gyroscopic,
            "task": _plain(self.task),
            "steps": self.steps,
        }

    def digest(self) -> str:
        """sha256 of :meth:`as_dict` (values, not source code), the cache's key."""
        text = json.dumps(self.as_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def target(self) -> np.ndarray:
        return np.asarray(self.task["target"], dtype=np.float64)


def _suite_parts(suite) -> tuple[str, dict, dict]:
    """(env_id, kwargs, vehicle) of a benchmark suite: a ``SuiteConfig`` or a mapping."""
    names = ("env_id", "kwargs", "vehicle")
    if isinstance(suite, Mapping):
        env_id, kwargs, vehicle = (suite.get(name) for name in names)
    else:
        env_id, kwargs, vehicle = (getattr(suite, name, None) for name in names)
    return env_id or HOVER_ID, dict(kwargs or {}), dict(vehicle or {})


def bound_settings(suite) -> BoundSettings | None:
    """The :class:`BoundSettings` of a benchmark suite (a ``SuiteConfig`` of
    :mod:`quadenv.train.benchmark` or a mapping of its ``env_id``, ``kwargs`` and ``vehicle``),
    or None where its dynamics are not deterministic and known: another task than Hover, wind,
    gusts, a motor lag, a randomised vehicle, the ground effect. The vehicle's factors apply to
    the nominal parameters, as the benchmark's simulated vehicle."""
    import gymnasium as gym

    import quadenv  # noqa: F401  (registers the envs)
    from quadenv.sim.disturbances import Disturbances

    env_id, kwargs, vehicle = _suite_parts(suite)
    if env_id != HOVER_ID:
        return None
    disturbances = kwargs.get("disturbances")
    if not isinstance(disturbances, Disturbances):
        disturbances = Disturbances.from_dict(disturbances or {})
    if (
        disturbances.has_wind
        or disturbances.vehicles_differ
        or (disturbances.motor_tau or 0.0) > 0.0
        or disturbances.ground_effect_radius > 0.0  # not in the CasADi model
    ):
        return None
    nominal = QuadParams.resolve(kwargs.get("params"))
    params = nominal.replace(**{k: getattr(nominal, k) * float(f) for k, f in vehicle.items()})
    if params.motor_tau > 0.0:
        return None
    env_kwargs = {**kwargs, "params": params}
    env = gym.make_vec(env_id, num_envs=1, **env_kwargs)
    try:
        task = {name: getattr(env.task, name) for name in TASK_KEYS}
        steps = int(env.max_episode_steps)
        dt = float(env.dt)
    finally:
        env.close()
    return BoundSettings(
        params=params,
        dt=dt,
        substeps=int(kwargs.get("substeps", 1)),
        integrator=str(kwargs.get("integrator", "rk4")),
        drag=bool(kwargs.get("drag", True)),
        gyroscopic=bool(kwargs.get("gyroscopic", True)),
        task=task,
        steps=steps,
        env_kwargs=env_kwargs,
    )


# The model in CasADi ------------------------------------------------------------------------------
def derivative(ca, s, w, p: QuadParams, drag: bool = True, gyroscopic: bool = True):
    """The Newton-Euler derivative of :func:`quadenv.sim.dynamics.derivative` (no external force or
    torque, no motor lag) as a CasADi expression of the state s (12) and rotor speeds w (4)."""
    s_phi, c_phi = ca.sin(s[3]), ca.cos(s[3])
    s_the, c_the = ca.sin(s[4]), ca.cos(s[4])
    s_psi, c_psi = ca.sin(s[5]), ca.cos(s[5])
    u = [w[i] * w[i] for i in range(4)]
    thrust = p.k * (u[0] + u[1] + u[2] + u[3])  # Eq. 7
    tau_phi = p.l * p.k * (u[3] - u[1])  # Eq. 8
    tau_theta = p.l * p.k * (u[2] - u[0])
    tau_psi = p.b * (-u[0] + u[1] - u[2] + u[3])  # Eq. 8 with E2
    vx, vy, vz, rp, rq, rr = s[6], s[7], s[8], s[9], s[10], s[11]
    yaw_part = s_phi * rq + c_phi * rr  # Eq. 4
    phi_dot = rp + yaw_part * s_the / c_the
    theta_dot = c_phi * rq - s_phi * rr
    psi_dot = yaw_part / c_the
    thrust_m = thrust / p.m  # Eq. 10: along R e_3 (Eq. 3), with the drag of Eq. 21
    on = 1.0 if drag else 0.0
    ax = thrust_m * (c_psi * s_the * c_phi + s_psi * s_phi) - on * p.Ax * vx / p.m
    ay = thrust_m * (s_psi * s_the * c_phi - c_psi * s_phi) - on * p.Ay * vy / p.m
    az = thrust_m * (c_the * c_phi) - p.g - on * p.Az * vz / p.m
    w_gamma = (1.0 if gyroscopic else 0.0) * (w[0] - w[1] + w[2] - w[3])  # Eq. 11
    gx, gy = p.I_M * rq * w_gamma, -p.I_M * rp * w_gamma
    p_dot = ((p.Iyy - p.Izz) * rq * rr - gx + tau_phi) / p.Ixx
    q_dot = ((p.Izz - p.Ixx) * rp * rr - gy + tau_theta) / p.Iyy
    r_dot = ((p.Ixx - p.Iyy) * rp * rq + tau_psi) / p.Izz
    return ca.vertcat(vx, vy, vz, phi_dot, theta_dot, psi_dot, ax, ay, az, p_dot, q_dot, r_dot)


def step_function(settings: BoundSettings):
    """The env's control step ``F(s, a)`` as a CasADi function of the state (12) and the
    ``rotor_speeds`` action a (4): the rotor command held over ``substeps`` steps."""
    ca = _casadi()
    p = settings.params
    s = ca.SX.sym("s", 12)
    a = ca.SX.sym("a", 4)
    w = p.omega_min + 0.5 * (a + 1.0) * (p.omega_max - p.omega_min)
    h = settings.dt / settings.substeps

    def f(x):
        return derivative(ca, x, w, p, settings.drag, settings.gyroscopic)

    x = s
    for _ in range(settings.substeps):
        if settings.integrator == "euler":
            x = x + h * f(x)
        else:
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6.0 * (((k1 + 2.0 * k2) + 2.0 * k3) + k4)
    return ca.Function("step", [s, a], [x])


class Problem:
    """The episode's NLP for one :class:`BoundSettings`, built once and solved per start state.

    Variables ``z = [x_1 .. x_N, a_0 .. a_{N-1}]`` (column-major: 12 N, then 4 N), the start
    state a parameter."""

    def __init__(self, settings: BoundSettings, ipopt_options: Mapping | None = None,
                 jit: bool | None = None) -> None:  # fmt: skip
        ca = _casadi()
        self.settings = settings
        n = self.steps = settings.steps
        target = settings.target
        X = ca.MX.sym("X", 12, n)
        A = ca.MX.sym("A", 4, n)
        x0 = ca.MX.sym("x0", 12)
        step = step_function(settings).map(n)
        defects = step(ca.horzcat(x0, X[:, :-1]), A) - X
        cost = ca.sumsqr(X[0:3, :] - ca.DM(target))
        cos_tilt = ca.cos(X[3, :]) * ca.cos(X[4, :])
        nlp = {
            "x": ca.veccat(X, A),
            "p": x0,
            "f": cost,
            "g": ca.vertcat(ca.vec(defects), ca.vec(cos_tilt)),
        }
        options = {**IPOPT_OPTIONS, **(ipopt_options or {})}
        if jit is None:
            jit = shutil.which("cc") is not None or shutil.which("gcc") is not None
        # compiled (the mapped step stays a loop in C: its derivatives evaluate 3-5 times faster
        # than CasADi's virtual machine on the expanded graph), or expanded where no compiler is
        compiled = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}}
        self.solver = ca.nlpsol(
            "bound", "ipopt", nlp, {**(compiled if jit else {"expand": True}), "print_time": False,
                                    **{f"ipopt.{k}": v for k, v in options.items()}}
        )  # fmt: skip
        half = settings.task["arena_half_extent"] - ARENA_MARGIN
        lbx = np.full((n, 16), -np.inf)
        ubx = np.full((n, 16), np.inf)
        lbx[:, 0:3], ubx[:, 0:3] = target - half, target + half
        self.lbx = np.concatenate([lbx[:, :12].ravel(), np.full(4 * n, -1.0)])
        self.ubx = np.concatenate([ubx[:, :12].ravel(), np.full(4 * n, 1.0)])
        cos_limit = math.cos(math.radians(settings.task["tilt_limit_deg"])) + TILT_MARGIN
        self.lbg = np.concatenate([np.zeros(12 * n), np.full(n, cos_limit)])
        self.ubg = np.concatenate([np.zeros(12 * n), np.full(n, np.inf)])

    def solve(self, start_state, states, actions) -> dict:
        """The optimum from ``start_state`` (12,), warm-started from ``states`` (N, 12: after
        each step) and ``actions`` (N, 4); its actions (N, 4), states, RMS and IPOPT's account."""
        n = self.steps
        z0 = np.concatenate([np.asarray(states).ravel(), np.clip(actions, -1.0, 1.0).ravel()])
        begin = time.perf_counter()
        sol = self.solver(x0=z0, p=np.asarray(start_state), lbx=self.lbx, ubx=self.ubx,
                          lbg=self.lbg, ubg=self.ubg)  # fmt: skip
        wall = time.perf_counter() - begin
        stats = self.solver.stats()
        z = np.asarray(sol["x"]).ravel()
        return {
            "actions": np.clip(z[12 * n :].reshape(n, 4), -1.0, 1.0),
            "states": z[: 12 * n].reshape(n, 12),
            "rms_optimiser": math.sqrt(float(sol["f"]) / n),
            "status": str(stats["return_status"]),
            "iterations": int(stats["iter_count"]),
            "wall_s": wall,
        }


# Flights through the env --------------------------------------------------------------------------
def start_states(settings: BoundSettings, seeds: Sequence[int]) -> np.ndarray:
    """The start states (len(seeds), 12) of the episodes of ``seeds``, as the benchmark's envs
    draw them."""
    import gymnasium as gym

    env = gym.make_vec(HOVER_ID, num_envs=len(seeds), **settings.env_kwargs)
    try:
        _, info = env.reset(seed=[int(s) for s in seeds])
        return np.array(info["state"], dtype=np.float64)
    finally:
        env.close()


def replay(settings: BoundSettings, seeds: Sequence[int], actions) -> np.ndarray:
    """The benchmark's RMS error (len(seeds),) of the ``rotor_speeds`` actions (len(seeds), N, 4)
    flown open-loop by the env from the seeds' starts; inf where an episode ends early."""
    import gymnasium as gym

    actions = np.asarray(actions, dtype=np.float64)
    kwargs = {**settings.env_kwargs, "action_mode": "rotor_speeds"}
    env = gym.make_vec(HOVER_ID, num_envs=len(seeds), **kwargs)
    try:
        env.reset(seed=[int(s) for s in seeds])
        squares = np.zeros(len(seeds))
        ended = np.zeros(len(seeds), dtype=bool)
        for k in range(settings.steps):
            _, _, terminated, truncated, info = env.step(np.ascontiguousarray(actions[:, k]))
            squares += np.sum((info["state"][:, 0:3] - settings.target) ** 2, axis=1)
            ended |= terminated | (truncated & (k < settings.steps - 1))
        return np.where(ended, np.inf, np.sqrt(squares / settings.steps))
    finally:
        env.close()


def lqr_flights(settings: BoundSettings, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The closed-loop flights of the LQR of :data:`WARM_START_WEIGHTS` from the seeds' starts (the
    warm start): states (len(seeds), N, 12) after each step and the ``rotor_speeds`` actions
    (len(seeds), N, 4) of its rotors."""
    import gymnasium as gym

    from quadenv.baselines.lqr import LQRPolicy, LQRWeights

    kwargs = {**settings.env_kwargs, "action_mode": "thrust_torque"}
    env = gym.make_vec(HOVER_ID, num_envs=len(seeds), **kwargs)
    p = settings.params
    try:
        policy = LQRPolicy(env, weights=LQRWeights(**WARM_START_WEIGHTS), substeps=settings.substeps,
                           integrator=settings.integrator)  # fmt: skip
        obs, _ = env.reset(seed=[int(s) for s in seeds])
        states, actions = [], []
        for _ in range(settings.steps):
            action, _ = policy.predict(obs)
            obs, _, _, _, info = env.step(action)
            states.append(info["state"].copy())
            omega = np.asarray(info["rotor_speeds"])
            actions.append(2.0 * (omega - p.omega_min) / (p.omega_max - p.omega_min) - 1.0)
        return np.stack(states, axis=1), np.stack(actions, axis=1)
    finally:
        env.close()


# The cache ----------------------------------------------------------------------------------------
def load_cache(path: str | Path | None = None) -> dict:
    """The cache's contents (``{"format": 1, "suites": {}}`` where there is none)."""
    path = Path(path) if path is not None else CACHE
    if not path.exists():
        return {"format": CACHE_FORMAT, "suites": {}}
    data = json.loads(path.read_text())
    if data.get("format") != CACHE_FORMAT:
        raise ValueError(f"{path}: cache format {data.get('format')!r}, expected {CACHE_FORMAT}")
    return data


# a JSON list of numbers only, as json.dumps(indent=1) writes it: one number per line
_NUMBERS = re.compile(r"\[\s*(?:-?[0-9][0-9.eE+-]*\s*,\s*)*-?[0-9][0-9.eE+-]*\s*\]")


def write_cache(data: dict, path: str | Path | None = None) -> None:
    """Write the cache (via a temporary file): indented, each list of numbers (a state, an
    action) on one line."""
    path = Path(path) if path is not None else CACHE
    path.parent.mkdir(parents=True, exist_ok=True)
    text = _NUMBERS.sub(lambda m: " ".join(m.group(0).split()), json.dumps(data, indent=1))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text + "\n")
    tmp.replace(path)


def _entry_settings(entry: Mapping) -> BoundSettings | None:
    return bound_settings({"env_id": entry["env_id"], "kwargs": entry["kwargs"],
                           "vehicle": entry["vehicle"]})  # fmt: skip


def compute_bound(name: str, suite, seeds: Sequence[int], *, path: str | Path | None = None,
                  ipopt_options: Mapping | None = None, jit: bool | None = None, keep_actions: int = 1,
                  log=print) -> dict | None:  # fmt: skip
    """Solve the episodes of ``seeds`` of a suite and store them in the cache under ``name``
    (episodes already there for the same digest are kept, so a run resumes); the suite's entry,
    or None where the suite has no bound (:func:`bound_settings`). ``keep_actions``: the first
    this many episodes keep their actions, for the replay test."""
    settings = bound_settings(suite)
    if settings is None:
        log(f"bound: {name} has no bound (not a hover suite with deterministic, known dynamics)")
        return None
    casadi = _casadi()
    env_id, kwargs, vehicle = _suite_parts(suite)
    data = load_cache(path)
    digest = settings.digest()
    entry = data["suites"].get(name)
    if entry is None or entry.get("model_digest") != digest:
        entry = {
            "env_id": env_id,
            "kwargs": _plain(kwargs),
            "vehicle": _plain(vehicle),
            "model_digest": digest,
            "settings": settings.as_dict(),
            "solver": {
                "casadi": casadi.__version__,
                "ipopt": {**IPOPT_OPTIONS, **(ipopt_options or {})},
                "tilt_margin": TILT_MARGIN,
                "arena_margin": ARENA_MARGIN,
            },
            "episodes": {},
            "actions": {},
        }
    todo = [int(s) for s in seeds if str(int(s)) not in entry["episodes"]]
    log(f"bound: {name}: {len(seeds) - len(todo)} of {len(seeds)} episodes cached, {len(todo)} to solve")
    if todo:
        begin = time.perf_counter()
        problem = Problem(settings, ipopt_options, jit)
        log(f"bound: {name}: NLP built in {time.perf_counter() - begin:.1f} s")
        starts = start_states(settings, todo)
        warm_states, warm_actions = lqr_flights(settings, todo)
        warm_rms = np.sqrt(np.mean(np.sum((warm_states[:, :, 0:3] - settings.target) ** 2, -1), -1))
    for j, seed in enumerate(todo):
        result = problem.solve(starts[j], warm_states[j], warm_actions[j])
        rms = float(replay(settings, [seed], result["actions"][None])[0])
        entry["episodes"][str(seed)] = {
            "rms": rms,
            "rms_optimiser": result["rms_optimiser"],
            "start_state": starts[j].tolist(),
            "status": result["status"],
            "iterations": result["iterations"],
            "wall_s": round(result["wall_s"], 2),
            "warm_start_rms": float(warm_rms[j]),
        }
        if len(entry["actions"]) < keep_actions:
            entry["actions"][str(seed)] = result["actions"].tolist()
        log(f"bound: {name} seed {seed}: RMS {rms:.6f} m (optimiser {result['rms_optimiser']:.6f},"
            f" warm start {warm_rms[j]:.6f}), {result['status']}, {result['iterations']} iterations,"
            f" {result['wall_s']:.1f} s")  # fmt: skip
        data = load_cache(path)  # another process may have written other suites meanwhile
        data["suites"][name] = entry
        write_cache(data, path)
    if not todo:
        data["suites"][name] = entry
        write_cache(data, path)
    return entry


def optimal_bound(suite, seeds: Sequence[int], path: str | Path | None = None) -> np.ndarray | None:
    """The bound's per-episode RMS error [m] (len(seeds),) of a benchmark suite on ``seeds``, or
    None where the cache does not hold it.

    ``suite``: a ``SuiteConfig`` (:mod:`quadenv.train.benchmark`), a mapping of its ``env_id``,
    ``kwargs`` and ``vehicle``, or the name of a cached suite. The cache answers where an entry
    has the suite's model digest (:meth:`BoundSettings.digest`: vehicle, integration, task,
    episode length, as the current code builds them), holds every seed, and its start states
    are those the env draws for the seeds now. None: a suite without a bound (wind, gusts, motor
    lag, randomised vehicles, another task) or episodes not computed."""
    data = load_cache(path)
    if isinstance(suite, str):
        entry = data["suites"].get(suite)
        if entry is None:
            return None
        settings = _entry_settings(entry)
    else:
        settings = bound_settings(suite)
        if settings is None:
            return None
        digest = settings.digest()
        entry = next((e for e in data["suites"].values() if e.get("model_digest") == digest), None)
    if entry is None or settings is None or entry.get("model_digest") != settings.digest():
        return None
    episodes = entry["episodes"]
    keys = [str(int(s)) for s in seeds]
    if not keys or any(k not in episodes for k in keys):
        return None
    stored = np.array([episodes[k]["start_state"] for k in keys])
    if not np.array_equal(stored, start_states(settings, [int(s) for s in seeds])):
        return None
    return np.array([episodes[k]["rms"] for k in keys])
