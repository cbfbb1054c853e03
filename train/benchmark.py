"""``quadenv benchmark``: policies x suites on the same fixed evaluation seeds.

Each suite's episodes run as one batch through the native vector env, one env per episode, env i
seeded ``seed + i`` (default 100000 + i: apart from the training seeds 0..999 and the training-time
evaluation seeds from 10000). The batch steps until every env's first episode has ended; later
steps (the autoreset episodes) are ignored. Every policy, baseline or agent, is built for the
suite's env (:mod:`quadenv.train.policies`), called once per step for the whole batch with
``episode_start`` set where an env's observation begins an episode, and scored on the true state
from the infos (not the observation, which a suite may make noisy).

How a suite is scored is its task's declared evaluation (``Task.evaluation``,
:class:`quadenv.tasks.base.Evaluation`): its success rule, what the position error is measured to
and its headline metric; the default suites are every registered task's declared ones (the
shipped tasks', and those of a task one's own module registers: ``quadenv benchmark --import``).

Metrics per policy and suite (each over the episodes of the suite, per episode in the JSON):

success rate
    ``holds_goal`` (hover, track): no crash (the episode ran to its time limit) and within
    ``success_radius`` (0.1 m) of the goal at every step of the last ``success_window`` (1 s).
    ``reason`` (checkpoint): the episode ended with the termination reason ``success``.
crash rate
    Episodes terminated other than by success, with ``termination_reason`` counts.
return
    Sum of the env's rewards over the episode, mean +- std.
RMS and final position error [m]
    Distance of the vehicle from the goal: ``course_point`` (hover), the episode's first course
    point, the target; ``reference`` (track), the reference position at the step's time (the
    task's ``goal_positions``: the tracking error); ``current_point`` (checkpoint), the course point
    being flown to (``checkpoint_index`` after each step), so it jumps at every switch and
    measures how far there is still to go. RMS over the steps of the episode (the states after
    each step, crashed episodes up to their crash), final at its last step.
settling time [s] (success ``holds_goal``)
    The time after which the error stays within ``success_radius`` until the episode ends; mean
    over the episodes that end within it without a crash (their count is reported). On track:
    the time the vehicle takes to lock onto the reference.
completion time [s] (success ``reason``)
    Time to success, mean over the successful episodes.
control effort [rad/s]
    Mean over rotors and steps of ``|omega - omega_hover|`` (``info["rotor_speeds"]``;
    ``omega_hover`` of the simulated vehicle, ``env.params.hover_omega``).

A suite's ``vehicle`` gives factors of the nominal parameters for the simulated vehicle (``{m:
1.2}``: 20 % heavier): the env simulates the changed vehicle while the scripted controllers keep
the nominal parameters, as a flight controller that was never told would. Only parameters that
the env's action mapping does not read may change (:data:`VEHICLE_FIELDS`: mass, rotor inertia,
drag), so ``thrust_torque``'s a_0 = 0 still means the nominal hover thrust.

Outputs in ``out``: ``benchmark.md`` (a table per suite, also printed), ``benchmark.json`` (every
metric, the config, the seeds, package versions and machine), ``trajectory_<suite>.png`` (each
policy's flight on the suite's first seed, with the target or the course), ``ratio_<metric>.png``
(each policy over the best baseline of each suite), ``optimality_gap.png`` (the suites with an
optimal-control bound: a policy's mean RMS error over the bound's, minus 1) and the success and
crash rates.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadenv.config import check_count, check_number, from_mapping
from quadenv.train.policies import ALL_AGENTS, BASELINES

HOVER_ID = "quadenv/Hover-v0"
# The parameters a suite's vehicle may change: those the env's action mapping does not read
# (thrust range, mixer and rate loop use k, b, l, the inertia and the rotor-speed limits), so that
# only the physics differs from what the controllers assume.
VEHICLE_FIELDS = ("m", "I_M", "Ax", "Ay", "Az")


@dataclass(frozen=True)
class SuiteConfig:
    """One suite: an env (``env_id`` and ``kwargs``, the env card's arguments) and optionally a
    simulated vehicle that differs from the nominal one (``vehicle``: factors of the nominal
    :class:`~quadenv.QuadParams` fields of :data:`VEHICLE_FIELDS`, e.g. ``{m: 1.2}``; the
    controllers keep the nominal)."""

    env_id: str = HOVER_ID
    kwargs: dict = field(default_factory=dict)
    vehicle: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from quadenv.sim.params import QuadParams

        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"suite env_id must be an env id string, got {self.env_id!r}")
        for name in ("kwargs", "vehicle"):
            value = getattr(self, name)
            if value is None:
                value = {}
            if not isinstance(value, Mapping):
                raise ValueError(f"suite {name} must be a mapping, got {value!r}")
            object.__setattr__(self, name, _copy(value))
        fields = [f.name for f in dataclasses.fields(QuadParams)]
        for key, factor in self.vehicle.items():
            if key not in fields:
                raise ValueError(f"unknown suite vehicle key {key!r}; known: {list(VEHICLE_FIELDS)}")
            if key not in VEHICLE_FIELDS:
                raise ValueError(
                    f"suite vehicle.{key}: the env's own action mapping (mixer, rate loop, thrust"
                    f" range) reads {key}, so it cannot differ from the nominal one here; a factor"
                    f" may change {list(VEHICLE_FIELDS)}"
                )
            check_number(f"suite vehicle.{key}", factor, low=0.0, low_open=True)


def default_suites() -> dict[str, SuiteConfig]:
    """The default suites: every registered task's declared ones (``Evaluation.suites``), the
    shipped tasks' first, each under the env id its task is registered as."""
    from quadenv.envs import registered_tasks

    suites = Suites()
    for env_id, task in registered_tasks().items():
        declared = {} if task.evaluation is None else task.evaluation.suites
        for name, suite in declared.items():
            if name in suites:
                raise ValueError(
                    f"suite {name!r} of {env_id} is also {suites[name].env_id}'s: suite names are"
                    " unique across the registered tasks"
                )
            suites[name] = SuiteConfig(env_id, **_copy(dict(suite)))
    return suites


class Suites(dict):
    """The resolved suites of a config (name -> :class:`SuiteConfig`), merged with the defaults."""


@dataclass(frozen=True)
class BenchmarkConfig:
    """Settings of ``quadenv benchmark`` (configs/benchmark/default.yaml documents each).

    ``suites`` given as a mapping changes the default suites by name: a suite's mapping overrides
    only the keys it names (``kwargs`` and ``vehicle`` merged key by key), a new name adds a suite,
    ``null`` removes one. ``suite_names`` runs a selection (default: all)."""

    policies: tuple[str, ...] = (*BASELINES, ALL_AGENTS)
    suites: dict = field(default_factory=default_suites)
    suite_names: tuple[str, ...] | None = None
    episodes: int = 100
    seed: int = 100000
    out: str = "out/benchmark"
    plots: bool = True
    success_radius: float = 0.1
    success_window: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        policies = (self.policies,) if isinstance(self.policies, str) else self.policies
        if not isinstance(policies, (tuple, list)) or not policies:
            raise ValueError(f"policies must be a non-empty list of names, got {self.policies!r}")
        for name in policies:
            if not isinstance(name, str) or not name:
                raise ValueError(f"policies must be names or paths, got {name!r}")
        set_(self, "policies", tuple(policies))
        set_(self, "suites", _merge_suites(self.suites))
        if self.suite_names is not None:
            names = (self.suite_names,) if isinstance(self.suite_names, str) else self.suite_names
            unknown = [n for n in names if n not in self.suites]
            if unknown:
                raise ValueError(
                    f"unknown suite(s) {unknown} in suite_names; known: {list(self.suites)}"
                )
            set_(self, "suite_names", tuple(names))
        set_(self, "episodes", check_count("episodes", self.episodes))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not isinstance(self.out, (str, Path)):
            raise ValueError(f"out must be a folder path, got {self.out!r}")
        set_(self, "out", str(self.out))
        if not isinstance(self.plots, bool):
            raise ValueError(f"plots must be true or false, got {self.plots!r}")
        check_number("success_radius", self.success_radius, low=0.0, low_open=True)
        check_number("success_window", self.success_window, low=0.0, low_open=True)

    def selected_suites(self) -> dict[str, SuiteConfig]:
        names = self.suite_names if self.suite_names is not None else tuple(self.suites)
        return {name: self.suites[name] for name in names}


def _copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _copy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_copy(v) for v in value]
    return value


def _deep_merge(base: dict, changes: Mapping) -> dict:
    merged = _copy(base)
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = _copy(value)
    return merged


def _merge_suites(given: Any) -> Suites:
    if isinstance(given, Suites):
        return given
    if not isinstance(given, Mapping):
        raise ValueError(f"suites must be a mapping of suite name -> suite, got {given!r}")
    suites = default_suites()
    for name, value in given.items():
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
            raise ValueError(
                f"suite names are letters, digits, _ and - (--set keys split at dots), got {name!r}"
            )
        if value is None:
            suites.pop(name, None)
        elif isinstance(value, SuiteConfig):
            suites[name] = value
        elif isinstance(value, Mapping):
            base = suites.get(name, SuiteConfig())
            base_values = {f.name: getattr(base, f.name) for f in dataclasses.fields(SuiteConfig)}
            suites[name] = from_mapping(SuiteConfig, _deep_merge(base_values, value), f"suites.{name}")
        else:
            raise ValueError(f"suites.{name} must be a mapping (or null to drop it), got {value!r}")
    if not suites:
        raise ValueError("suites is empty: the benchmark needs at least one suite")
    return suites


def load_benchmark_config(
    path: str | Path | None = None, overrides: Sequence[str] = ()
) -> BenchmarkConfig:
    """The config from a YAML file (a path or a shipped name such as ``benchmark/quick``; None:
    the defaults) with ``key=value`` overrides; unknown keys raise ``ValueError`` naming them."""
    from quadenv.train.config import load_config

    return load_config(BenchmarkConfig, path, overrides, where="benchmark config")


# Running -----------------------------------------------------------------------------------------
def suite_env_kwargs(suite: SuiteConfig, policy_env_kwargs: Mapping) -> tuple[dict, Any]:
    """The env keywords of ``suite`` for a policy (its interface on top of the suite's) and the
    vehicle parameters its controller assumes (None: the env's own)."""
    from quadenv.train.policies import nominal_vehicle

    kwargs = {**_copy(suite.kwargs), **_copy(dict(policy_env_kwargs))}
    if not suite.vehicle:
        return kwargs, None
    nominal = nominal_vehicle(kwargs.get("params"))
    changes = {name: getattr(nominal, name) * float(f) for name, f in suite.vehicle.items()}
    kwargs["params"] = nominal.replace(**changes)
    return kwargs, nominal


def suite_evaluation(env):
    """How the benchmark scores the vector env ``env``'s task: its declared
    :class:`~quadenv.tasks.base.Evaluation` (``ValueError`` where it declares none)."""
    evaluation = getattr(env, "evaluation", None)
    if evaluation is None:
        task = type(getattr(env, "task", None)).__name__
        raise ValueError(
            f"the benchmark scores a task by its declared evaluation; {task} declares none"
            " (Task.evaluation, docs/tasks.md)"
        )
    return evaluation


def _first_courses(env) -> tuple[np.ndarray, np.ndarray]:
    """The course of each env's first episode, read from the env just after its reset: the
    points (N, K, 3) and how many of them each env's course has (N,)."""
    return env.courses()


@dataclass
class EpisodeRecord:
    """What one batch run gives per env's first episode (arrays over the N envs)."""

    returns: np.ndarray  # (N,)
    lengths: np.ndarray  # (N,) steps
    reasons: list  # termination reason, or "truncated" (the time limit)
    errors: np.ndarray  # (T + 1, N) distance to the goal [m]; row 0 the start; NaN after the end
    effort: np.ndarray  # (N,) mean |omega - omega_hover| [rad/s]
    positions: np.ndarray  # (T + 1, n_keep, 3) of the first n_keep envs
    goals: np.ndarray  # (N, K, 3) each env's course (its first episode's)
    evaluation: object  # the task's declared Evaluation
    batch_steps: int
    wall_s: float
    counts: np.ndarray | None = None  # (N,) rows of each env's course in goals (None: all K)


def run_batch(env, policy, seed: int, keep: int = 1) -> EpisodeRecord:
    """Run ``policy`` on every env of the vector ``env`` (seeded ``seed + i``) until each env's
    first episode has ended; later steps are ignored."""
    start_time = time.perf_counter()
    n = env.num_envs
    obs, info = env.reset(seed=seed)
    evaluation = suite_evaluation(env)
    goals, counts = _first_courses(env)
    rows = np.arange(n)
    hover_omega = env.params.hover_omega
    limit = getattr(env, "max_episode_steps", None) or 10**6
    if evaluation.error_to == "reference":  # the goal at every step's time, per env (T + 1, N, 3)
        times = np.arange(limit + 1) * env.dt
        same = bool(np.all(goals == goals[0]) and np.all(counts == counts[0]))
        if same:  # one course for every env: its path once
            path = env.task.goal_positions(times, goals[0, : counts[0]])
            reference = np.broadcast_to(path[:, None, :], (limit + 1, n, 3))
        else:
            paths = [env.task.goal_positions(times, g[:c]) for g, c in zip(goals, counts)]
            reference = np.stack(paths, axis=1)

    def error(info, step: int) -> np.ndarray:
        if evaluation.error_to == "current_point":
            index = np.minimum(np.asarray(info[evaluation.current_point]), counts - 1)
            goal = goals[rows, index]
        elif evaluation.error_to == "reference":
            goal = reference[min(step, limit)]
        else:
            goal = goals[:, 0]
        return np.linalg.norm(info["state"][:, 0:3] - goal, axis=1)

    errors = [error(info, 0)]
    positions = [info["state"][:keep, 0:3].copy()]
    returns = np.zeros(n)
    effort = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    reasons: list = ["truncated"] * n
    running = np.ones(n, dtype=bool)  # the first episode goes on
    episode_start = np.ones(n, dtype=bool)
    autoreset = np.zeros(n, dtype=bool)  # the next step starts a new episode (NEXT_STEP mode)
    state = None
    steps = 0
    while running.any() and steps < limit + 1:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        # the observation this step returned starts an episode where the step was an autoreset
        episode_start, autoreset = autoreset, terminated | truncated
        returns += np.where(running, reward, 0.0)
        omega = np.asarray(info["rotor_speeds"])
        effort += np.where(running, np.abs(omega - hover_omega).mean(axis=1), 0.0)
        lengths += running
        errors.append(np.where(running, error(info, steps), np.nan))
        positions.append(np.where(running[:keep, None], info["state"][:keep, 0:3], np.nan))
        ended = running & (terminated | truncated)
        if ended.any():
            if "termination_reason" in info:
                for i in np.flatnonzero(ended & terminated):
                    reasons[i] = info["termination_reason"][i]
            running &= ~ended
    return EpisodeRecord(
        returns=returns,
        lengths=lengths,
        reasons=reasons,
        errors=np.array(errors),
        effort=effort / np.maximum(lengths, 1),
        positions=np.array(positions),
        goals=goals,
        evaluation=evaluation,
        batch_steps=steps,
        wall_s=time.perf_counter() - start_time,
        counts=counts,
    )


def warm_up(env_id: str, num_envs: int) -> float:
    """Step a vector env of ``num_envs`` once with float64 and once with float32 actions, so that
    numba compiles (or loads) the kernel variants before any policy is timed; the seconds taken."""
    import gymnasium as gym

    import quadenv  # noqa: F401  (registers the envs)

    start = time.perf_counter()
    env = gym.make_vec(env_id, num_envs=num_envs)
    try:
        env.reset(seed=0)
        for dtype in (np.float64, np.float32):
            env.step(np.zeros((num_envs, 4), dtype=dtype))
    finally:
        env.close()
    return time.perf_counter() - start


def _mean(values) -> float | None:
    values = np.asarray(values, dtype=np.float64)
    return float(values.mean()) if values.size else None


def _std(values) -> float | None:
    values = np.asarray(values, dtype=np.float64)
    return float(values.std()) if values.size else None


def episode_metrics(
    record: EpisodeRecord, *, dt: float, time_limit: int | None, radius: float, window: float
) -> dict:
    """The metrics of a batch run (module docstring), with per-episode values, by the success
    rule of the task's evaluation (``record.evaluation``)."""
    n = record.returns.shape[0]
    lengths = record.lengths
    steps = np.arange(record.errors.shape[0])[:, None]  # (T + 1, 1)
    in_episode = (steps >= 1) & (steps <= lengths[None, :])
    errors = np.where(np.isnan(record.errors), 0.0, record.errors)
    rms = np.sqrt((errors**2 * in_episode).sum(axis=0) / np.maximum(lengths, 1))
    final = record.errors[lengths, np.arange(n)]
    reasons = record.reasons
    crashed = np.array([r not in ("success", "truncated") for r in reasons])
    crash_reasons: dict[str, int] = {}
    for r, c in zip(reasons, crashed):
        if c:
            crash_reasons[r] = crash_reasons.get(r, 0) + 1
    if record.evaluation.success == "reason":
        success = np.array([r == "success" for r in reasons])
        times = np.where(success, lengths * dt, np.nan)
        time_name = "completion_time"
    else:
        window_steps = max(1, round(window / dt))
        last = (steps > lengths[None, :] - window_steps) & in_episode
        within = np.where(last, errors <= radius, True).all(axis=0)
        full = ~crashed & (lengths >= (time_limit or 0))
        success = full & within
        # settled: after the last step outside the radius (row 0 the start) it stays within
        outside = (errors > radius) & (steps <= lengths[None, :])
        last_out = np.where(outside.any(axis=0), (outside * steps).max(axis=0), -1)
        settled = ~crashed & (last_out < lengths)
        times = np.where(settled, (last_out + 1) * dt, np.nan)
        time_name = "settling_time"
    timed = times[~np.isnan(times)]
    return {
        "episodes": n,
        "success_rate": float(success.mean()),
        "crash_rate": float(crashed.mean()),
        "crash_reasons": dict(sorted(crash_reasons.items())),
        "return_mean": _mean(record.returns),
        "return_std": _std(record.returns),
        "rms_error_mean": _mean(rms),
        "rms_error_std": _std(rms),
        "final_error_mean": _mean(final),
        "final_error_std": _std(final),
        f"{time_name}_mean": _mean(timed),
        f"{time_name}_std": _std(timed),
        f"{time_name}_count": int(timed.size),
        "effort_mean": _mean(record.effort),
        "effort_std": _std(record.effort),
        "episode_steps_mean": _mean(lengths),
        "env_steps": int(record.batch_steps * n),
        "batch_steps": int(record.batch_steps),
        "wall_s": record.wall_s,
        "per_episode": {
            "seed_offset": list(range(n)),
            "return": record.returns.tolist(),
            "rms_error": rms.tolist(),
            "final_error": final.tolist(),
            "length": lengths.tolist(),
            "success": success.tolist(),
            "termination_reason": list(reasons),
            time_name: [None if np.isnan(t) else float(t) for t in times],
            "effort": record.effort.tolist(),
        },
    }


def headline_score(metrics: dict, headline) -> tuple[float, float]:
    """How a policy ranks on a suite, lower first, by the task's headline metric (``headline``:
    its :class:`~quadenv.tasks.base.Evaluation` or its ``headline``): ``completion_time``, the
    share of episodes that fail, then the mean completion time; ``rms_error``, the crash rate,
    then the mean RMS error (what training keeps its best model by, and the summary's bold)."""
    headline = getattr(headline, "headline", headline)
    if headline == "completion_time":
        time = metrics["completion_time_mean"]
        # no episode completed: the failure rate (1) ranks it, and there is no time to compare
        # (a finite score: it goes into JSON files, which hold no infinity)
        return (1.0 - metrics["success_rate"], 0.0 if time is None else time)
    return (metrics["crash_rate"], metrics["rms_error_mean"])


def suite_bound(suite: SuiteConfig, seeds: Sequence[int]) -> np.ndarray | None:
    """The optimal-control bound's per-episode RMS error on ``seeds`` of a hover suite whose
    dynamics are known and deterministic (:func:`quadenv.baselines.optimal.optimal_bound`, from
    its committed cache), or None: another task, wind, gusts, a randomised vehicle, or episodes
    the cache lacks. A policy's optimality gap on the suite is its mean RMS error over the
    bound's, minus 1."""
    from quadenv.baselines.optimal import optimal_bound

    return optimal_bound(suite, list(seeds))


def run_suite(
    name: str, suite: SuiteConfig, sources, config: BenchmarkConfig, log=print
) -> tuple[dict, dict, dict]:
    """One suite for every policy that applies to it: (results, flights of the first episode,
    how the suite is scored: its task's name, headline metric, time metric and reference
    policy, from the task's declared evaluation)."""
    import gymnasium as gym

    import quadenv  # noqa: F401  (registers the envs)
    from quadenv.envs import task_class

    results: dict[str, dict] = {}
    flights: dict[str, dict] = {}
    task = task_class(suite.env_id)
    if task is None:
        raise ValueError(f"suite {name}: {suite.env_id} is not a quadenv env")
    evaluation = task.evaluation
    if evaluation is None:
        raise ValueError(
            f"suite {name}: {task.__name__} declares no evaluation (Task.evaluation, docs/tasks.md)"
        )
    scoring = {
        "task": task.__name__,
        "headline": evaluation.headline,
        "time_metric": evaluation.time_metric,
        "reference_policy": evaluation.reference_policy,
    }
    for source in sources:
        if not source.applies_to(suite.env_id):
            results[source.name] = {"skipped": source.why_not(suite.env_id)}
            continue
        if not source.flies_vehicle(suite.kwargs.get("params")):
            results[source.name] = {"skipped": source.vehicle_why_not(suite.kwargs.get("params"))}
            continue
        kwargs, controller_params = suite_env_kwargs(suite, source.env_kwargs)
        env = gym.make_vec(suite.env_id, num_envs=config.episodes, **kwargs)
        try:
            policy = source.build(env, controller_params, config.seed)
            record = run_batch(env, policy, config.seed)
            metrics = episode_metrics(
                record,
                dt=env.dt,
                time_limit=getattr(env, "max_episode_steps", None),
                radius=config.success_radius,
                window=config.success_window,
            )
        finally:
            env.close()
        if source.name == "reference":
            metrics["resolved"] = evaluation.reference_policy
        results[source.name] = metrics
        length = int(record.lengths[0])
        first = record.goals[0, : record.counts[0]]
        flights[source.name] = {"positions": record.positions[: length + 1, 0], "goals": first}
        if evaluation.error_to == "reference":  # the reference the first episode flew after
            times = np.arange(length + 1) * env.dt
            flights[source.name]["reference"] = env.task.goal_positions(times, first)
        log(
            f"  {source.name}: {metrics['env_steps']} env steps in {metrics['wall_s']:.2f} s,"
            f" success {100 * metrics['success_rate']:.0f} %, crash {100 * metrics['crash_rate']:.0f} %"
        )
    return results, flights, scoring


# Reports -----------------------------------------------------------------------------------------
def _fmt(value, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _pm(metrics: dict, name: str, digits: int) -> str:
    mean, std = metrics.get(f"{name}_mean"), metrics.get(f"{name}_std")
    return "-" if mean is None else f"{mean:.{digits}f} ± {std:.{digits}f}"


def suite_table(name: str, suite_result: dict) -> str:
    """The Markdown table of one suite."""
    time_key = suite_result["time_metric"]
    seeds = suite_result["seeds"]
    time_head = "completion [s]" if time_key == "completion_time" else "settling [s]"
    head = (
        "| policy | success | crash (reasons) | return | RMS error [m] | gap to bound |"
        f" final error [m] | {time_head} | effort [rad/s] | env steps | wall [s] |"
    )
    lines = [
        f"### {name}: {suite_result['env_id']} {json.dumps(suite_result['kwargs'])}"
        + (f", vehicle {json.dumps(suite_result['vehicle'])}" if suite_result["vehicle"] else ""),
        "",
        f"{suite_result['episodes']} episodes, seeds {seeds[0]}-{seeds[-1]}",
        "",
        head,
        "|" + "---|" * (head.count("|") - 1),
    ]
    for policy, m in suite_result["policies"].items():
        if "skipped" in m:
            lines.append(f"| {policy} | skipped: {m['skipped']} |" + " - |" * 9)
            continue
        if "resolved" in m:
            policy = f"{policy} ({m['resolved']})"
        reasons = ", ".join(f"{r} {c}" for r, c in m["crash_reasons"].items())
        crash = f"{100 * m['crash_rate']:.0f} %" + (f" ({reasons})" if reasons else "")
        timed = m[f"{time_key}_mean"]
        time_cell = "-" if timed is None else f"{timed:.2f} (n={m[f'{time_key}_count']})"
        gap = m.get("optimality_gap")
        lines.append(
            f"| {policy} | {100 * m['success_rate']:.0f} % | {crash} | {_pm(m, 'return', 1)} |"
            f" {_pm(m, 'rms_error', 3)} | {'-' if gap is None else f'{100 * gap:.1f} %'} |"
            f" {_pm(m, 'final_error', 3)} | {time_cell} |"
            f" {_fmt(m['effort_mean'], 1)} | {m['env_steps']} | {m['wall_s']:.2f} |"
        )
    bound = suite_result.get("bound")
    if bound is not None:
        lines += ["", f"Optimal-control bound: {bound['rms_error_mean']:.3f} m RMS error on the same"
                  f" episodes ({bound['source']}); gap = RMS error / bound - 1."]  # fmt: skip
    lines += ["", f"{suite_result['env_steps']} env steps in {suite_result['wall_s']:.1f} s", ""]
    return "\n".join(lines)


def describe_suite(suite_result: dict) -> str:
    """A suite in words, from its env id, keywords and vehicle: "hover", "hover, wind (1, 0.5, 0)
    m/s, gusts 0.5 m/s, noise 0.005", "checkpoint, layout random", "hover, vehicle m x1.2"."""
    task = suite_result["env_id"].split("/")[-1].split("-")[0].lower()
    parts = [task]
    kwargs = dict(suite_result.get("kwargs") or {})
    disturbances = dict(kwargs.pop("disturbances", None) or {})
    for key, value in kwargs.items():
        parts.append(f"{key} {_words(value)}")
    wind = disturbances.pop("wind_velocity", None)
    if wind is not None and any(v != 0 for v in wind):
        parts.append(f"wind {_words(wind)} m/s")
    gust = disturbances.pop("gust_std", 0.0)
    timescale = disturbances.pop("gust_timescale", None)
    if gust:
        parts.append(f"gusts {_words(gust)} m/s" + (f" over {_words(timescale)} s" if timescale else ""))
    noise = disturbances.pop("observation_noise_std", 0.0)
    if noise:
        parts.append(f"noise {_words(noise)}")
    for key, value in disturbances.items():
        parts.append(f"{key} {_words(value)}")
    for key, factor in (suite_result.get("vehicle") or {}).items():
        parts.append(f"vehicle {key} x{_words(factor)}")
    return ", ".join(parts)


def _words(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_words(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# The policies the summary leaves to the full tables: they set no standard to beat.
SUMMARY_OMITS = ("random", "pd_stabiliser")


def summary_table(results: dict, omit: Sequence[str] = SUMMARY_OMITS) -> str:
    """One Markdown table of every suite and policy (but ``omit``): success, crashes, RMS error,
    its optimality gap where the suite has a bound, final error, settling or completion time and
    effort; the best policy of each suite in bold (:func:`headline_score`). The README's table."""
    head = (
        "| suite | policy | success | crashes | RMS error [m] | gap to bound | final error [mm] |"
        " settling / completion [s] | effort [rad/s] |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for suite in results["suites"].values():
        completion = suite["headline"] == "completion_time"  # else ranked by the RMS error
        time_key = suite["time_metric"]
        ran = {p: m for p, m in suite["policies"].items() if "skipped" not in m and p not in omit}
        if not ran:
            continue
        best = _best_policy(ran, suite["headline"])
        bound = (suite.get("bound") or {}).get("rms_error_mean")
        label = describe_suite(suite)
        for policy, m in ran.items():
            bold = (lambda text: f"**{text}**") if policy == best else (lambda text: text)
            timed = m[f"{time_key}_mean"]
            time_cell = "-" if timed is None else f"{timed:.2f}"
            settling = time_key == "settling_time"
            if timed is not None and settling and m[f"{time_key}_count"] < m["episodes"]:
                time_cell += f" ({m[f'{time_key}_count']} settle)"
            gap = m.get("optimality_gap")
            lines.append(
                f"| {label} | {bold(policy)} | {100 * m['success_rate']:.0f} % |"
                f" {100 * m['crash_rate']:.0f} % |"
                f" {_fmt(m['rms_error_mean']) if completion else bold(_fmt(m['rms_error_mean']))} |"
                f" {'-' if gap is None else f'{100 * gap:.0f} %'} |"
                f" {_fmt(None if m['final_error_mean'] is None else 1000 * m['final_error_mean'], 1)} |"
                f" {bold(time_cell) if completion else time_cell} | {_fmt(m['effort_mean'], 1)} |"
            )
            label = ""
        if bound is not None:
            lines.append(f"| | *optimal-control bound* | | | {bound:.3f} | 0 % | | | |")
    return "\n".join(lines) + "\n"


def _best_policy(ran: dict, headline: str) -> str:
    """The suite's best policy by :func:`headline_score`."""
    return min(ran, key=lambda p: headline_score(ran[p], headline))


def _plain(value: Any) -> Any:
    """JSON-ready data: numpy scalars as numbers, NaN as null."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


# (metric, label): each policy's value over the suite's best baseline's, per suite
RATIO_METRICS = (
    ("rms_error_mean", "RMS position error"),
    ("time_mean", "settling (holds the goal) / completion (ends in success) time"),
    ("effort_mean", "control effort |omega - omega_hover|"),
)
RATIO_LIMITS = (0.5, 2.0)  # the ratio plots' axis: a policy outside it is drawn at the edge, labelled


def _metric(m: dict, key: str, time_metric: str) -> float | None:
    """A policy's ``key`` on a suite, ``time_mean`` read as the suite's time metric (settling or
    completion time: its task's declared evaluation)."""
    if key.startswith("time"):
        key = key.replace("time", time_metric)
    return m.get(key)


def write_plots(results: dict, flights: dict, out: Path) -> list[Path]:
    """PNG files in ``out``: a 3-D trajectory per suite; each policy's RMS error, settling or
    completion time and effort over the best baseline's of each suite (``ratio_*.png``, a log
    axis around 1, so that 0.25 against 0.27 m shows); the optimality gap on the suites with a
    bound (``optimality_gap.png``); success and crash rates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    suites = results["suites"]
    policies = list(dict.fromkeys(p for s in suites.values() for p in s["policies"]))
    colors = {p: plt.cm.tab10(i % 10) for i, p in enumerate(policies)}
    for suite_name, suite_flights in flights.items():
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        goals = reference = None
        for policy, flight in suite_flights.items():
            xyz = flight["positions"]
            goals, reference = flight["goals"], flight.get("reference")
            ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=colors[policy], label=policy, lw=1.2)
            ax.scatter(*xyz[0], color=colors[policy], marker="o", s=15)
            ax.scatter(*xyz[-1], color=colors[policy], marker="x", s=25)
        if reference is not None:  # track: the reference path and its waypoints
            ax.plot(reference[:, 0], reference[:, 1], reference[:, 2], "k--", lw=0.8,
                    label="reference")  # fmt: skip
            ax.scatter(goals[:, 0], goals[:, 1], goals[:, 2], color="k", marker="*", s=40,
                       label="waypoints")  # fmt: skip
        elif goals is not None:
            if len(goals) > 1:
                ax.plot(goals[:, 0], goals[:, 1], goals[:, 2], "k--", lw=0.8, label="course")
                for j, g in enumerate(goals):
                    ax.text(*g, f" {j + 1}", fontsize=8)
            ax.scatter(goals[:, 0], goals[:, 1], goals[:, 2], color="k", marker="*", s=80,
                       label="target" if len(goals) == 1 else "checkpoints")  # fmt: skip
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        seed = suites[suite_name]["seeds"][0]
        ax.set_title(f"{suite_name}: first episode (seed {seed}); o start, x end", fontsize=10)
        ax.legend(fontsize=8, loc="upper left")
        path = out / f"trajectory_{suite_name}.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    names = list(suites)
    kinds = {p: results["policies"].get(p, {}).get("kind") for p in policies}
    ranked = [p for p in policies if p not in SUMMARY_OMITS]  # random and the PD set no standard
    for key, label in RATIO_METRICS:
        ratios = {}
        for suite_name in names:
            suite = suites[suite_name]
            ran = {p: m for p, m in suite["policies"].items() if "skipped" not in m}
            time_metric = suite["time_metric"]
            base = [_metric(m, key, time_metric) for p, m in ran.items() if kinds.get(p) == "baseline"
                    and p not in SUMMARY_OMITS and m["crash_rate"] == 0.0]  # fmt: skip
            base = [v for v in base if v]
            if not base:
                continue
            for p, m in ran.items():
                value = _metric(m, key, suite["time_metric"])
                if value is not None and p in ranked:
                    ratios[(suite_name, p)] = value / min(base)
        path = out / f"ratio_{key.removesuffix('_mean')}.png"
        _grouped_bars(plt, names, ranked, colors, ratios, path, log_scale=True,
                      ylabel=f"{label} / best baseline's (no crash)",
                      title=f"{label}, relative to the best baseline of each suite")  # fmt: skip
        paths.append(path)
    gaps = {(n, p): m["optimality_gap"] for n in names for p, m in suites[n]["policies"].items()
            if "optimality_gap" in m and p in ranked}  # fmt: skip
    if gaps:
        bounded = [n for n in names if any(k[0] == n for k in gaps)]
        path = out / "optimality_gap.png"
        _grouped_bars(plt, bounded, ranked, colors, {k: 100 * v for k, v in gaps.items()}, path,
                      ylabel="RMS error / optimal-control bound - 1 [%]",
                      title="Optimality gap on the suites with a bound")  # fmt: skip
        paths.append(path)
    rates = {(n, p): (m["success_rate"], m["crash_rate"]) for n in names
             for p, m in suites[n]["policies"].items() if "skipped" not in m}  # fmt: skip
    for index, name in enumerate(("success_rate", "crash_rate")):
        path = out / f"{name}.png"
        label = name.replace("_", " ")
        _grouped_bars(plt, names, policies, colors, {k: v[index] for k, v in rates.items()}, path,
                      ylabel=label, title=label, limits=(0.0, 1.0))  # fmt: skip
        paths.append(path)
    return paths


def _grouped_bars(plt, names, policies, colors, values: dict, path: Path, *, ylabel: str, title: str,
                  log_scale: bool = False, limits: tuple | None = None) -> None:  # fmt: skip
    """Bars of ``values[(suite, policy)]`` grouped by suite. ``log_scale``: a ratio axis from
    RATIO_LIMITS, 1 marked, bars beyond it ending at its edge with their value written on them,
    so that no outlier sets the scale; else from 0 to ``limits`` or the largest value."""
    width = 0.8 / max(len(policies), 1)
    fig, ax = plt.subplots(figsize=(max(6, 1.4 * len(names)), 4))
    finite = [abs(v) for v in values.values() if v is not None and np.isfinite(v)]
    if log_scale:
        low, high = RATIO_LIMITS
    elif limits is not None:
        low, high = limits
    else:
        high = max(finite, default=1.0) or 1.0
        low = min(0.0, min((v for v in values.values() if v is not None), default=0.0))
    base = 1.0 if log_scale else 0.0
    for j, policy in enumerate(policies):
        xs, heights, labels = [], [], []
        for i, suite_name in enumerate(names):
            value = values.get((suite_name, policy))
            if value is None or not np.isfinite(value):
                continue
            shown = min(max(value, low), high)
            xs.append(i + (j - (len(policies) - 1) / 2) * width)
            heights.append(shown)
            labels.append(f"{value:.3g}" if shown != value else None)
        if xs:
            ax.bar(xs, [h - base for h in heights], width, bottom=base, color=colors[policy],
                   label=policy)  # fmt: skip
            for x, h, text in zip(xs, heights, labels):
                if text is not None:
                    ax.text(x, h, text, ha="center", va="top" if h >= base else "bottom",
                            fontsize=6, rotation=90)  # fmt: skip
    if log_scale:
        ax.set_yscale("log", base=2)
        ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(low, high * (1.08 if not log_scale else 1.0))
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncols=min(len(policies), 4))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run_benchmark(config: BenchmarkConfig, policies: Sequence | None = None, log=print) -> dict:
    """Run the benchmark of ``config`` and write its outputs to ``config.out``; the results.

    ``policies`` (names, loaded agents or :class:`~quadenv.train.policies.PolicySource`\\ s)
    replaces ``config.policies``."""
    from quadenv.train.config import to_dict
    from quadenv.train.policies import one_torch_thread, resolve_all, shipped_agent_names

    start = time.perf_counter()
    names = config.policies if policies is None else policies
    if ALL_AGENTS in names and not shipped_agent_names():
        log(f"benchmark: no shipped agents in this installation ('{ALL_AGENTS}' stands for none)")
    sources = resolve_all(names)
    if not sources:
        raise ValueError("no policies to benchmark")
    for source in sources:
        if source.ignored_env_kwargs:
            log(
                f"benchmark: {source.name} is evaluated with its interface {source.env_kwargs};"
                f" its other training keywords {sorted(source.ignored_env_kwargs)} are the suites'"
            )
    suites = config.selected_suites()
    seeds = [config.seed + i for i in range(config.episodes)]
    from quadenv.train.machine import MachineLoad, environment_info, package_versions

    load = MachineLoad()
    environment = environment_info()
    environment["versions"].update(package_versions(("matplotlib",)))
    machine = environment["machine"]
    results: dict = {
        "config": to_dict(config),
        "policies": {
            s.name: {
                "kind": s.kind,
                "tasks": list(s.tasks),
                "env_kwargs": s.env_kwargs,
                "ignored_env_kwargs": s.ignored_env_kwargs,
            }
            for s in sources
        },
        "seeds": seeds,
        **environment,
        "suites": {},
    }
    flights: dict = {}
    tables = []
    results["warmup_s"] = warm_up(next(iter(suites.values())).env_id, config.episodes)
    log(f"benchmark: env kernel ready in {results['warmup_s']:.1f} s (compiled, or loaded from cache)")
    for k, (name, suite) in enumerate(suites.items(), 1):
        log(f"[{k}/{len(suites)}] {name}: {suite.env_id}, {config.episodes} episodes")
        suite_start = time.perf_counter()
        with one_torch_thread():
            policy_results, flights[name], scoring = run_suite(name, suite, sources, config, log=log)
        ran = [m for m in policy_results.values() if "skipped" not in m]
        results["suites"][name] = {
            "env_id": suite.env_id,
            **scoring,
            "kwargs": suite.kwargs,
            "vehicle": suite.vehicle,
            "episodes": config.episodes,
            "seeds": seeds,
            "env_steps": sum(m["env_steps"] for m in ran),
            "wall_s": time.perf_counter() - suite_start,
            "policies": policy_results,
        }
        bound = suite_bound(suite, seeds)
        if bound is not None:
            results["suites"][name]["bound"] = {
                "rms_error_mean": float(bound.mean()),
                "per_episode": bound.tolist(),
                "source": "baselines/data/optimal_bound.json (python -m quadenv.train.bound)",
            }
            for metrics in ran:
                metrics["optimality_gap"] = metrics["rms_error_mean"] / float(bound.mean()) - 1.0
        table = suite_table(name, results["suites"][name])
        log(table)
        tables.append(table)
    results["wall_s"] = time.perf_counter() - start
    results["load"] = load.report()
    results["env_steps"] = sum(s["env_steps"] for s in results["suites"].values())
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    header = (
        f"# quadenv benchmark\n\n{len(sources)} policies x {len(suites)} suites,"
        f" {config.episodes} episodes per suite on seeds {seeds[0]}-{seeds[-1]};"
        f" {results['env_steps']} env steps in {results['wall_s']:.1f} s (the env kernel ready in"
        f" {results['warmup_s']:.1f} s of it) on {machine['cpu']} ({machine['cores']} cores).\n\n"
    )
    (out / "benchmark.md").write_text(header + "\n".join(tables))
    if config.plots:
        results["plots"] = [p.name for p in write_plots(results, flights, out)]
    (out / "benchmark.json").write_text(json.dumps(_plain(results), indent=1) + "\n")
    log(f"benchmark: {results['env_steps']} env steps in {results['wall_s']:.1f} s; wrote {out}/")
    return results
