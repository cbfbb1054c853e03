"""Hyperparameter, reward and seed sweeps on Ray Tune: ``quadenv sweep``.

A :class:`SweepConfig` (YAML in ``configs/sweep/``, ``--set`` overrides) names a base training
config, fixed overrides for every trial, and a search space over dotted training-config keys::

    space:
      hyperparams.learning_rate: {loguniform: [1.0e-4, 1.0e-3], template: "lin_{}"}
      hyperparams.n_epochs: {choice: [3, 5, 10]}
      env_kwargs.reward.alive: {uniform: [0.2, 1.0]}
      seed: {grid: [0, 1, 2, 3, 4]}

Distributions: ``uniform: [a, b]``, ``loguniform: [a, b]``, ``choice: [...]``, ``randint: [a,
b]`` (a to b, both included) and ``grid: [...]`` (every value, ``num_samples`` times each);
``template`` formats the drawn value (``lin_{}``: a linear decay from it). Each trial is a normal
``quadenv train`` run (:func:`quadenv.train.training.train`), its run folder
``out/name/trials/<trial id>``, that reports every evaluation to Tune (``timesteps`` and the
metrics of ``evaluations.json``), so ASHA stops the trials that trail. The sweep folder
``out/name`` holds:

``tune/``
    Ray Tune's experiment state (what ``--resume`` continues);
``trials/``
    one run folder per trial;
``results.md``, ``results.json``
    the trials ranked by their final metric, with their settings and metrics, and, where the
    space has a ``seed`` grid, the mean and 95 % interval (Student t) over seeds of each setting;
``best_config.yaml``
    the best trial's training config (``quadenv train --config best_config.yaml``);
``metric_curves.png``, ``metric_vs_parameters.png``
    each trial's metric against env steps; each searched setting against the final metric.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadenv.config import check_count
from quadenv.train.config import check_mapping, load_config, resolve_config_path, to_dict

EXTRA_MESSAGE = (
    "quadenv sweep needs Ray Tune and Optuna: pip install 'quadenv[sweep]'"
    " (the sweep extra: ray[tune] and optuna)"
)
METRICS = {"rms_position_error_m": "min", "success_rate": "max", "mean_return": "max"}
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "randint", "grid")
SEARCHERS = ("optuna", "random")
SCHEDULERS = ("asha", "fifo")


class MissingExtra(RuntimeError):
    """Ray Tune or Optuna is not installed."""


def require_sweep_extra() -> None:
    """Raise :class:`MissingExtra` (naming the extra) unless ray[tune] and optuna import."""
    try:
        import optuna  # noqa: F401
        import ray.tune  # noqa: F401
    except ImportError as error:
        raise MissingExtra(f"{EXTRA_MESSAGE}; missing: {error.name or error}") from None


@dataclass(frozen=True)
class SweepConfig:
    """What ``quadenv sweep`` runs (module docstring; ``configs/sweep/*.yaml`` for examples).

    base: a training config (a path or a shipped name such as ``train/ppo-hover``); overrides:
    ``--set``-style ``key=value`` strings applied to it for every trial (budgets, say); space:
    dotted training-config keys to distributions. metric: ``rms_position_error_m``,
    ``success_rate`` or ``mean_return`` of the evaluations; mode: ``min`` or ``max`` (default: the
    metric's). num_samples: trials drawn (with a grid: repeats of the grid). searcher: ``optuna``
    (TPE) or ``random``; scheduler: ``asha`` (stops trailing trials at evaluations) or ``fifo``;
    grace_period: env steps every trial trains before ASHA may stop it (default: a quarter of the
    budget); reduction_factor: ASHA's. max_concurrent_trials, resources_per_trial: trials at once
    and what each holds (Ray resources: ``cpu``, ``gpu``). out, name: the sweep folder
    ``out/name`` (default name: ``sweep-<base's file name>``).
    """

    base: str = "train/ppo-hover"
    overrides: tuple = ()
    space: dict = field(default_factory=dict)
    metric: str = "rms_position_error_m"
    mode: str | None = None
    num_samples: int = 8
    searcher: str = "optuna"
    scheduler: str = "asha"
    grace_period: int | None = None
    reduction_factor: int = 2
    max_concurrent_trials: int = 2
    resources_per_trial: dict = field(default_factory=lambda: {"cpu": 1})
    out: str = "runs/sweeps"
    name: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.base, str) or not self.base:
            raise ValueError(f"sweep base must be a training config (path or name), got {self.base!r}")
        overrides = (self.overrides,) if isinstance(self.overrides, str) else self.overrides
        if not isinstance(overrides, (list, tuple)) or not all(isinstance(o, str) for o in overrides):
            raise ValueError(f"sweep overrides must be a list of key=value strings, got {overrides!r}")
        set_(self, "overrides", tuple(overrides))
        space = flatten_space(check_mapping("sweep space", self.space))
        for key, spec in space.items():
            check_distribution(key, spec)
        set_(self, "space", space)
        if self.metric not in METRICS:
            raise ValueError(f"sweep metric must be one of {sorted(METRICS)}, got {self.metric!r}")
        if self.mode is None:
            set_(self, "mode", METRICS[self.metric])
        elif self.mode not in ("min", "max"):
            raise ValueError(f"sweep mode must be min or max, got {self.mode!r}")
        set_(self, "num_samples", check_count("sweep num_samples", self.num_samples))
        if self.searcher not in SEARCHERS:
            raise ValueError(f"sweep searcher must be one of {SEARCHERS}, got {self.searcher!r}")
        if self.scheduler not in SCHEDULERS:
            raise ValueError(f"sweep scheduler must be one of {SCHEDULERS}, got {self.scheduler!r}")
        if self.searcher == "optuna" and any("grid" in spec for spec in space.values()):
            grids = sorted(k for k, spec in space.items() if "grid" in spec)
            raise ValueError(
                f"sweep space: grid ({grids}) needs searcher: random (Optuna draws, it does not"
                " enumerate a grid)"
            )
        if self.grace_period is not None:
            set_(self, "grace_period", check_count("sweep grace_period", self.grace_period))
        set_(self, "reduction_factor", check_count("sweep reduction_factor", self.reduction_factor))
        if self.reduction_factor < 2:
            raise ValueError(f"sweep reduction_factor must be >= 2, got {self.reduction_factor}")
        set_(self, "max_concurrent_trials",
             check_count("sweep max_concurrent_trials", self.max_concurrent_trials))  # fmt: skip
        resources = check_mapping("sweep resources_per_trial", self.resources_per_trial)
        for key, value in resources.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise ValueError(f"sweep resources_per_trial.{key} must be a number >= 0, got {value!r}")
        set_(self, "resources_per_trial", resources)
        if self.name is not None and (
            not isinstance(self.name, str) or "/" in self.name or not self.name
        ):
            raise ValueError(f"sweep name must be a folder name, got {self.name!r}")

    @property
    def sweep_name(self) -> str:
        return self.name or f"sweep-{Path(self.base).stem}"

    @property
    def folder(self) -> Path:
        return (Path(self.out) / self.sweep_name).resolve()


def flatten_space(space: dict, prefix: str = "") -> dict:
    """Nested keys as dotted ones: ``--set space.hyperparams.n_epochs={choice: [5, 10]}`` arrives
    as ``{hyperparams: {n_epochs: {...}}}``. A mapping is nested keys where none of its keys is a
    distribution and each value is a mapping."""
    flat = {}
    for key, value in space.items():
        nested = (isinstance(value, dict) and value and all(isinstance(v, dict) for v in value.values())
                  and not set(value) & {*DISTRIBUTIONS, "template"})  # fmt: skip
        if nested:
            flat.update(flatten_space(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def check_distribution(key: str, spec: Any) -> None:
    """A search-space entry: ``{<distribution>: <arguments>}`` with an optional ``template``."""
    where = f"sweep space.{key}"
    if not isinstance(spec, dict):
        raise ValueError(f"{where} must be a mapping such as {{uniform: [0.1, 1.0]}}, got {spec!r}")
    kinds = [k for k in spec if k != "template"]
    unknown = sorted(k for k in kinds if k not in DISTRIBUTIONS)
    if unknown or len(kinds) != 1:
        raise ValueError(f"{where} must name one distribution of {DISTRIBUTIONS}, got {sorted(spec)}")
    if "template" in spec and (not isinstance(spec["template"], str) or "{}" not in spec["template"]):
        raise ValueError(f"{where}.template must be a string with {{}}, got {spec['template']!r}")
    kind = kinds[0]
    args = spec[kind]
    if not isinstance(args, (list, tuple)) or not args:
        raise ValueError(f"{where}.{kind} must be a non-empty list, got {args!r}")
    if kind in ("uniform", "loguniform", "randint"):
        numbers = all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)
        if len(args) != 2 or not numbers or not args[0] < args[1]:
            raise ValueError(f"{where}.{kind} must be [low, high] with low < high, got {list(args)!r}")
        if kind == "loguniform" and args[0] <= 0:
            raise ValueError(f"{where}.loguniform must be positive, got {list(args)!r}")
        if kind == "randint" and not all(isinstance(a, int) for a in args):
            raise ValueError(f"{where}.randint must be integers, got {list(args)!r}")


def load_sweep_config(path=None, overrides=()) -> SweepConfig:
    """A :class:`SweepConfig` from YAML and ``--set`` overrides (strict: unknown keys raise)."""
    return load_config(SweepConfig, path, overrides, "sweep config")


def _plain(value: Any) -> Any:
    """Tune's and Optuna's draws (numpy scalars, tuples) as plain YAML data."""
    return to_dict(value)


def trial_overrides(config: SweepConfig, params: dict) -> list[str]:
    """The ``--set`` overrides of one trial: the sweep's fixed ones, then the drawn settings."""
    result = list(config.overrides)
    for key, value in params.items():
        spec = config.space.get(key, {})
        value = _plain(value)
        if "template" in spec:
            value = spec["template"].format(value)
        result.append(f"{key}={json.dumps(value)}")  # JSON is YAML: --set reads it back exactly
    return result


def base_values(config: SweepConfig) -> dict:
    """The base training config's YAML as data (what trials on other machines get, not a path)."""
    from quadenv.config import load_yaml

    return load_yaml(resolve_config_path(config.base)) or {}


def trial_config(config: SweepConfig, params: dict, *, base: dict | None = None, **changes):
    """The training config of one trial: ``base`` (default: read from ``config.base``) with the
    sweep's and the trial's overrides; ``changes``: fields replaced, such as ``out``."""
    from quadenv.config import from_mapping
    from quadenv.train.config import apply_overrides
    from quadenv.train.training import TrainConfig

    values = apply_overrides(
        base_values(config) if base is None else base, trial_overrides(config, params)
    )
    train_config = from_mapping(TrainConfig, values, "train config")
    return dataclasses.replace(train_config, **changes) if changes else train_config


def param_space(config: SweepConfig) -> dict:
    """The search space as Ray Tune's distributions."""
    from ray import tune

    space = {}
    for key, spec in config.space.items():
        kind = next(k for k in spec if k != "template")
        args = list(spec[kind])
        if kind == "uniform":
            space[key] = tune.uniform(*args)
        elif kind == "loguniform":
            space[key] = tune.loguniform(*args)
        elif kind == "randint":
            space[key] = tune.randint(args[0], args[1] + 1)  # Tune's upper bound is exclusive
        elif kind == "choice":
            space[key] = tune.choice(args)
        else:
            space[key] = tune.grid_search(args)
    return space


# The trial --------------------------------------------------------------------------------------
def _report(metrics: dict) -> None:
    from ray import tune

    if hasattr(tune, "report") and hasattr(tune, "get_context"):
        tune.report(metrics)
    else:  # Ray before 2.41
        from ray import train as ray_train

        ray_train.report(metrics)


def _trial_id() -> str:
    from ray import tune

    context = tune.get_context() if hasattr(tune, "get_context") else None
    if context is None:
        from ray import train as ray_train

        context = ray_train.get_context()
    return context.get_trial_id()


def run_trial(params: dict, sweep: dict, base: dict) -> None:
    """One trial (in a Ray worker): train the base config with the drawn settings, reporting each
    evaluation. ``sweep``: the :class:`SweepConfig` as plain data; ``base``: the base training
    config's YAML as data (a worker's folder, or machine, need not hold the file)."""
    config = SweepConfig(**{k: tuple(v) if k == "overrides" else v for k, v in sweep.items()})
    trial_id = _trial_id()
    train_config = trial_config(config, params, base=base, out=str(config.folder / "trials"),
                                name=trial_id, progress_bar=False)  # fmt: skip
    from quadenv.train.training import train

    run_dir = str(config.folder / "trials" / trial_id)
    if Path(run_dir).exists():  # a trial cut off by an interruption: Tune restarts it from scratch
        import shutil

        shutil.rmtree(run_dir)
    reported = []

    def report(entry: dict) -> None:
        _report({**{k: v for k, v in entry.items() if v is not None}, "run_dir": run_dir})
        reported.append(entry["timesteps"])

    def on_evaluation(entry: dict) -> None:
        # the last evaluation is reported once train() has written the run folder: a report can
        # end the trial (ASHA at its last rung), which would leave the folder without its model
        if entry["timesteps"] < train_config.timesteps:
            report(entry)

    result = train(
        train_config, command=f"quadenv sweep (trial {trial_id})", on_evaluation=on_evaluation
    )
    last = result.summary["last_evaluation"]
    if last is not None and last["timesteps"] not in reported:
        report(last)


# The sweep --------------------------------------------------------------------------------------
def _scheduler(config: SweepConfig, max_t: int):
    from ray.tune.schedulers import ASHAScheduler, FIFOScheduler

    if config.scheduler == "fifo":
        return FIFOScheduler()
    grace = config.grace_period or max(1, max_t // 4)
    return ASHAScheduler(time_attr="timesteps", max_t=max_t, grace_period=min(grace, max_t),
                         reduction_factor=config.reduction_factor)  # fmt: skip


def _searcher(config: SweepConfig):
    if config.searcher == "random" or not config.space:
        return None  # Tune's own random and grid variants
    from ray.tune.search.optuna import OptunaSearch

    return OptunaSearch(seed=0)


def _trainable(config: SweepConfig):
    from ray import tune

    trainable = tune.with_parameters(run_trial, sweep=to_dict(config), base=base_values(config))
    resources = {k: float(v) for k, v in config.resources_per_trial.items()}
    return tune.with_resources(trainable, resources)


def _short_name(trial) -> str:
    return trial.trial_id


def run_sweep(config: SweepConfig, *, address: str | None = None, resume: bool = False) -> dict:
    """Run (or with ``resume`` continue) the sweep and write its results (module docstring);
    ``address``: an existing Ray cluster (``ray.init(address=...)``), default a local one. The
    results as :func:`write_results` returns them."""
    require_sweep_extra()
    import ray
    from ray import tune

    # trials run in Ray workers, in folders of their own: every path absolute
    config = dataclasses.replace(config, out=str(Path(config.out).resolve()))
    if Path(config.base).is_file():  # a file rather than a shipped name: found from anywhere
        config = dataclasses.replace(config, base=str(Path(config.base).resolve()))
    folder = config.folder
    tune_dir = folder / "tune"
    if resume:  # the sweep goes on as it started: its own sweep.yaml
        if not tune_dir.is_dir() or not (folder / "sweep.yaml").is_file():
            raise ValueError(f"--resume: no sweep to continue in {folder} (no tune/ or sweep.yaml)")
        config = load_sweep_config(folder / "sweep.yaml")
    elif tune_dir.exists():
        raise ValueError(f"sweep folder {folder} exists; pass another name (--set name=...) or --resume")
    base = check_trial_configs(config)  # before Ray starts: a bad key fails at once
    folder.mkdir(parents=True, exist_ok=True)
    from quadenv.train.training import write_yaml

    write_yaml(folder / "sweep.yaml", to_dict(config))
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address or "local", include_dashboard=False, log_to_driver=False,
                 configure_logging=False)  # fmt: skip
    try:
        if resume:
            tuner = tune.Tuner.restore(str(tune_dir), trainable=_trainable(config),
                                       resume_unfinished=True, resume_errored=True)  # fmt: skip
        else:
            tuner = tune.Tuner(
                _trainable(config),
                param_space=param_space(config),
                tune_config=tune.TuneConfig(
                    metric=config.metric, mode=config.mode, num_samples=config.num_samples,
                    search_alg=_searcher(config), scheduler=_scheduler(config, base.timesteps),
                    max_concurrent_trials=config.max_concurrent_trials,
                    trial_name_creator=_short_name, trial_dirname_creator=_short_name,
                ),
                run_config=_run_config(tune_dir),
            )  # fmt: skip
        grid = tuner.fit()
    finally:
        if started_here:
            ray.shutdown()
    return write_results(config, _trials_of(grid))


def check_trial_configs(config: SweepConfig):
    """The base training config with the fixed overrides, after checking that it and each key of
    the space load (an unknown key raises naming it, before Ray starts)."""
    base = trial_config(config, {})
    if base.eval.freq == 0:
        raise ValueError("a sweep's trials report their evaluations: eval.freq must be > 0 (0: never)")
    for key, spec in config.space.items():
        try:
            trial_config(config, {key: _example(spec)})
        except ValueError as error:
            raise ValueError(f"sweep space.{key}: {error}") from None
    return base


def _run_config(tune_dir: Path):
    try:
        from ray.tune import RunConfig
    except ImportError:  # Ray before 2.41
        from ray.train import RunConfig
    return RunConfig(storage_path=str(tune_dir.parent), name=tune_dir.name, verbose=1)


def _example(spec: dict) -> Any:
    """A value of a distribution (to check its key against the training config up front)."""
    kind = next(k for k in spec if k != "template")
    return spec[kind][0]


def _trials_of(grid) -> list[dict]:
    """Each trial of a Tune ResultGrid as plain data: id, drawn settings, history, error."""
    trials = []
    for result in grid:
        frame = result.metrics_dataframe
        history = [] if frame is None else frame.to_dict("records")
        metrics = result.metrics or {}
        trials.append({
            "trial_id": metrics.get("trial_id") or Path(result.path).name,
            "params": {k: _plain(v) for k, v in (result.config or {}).items()},
            "history": [
                {k: _plain(e[k]) for k in ("timesteps", "wall_time_s", *METRICS) if k in e}
                for e in history if "timesteps" in e
            ],
            "error": None if result.error is None else str(result.error).splitlines()[0][:200],
        })  # fmt: skip
    return trials


# Results ----------------------------------------------------------------------------------------
# Student t's 97.5 % quantiles (two-sided 95 %) by degrees of freedom; beyond 30 the normal's
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262,
         10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110,
         18: 2.101, 19: 2.093, 20: 2.086, 21: 2.080, 22: 2.074, 23: 2.069, 24: 2.064, 25: 2.060,
         26: 2.056, 27: 2.052, 28: 2.048, 29: 2.045, 30: 2.042}  # fmt: skip


def mean_interval(values) -> dict:
    """Mean and 95 % interval (Student t, n - 1 degrees of freedom) of ``values``."""
    values = [float(v) for v in values]
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return {"n": n, "mean": mean, "std": None, "ci95_low": None, "ci95_high": None}
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    df = n - 1
    t = T_975.get(df) or (2.021 if df <= 40 else 2.000 if df <= 60 else 1.980 if df <= 120 else 1.960)
    half = t * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "ci95_low": mean - half, "ci95_high": mean + half}


def write_results(config: SweepConfig, trials: list[dict]) -> dict:
    """``results.json``, ``results.md``, ``best_config.yaml`` and the PNGs in the sweep folder."""
    from quadenv.train.training import write_json, write_yaml

    folder = config.folder
    metric, sign = config.metric, (1.0 if config.mode == "min" else -1.0)
    max_t = trial_config(config, {}).timesteps
    rows = []
    for trial in trials:
        scored = [e for e in trial["history"] if metric in e]
        final = scored[-1] if scored else None
        best = min(scored, key=lambda e: sign * e[metric]) if scored else None
        steps = trial["history"][-1]["timesteps"] if trial["history"] else 0
        status = "error" if trial["error"] else "completed" if steps >= max_t else "stopped early"
        rows.append({
            "trial_id": trial["trial_id"], "params": trial["params"], "status": status,
            "timesteps": steps, "final": final[metric] if final else None,
            "best": best[metric] if best else None, "final_evaluation": final,
            "run_dir": str(folder / "trials" / trial["trial_id"]), "error": trial["error"],
            "history": trial["history"],
        })  # fmt: skip
    # completed trials first (a stopped one's last figure is from fewer steps), then by the metric
    rows.sort(key=lambda r: (r["final"] is None, r["status"] != "completed",
                             sign * (r["final"] if r["final"] is not None else 0.0)))  # fmt: skip
    for rank, row in enumerate(rows, 1):
        row["rank"] = rank
    results = {"metric": metric, "mode": config.mode, "base": config.base,
               "overrides": list(config.overrides), "space": config.space, "trials": rows,
               "seeds": seed_statistics(config, rows)}  # fmt: skip
    write_json(folder / "results.json", results)
    (folder / "results.md").write_text(results_markdown(results))
    if rows and rows[0]["final"] is not None:
        best = trial_config(config, rows[0]["params"], out="runs", name=None)
        write_yaml(folder / "best_config.yaml", to_dict(best))
    plot_results(config, rows, folder)
    return results


def seed_statistics(config: SweepConfig, rows: list[dict]) -> list[dict]:
    """Where the space has ``seed``: per setting of the other keys, the final metric's mean and
    95 % interval over the seeds (trials that reached the full budget only)."""
    if "seed" not in config.space:
        return []
    groups: dict[str, dict] = {}
    for row in rows:
        if row["final"] is None or row["status"] != "completed":
            continue
        setting = {k: v for k, v in row["params"].items() if k != "seed"}
        key = json.dumps(setting, sort_keys=True)
        group = groups.setdefault(key, {"params": setting, "seeds": [], "values": []})
        group["seeds"].append(row["params"].get("seed"))
        group["values"].append(row["final"])
    stats = []
    for group in groups.values():
        stats.append({"params": group["params"], "seeds": group["seeds"], "metric": config.metric,
                      **mean_interval(group["values"])})  # fmt: skip
    return stats


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "-" if value is None else str(value)


def results_markdown(results: dict) -> str:
    metric = results["metric"]
    keys = list(results["space"])
    lines = [
        f"# Sweep over {results['base']}: {metric} ({results['mode']})",
        "",
        f"Fixed overrides: {', '.join(results['overrides']) or 'none'}.",
        "",
        "| rank | trial | "
        + " | ".join(keys)
        + f" | final {metric} | best {metric} | env steps | status |",
        "|---:|---|" + "---|" * len(keys) + "---:|---:|---:|---|",
    ]
    for row in results["trials"]:
        settings = [_format(row["params"].get(k)) for k in keys]
        figures = [_format(row["final"]), _format(row["best"]), str(row["timesteps"]), row["status"]]
        cells = [str(row["rank"]), row["trial_id"], *settings, *figures]
        lines.append("| " + " | ".join(cells) + " |")
    for group in results["seeds"]:
        setting = ", ".join(f"{k}={_format(v)}" for k, v in group["params"].items()) or "the base config"
        if group["ci95_low"] is None:
            figure = f"{group['mean']:.4g} (one seed: no interval)"
        else:
            figure = (f"{group['mean']:.4g}, 95 % interval [{group['ci95_low']:.4g},"
                      f" {group['ci95_high']:.4g}] (Student t, std {group['std']:.3g})")  # fmt: skip
        lines += ["", f"Over seeds {group['seeds']} ({group['n']}), {setting}: final {metric} {figure}."]
    return "\n".join(lines) + "\n"


def plot_results(config: SweepConfig, rows: list[dict], folder: Path) -> None:
    """``metric_curves.png`` (each trial's metric against env steps) and
    ``metric_vs_parameters.png`` (each searched setting against the final metric)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    metric = config.metric
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for row in rows:
        points = [(e["timesteps"], e[metric]) for e in row["history"] if metric in e]
        if points:
            xs, ys = zip(*points)
            ax.plot(xs, ys, "o-", ms=3, label=f"{row['rank']}: {row['trial_id']}")
    ax.set_xlabel("env steps")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    if len(rows) <= 12:
        ax.legend(fontsize=7)
    ax.set_title(f"{config.sweep_name}: evaluation per trial")
    fig.savefig(folder / "metric_curves.png", dpi=110)
    plt.close(fig)

    keys = list(config.space) or ["trial"]
    columns = min(4, len(keys))
    fig, axes = plt.subplots(math.ceil(len(keys) / columns), columns, squeeze=False,
                             figsize=(3.4 * columns, 3.0 * math.ceil(len(keys) / columns)),
                             constrained_layout=True)  # fmt: skip
    for ax in axes.flat[len(keys) :]:
        ax.set_visible(False)
    for ax, key in zip(axes.flat, keys):
        scored = [r for r in rows if r["final"] is not None]
        values = [r["params"].get(key, r["trial_id"]) for r in scored]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        labels = sorted({str(v) for v in values})
        xs = values if numeric else [labels.index(str(v)) for v in values]
        colors = ["C0" if r["status"] == "completed" else "C3" for r in scored]
        ax.scatter(xs, [r["final"] for r in scored], c=colors)
        if not numeric:
            ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=7)
        elif "loguniform" in config.space.get(key, {}):
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(key, fontsize=8)
        ax.set_ylabel(f"final {metric}", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("final metric per setting (red: stopped early)")
    fig.savefig(folder / "metric_vs_parameters.png", dpi=110)
    plt.close(fig)


__all__ = [
    "EXTRA_MESSAGE",
    "MissingExtra",
    "SweepConfig",
    "load_sweep_config",
    "mean_interval",
    "require_sweep_extra",
    "run_sweep",
    "trial_overrides",
]
