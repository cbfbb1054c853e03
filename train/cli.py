"""The ``quadenv`` command line.

Each subcommand is a pair of functions: ``add_<name>(subparsers)`` declares its arguments and
``run_<name>(args)`` does the work, importing what it needs only then, so ``quadenv --help`` stays
instant (no numpy, numba, torch or SB3 at import). To add a subcommand, write the pair and list
``add_<name>`` in ``SUBCOMMANDS``.

    quadenv section3             the paper's Section 3 open-loop flight as a table
    quadenv reproduce ...        the paper's figures and numbers (quadenv.baselines.reproduce)
    quadenv train ...            train an SB3 agent, write a run folder (quadenv.train.training)
    quadenv eval POLICY ...      a policy on the benchmark suites of its task
    quadenv benchmark ...        agents and baselines on fixed seeds (quadenv.train.benchmark)
    quadenv record ...           a video of one episode of a policy (quadenv.train.record)
    quadenv sweep ...            hyperparameter, reward and seed sweeps on Ray Tune (quadenv.train.sweep)
    quadenv export AGENT ...     an agent as ONNX, C99 or numpy files (quadenv.train.export)
    quadenv bound ...            the optimal-control bound of the hover suites (quadenv.train.bound)

``train``, ``eval``, ``benchmark`` and ``record`` take ``--import MODULE`` (repeatable): a module of
one's own, importable from the current directory or the path, that registers tasks
(:func:`quadenv.envs.register_task`), imported before anything else; so are the modules of
installed distributions' ``quadenv.tasks`` entry points (:func:`import_task_modules`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from quadenv.train.bound import add_bound
from quadenv.train.cli_common import BENCHMARK_SET_EXAMPLES, add_config_arguments, fail

PAPER_SECTION3 = (
    "Paper (Section 3, Figures 2-4; errata E3, E11): climb about 0.083 m in the first 0.5 s,"
    " phi about 25 deg after the roll (t = 1.0 s), theta about 22 deg after the pitch (t = 1.5 s),"
    " psi +10.6 deg during the pitch and -4.5 deg during the yaw manoeuvre;"
    " the vehicle drifts towards -y and +x and sinks."
)


TASK_ENTRY_POINTS = "quadenv.tasks"  # the entry point group of distributions that ship tasks


def add_import_argument(p) -> None:
    """``--import MODULE``, which the subcommands that make envs take."""
    p.add_argument(
        "--import",
        dest="imports",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first, from the current directory or the path: a module that"
        " registers tasks of its own (quadenv.envs.register_task), whose envs, suites and"
        " evaluation the command then knows; repeatable",
    )


def import_task_modules(names: Sequence[str] = ()) -> list[str]:
    """Import the modules that register tasks: each entry point of the ``quadenv.tasks`` group
    of the installed distributions (a module, or a callable that is called), then ``names``
    (modules, found from the current directory first, then the path). The modules imported, by
    name; ``ValueError`` naming the one that fails."""
    import importlib
    import importlib.metadata
    import os

    loaded = []
    for entry in importlib.metadata.entry_points(group=TASK_ENTRY_POINTS):
        try:
            value = entry.load()
        except Exception as error:
            raise ValueError(
                f"the {TASK_ENTRY_POINTS} entry point {entry.name} = {entry.value!r} does not"
                f" load: {type(error).__name__}: {error}"
            ) from error
        if callable(value) and not isinstance(value, type(os)):
            value()
        loaded.append(entry.value)
    if names and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    for name in names:
        if name.endswith(".py") or os.sep in name:
            raise ValueError(f"--import takes a module name (such as land_on_pad), got {name!r}")
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name != name and not name.startswith(f"{error.name}."):
                raise
            raise ValueError(
                f"--import {name}: no module {name!r} in the current directory ({os.getcwd()})"
                " or on the path"
            ) from None
        loaded.append(name)
    return loaded


# section3 -----------------------------------------------------------------------------------------
def add_section3(subparsers) -> None:
    p = subparsers.add_parser(
        "section3",
        help="fly the paper's Section 3 open-loop example and print the state against time",
        description="Fly the rotor-speed schedule of the paper's Section 3 (Figures 2-4) from hover"
        " and print position and attitude every --every seconds.",
    )
    p.add_argument(
        "--dt", type=float, default=1e-4, help="integration step [s] (default: 1e-4, the paper's)"
    )
    p.add_argument(
        "--method",
        choices=("euler", "rk4"),
        default="euler",
        help="integrator (default: euler, the paper's)",
    )
    p.add_argument(
        "--climb",
        choices=("figure", "sine"),
        default="figure",
        help="climb schedule of the first 0.5 s: Figure 2 read off, or a pure sine (default: figure)",
    )
    p.add_argument("--every", type=float, default=0.25, help="print interval [s] (default: 0.25)")
    p.set_defaults(func=run_section3)


def run_section3(args: argparse.Namespace) -> int:
    import math

    from quadenv.baselines.open_loop import simulate_section3

    stride = args.every / args.dt if args.dt > 0 else 0.0
    if not (args.every > 0 and abs(stride - round(stride)) < 1e-6 and round(stride) >= 1):
        return fail(
            "section3", f"--every ({args.every}) must be a positive multiple of --dt ({args.dt})"
        )
    try:
        t, states, _ = simulate_section3(dt=args.dt, method=args.method, climb=args.climb)
    except ValueError as error:
        return fail("section3", str(error))
    print(f"Section 3 open-loop flight: {args.method} at dt = {args.dt:g} s, climb = {args.climb}")
    header = ("t [s]", "x [m]", "y [m]", "z [m]", "phi [deg]", "theta [deg]", "psi [deg]")
    print("".join(f"{h:>12}" for h in header))
    for i in range(0, len(t), round(stride)):
        s = states[i]
        angles = [math.degrees(a) for a in s[3:6]]
        print(
            f"{t[i]:12.2f}"
            + "".join(f"{v:12.4f}" for v in s[0:3])
            + "".join(f"{a:12.2f}" for a in angles)
        )
    print(PAPER_SECTION3)
    return 0


# reproduce ----------------------------------------------------------------------------------------
def add_reproduce(subparsers) -> None:
    subparsers.add_parser(
        "reproduce",
        add_help=False,  # its arguments, --help included, belong to quadenv.baselines.reproduce
        help="reproduce the paper's figures and numbers (arguments go to quadenv.baselines.reproduce)",
    ).set_defaults(func=run_reproduce, passes_extra_args=True)


def run_reproduce(args: argparse.Namespace) -> int:
    import importlib

    try:
        module = importlib.import_module("quadenv.baselines.reproduce")
    except ModuleNotFoundError as error:
        if error.name != "quadenv.baselines.reproduce":
            raise  # a dependency of the module is missing: show the real error
        return fail("reproduce", "quadenv.baselines.reproduce is not available in this installation")
    return module.main(list(args.extra)) or 0


# train --------------------------------------------------------------------------------------------


def add_train(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a PPO, SAC or TD3 agent (Stable-Baselines3) on a quadenv task",
        description="Train an SB3 agent as a config says (configs/train/*.yaml; quadenv.train."
        "training.TrainConfig) on the native vector env with VecNormalize, evaluating on fixed"
        " seeds, keeping the best model and checkpoints, and write a run folder (config, versions"
        " and machine, models, normalisation statistics, the exported agent, evaluations,"
        " TensorBoard logs, a learning curve, wall time and env steps).",
    )
    add_config_arguments(
        p,
        "train/ppo-hover, train/ppo-checkpoint, train/sac-hover, ...",
        "--set timesteps=1e5 --set hyperparams.learning_rate=1e-4",
    )
    p.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue an interrupted run from its newest checkpoint (its own config.yaml, with"
        " any --set overrides, such as a larger timesteps)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_import_argument(p)
    p.set_defaults(func=run_train)


def run_train(args: argparse.Namespace) -> int:
    import json
    import shlex

    from quadenv.train.training import config_from_run, load_train_config, train

    overrides = list(args.overrides) + (["progress_bar=false"] if args.quiet else [])
    try:
        import_task_modules(args.imports)
        if args.resume is not None:
            if args.config is not None:
                return fail("train", "--resume takes its config from the run folder; drop --config")
            config = config_from_run(args.resume, overrides)
        else:
            config = load_train_config(args.config, overrides)
        result = train(config, resume=args.resume, command=shlex.join(["quadenv", *sys.argv[1:]]))
    except ValueError as error:
        return fail("train", str(error))
    summary = result.summary
    print(f"run folder: {result.run_dir}")
    print(json.dumps({k: summary[k] for k in ("env_steps", "wall_time_s", "steps_per_second",
                                               "stopped_by", "best_evaluation")}, indent=2))  # fmt: skip
    return 0


# eval ---------------------------------------------------------------------------------------------


def add_eval(subparsers) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate agents or baselines on the benchmark suites of their task",
        description="Evaluate policies (a shipped agent's name, an agent or run folder, an SB3 zip,"
        " or a baseline) on fixed evaluation seeds: the benchmark (quadenv.train.benchmark) with"
        " these policies on the suites of their task (or those named), its tables, JSON and plots"
        " written to --out.",
    )
    p.add_argument("policies", nargs="+", metavar="POLICY", help="what to evaluate")
    add_config_arguments(p, "benchmark/default, benchmark/quick", BENCHMARK_SET_EXAMPLES)
    p.add_argument(
        "--suite",
        dest="suites",
        action="append",
        metavar="NAME",
        help="evaluate on this benchmark suite (default: every suite of the policies' tasks);"
        " repeatable",
    )
    p.add_argument("--episodes", type=int, metavar="N", help="episodes per suite (default: 100)")
    p.add_argument("--out", default="out/eval", metavar="DIR", help="output folder (default: out/eval)")
    add_import_argument(p)
    p.set_defaults(func=run_eval)


def run_eval(args: argparse.Namespace) -> int:
    import dataclasses

    from quadenv.train import benchmark
    from quadenv.train.policies import resolve_all

    try:
        import_task_modules(args.imports)
        config = benchmark.load_benchmark_config(args.config, args.overrides)
        sources = resolve_all(args.policies)
        if args.suites:
            names = tuple(args.suites)
        else:
            names = tuple(
                name for name, suite in config.suites.items()
                if any(
                    source.applies_to(suite.env_id)
                    and source.flies_vehicle(suite.kwargs.get("params"))
                    for source in sources
                )
            )  # fmt: skip
        changes = {"policies": tuple(args.policies), "suite_names": names, "out": args.out}
        if args.episodes is not None:
            changes["episodes"] = args.episodes
        config = dataclasses.replace(config, **changes)
        benchmark.run_benchmark(config, policies=sources)
    except ValueError as error:
        return fail("eval", str(error))
    return 0


# benchmark ----------------------------------------------------------------------------------------
def add_benchmark(subparsers) -> None:
    p = subparsers.add_parser(
        "benchmark",
        help="benchmark agents and baselines on fixed evaluation seeds (tables, JSON, plots)",
        description="Run policies (the baselines random, pd_stabiliser, cascade, tracker, track_pd,"
        " lqr, mpc, lqr_integral, mpc_integral and every shipped agent by default) x suites (every"
        " registered task's own: hover,"
        " wind, heavier and lighter vehicle, the Crazyflie and its gap to the real vehicle,"
        " checkpoint L, random and windy, track and windy) on the same fixed seeds, each suite as"
        " one batch through the vector env, and write benchmark.md, benchmark.json and PNG plots"
        " with each hover policy's gap to the optimal-control bound (quadenv.train.benchmark).",
    )
    add_config_arguments(p, "benchmark/default, benchmark/quick", BENCHMARK_SET_EXAMPLES)
    p.add_argument(
        "--policy",
        dest="policies",
        action="append",
        metavar="NAME|PATH",
        help="benchmark this policy (a baseline, a shipped agent, 'agents' for all of them, or an"
        " agent's path) instead of the config's list; repeatable",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/benchmark)")
    p.add_argument("--episodes", type=int, metavar="N", help="episodes per suite (default: 100)")
    p.add_argument(
        "--suite",
        dest="suites",
        action="append",
        metavar="NAME",
        help="run this suite (default: every suite of the registered tasks); repeatable",
    )
    add_import_argument(p)
    p.set_defaults(func=run_benchmark)


def run_benchmark(args: argparse.Namespace) -> int:
    import dataclasses

    from quadenv.train import benchmark

    try:
        import_task_modules(args.imports)
        config = benchmark.load_benchmark_config(args.config, args.overrides)
        changes = {}
        if args.out is not None:
            changes["out"] = args.out
        if args.episodes is not None:
            changes["episodes"] = args.episodes
        if args.policies:
            changes["policies"] = tuple(args.policies)
        if args.suites:
            changes["suite_names"] = tuple(args.suites)
        config = dataclasses.replace(config, **changes)
        benchmark.run_benchmark(config)
    except ValueError as error:
        return fail("benchmark", str(error))
    return 0


# record -------------------------------------------------------------------------------------------
def add_record(subparsers) -> None:
    p = subparsers.add_parser(
        "record",
        help="write a video (MP4 or GIF) of one episode of an agent or baseline",
        description="Fly one episode of a policy in a single env with render_mode='rgb_array' and"
        " write it as MP4 or GIF (quadenv.train.record).",
    )
    p.add_argument(
        "--policy",
        required=True,
        metavar="NAME|PATH",
        help="random, pd_stabiliser, cascade, tracker, track_pd, a shipped agent's name or an"
        " agent's path",
    )
    p.add_argument(
        "--env",
        metavar="ID",
        help="env id (default: the --config's, else the agent's task; quadenv/Hover-v0 for the"
        " baselines)",
    )
    p.add_argument(
        "--config",
        metavar="FILE.yaml",
        help="an env config (id and kwargs), or a shipped one by name (envs/hover-windy,"
        " envs/checkpoint-random, ...); --set changes its kwargs",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an env keyword (dotted keys, YAML values), e.g. --set layout=random or --set"
        " disturbances.wind_velocity=[1,0,0]; repeatable",
    )
    p.add_argument("--seed", type=int, default=0, help="the episode's seed (default: 0)")
    p.add_argument(
        "--out",
        default="out/record.mp4",
        metavar="FILE.mp4|FILE.gif",
        help="the video (default: out/record.mp4)",
    )
    p.add_argument("--steps", type=int, metavar="N", help="stop after N steps (default: the episode)")
    p.add_argument(
        "--every",
        type=int,
        metavar="K",
        help="a frame every K steps (default: 1 for MP4, 2 for GIF); the video plays in real time",
    )
    add_import_argument(p)
    p.set_defaults(func=run_record)


def run_record(args: argparse.Namespace) -> int:
    from quadenv.config import env_config
    from quadenv.train.config import apply_overrides, resolve_config_path
    from quadenv.train.record import record

    try:
        import_task_modules(args.imports)
        env_id, env_kwargs = args.env, {}
        if args.config is not None:  # an env config: id and kwargs (configs/envs/)
            config_id, env_kwargs = env_config(resolve_config_path(args.config))
            env_id = env_id or config_id
        env_kwargs = apply_overrides(env_kwargs, args.overrides)
        record(
            args.policy,
            env_id,
            env_kwargs,
            seed=args.seed,
            out=args.out,
            steps=args.steps,
            every=args.every,
        )
    except (ValueError, RuntimeError) as error:
        return fail("record", str(error))
    return 0


# sweep --------------------------------------------------------------------------------------------
def add_sweep(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="sweep training settings or seeds on Ray Tune (locally, or on a cluster by --address)",
        description="Train one base config (a training YAML) many times over a search space of"
        " its settings (configs/sweep/*.yaml; quadenv.train.sweep.SweepConfig) on Ray Tune, Optuna's"
        " TPE and ASHA by default, each trial a quadenv train run reporting its evaluations, and"
        " write a sweep folder: the trials' run folders, a ranked table (results.md, results.json),"
        " best_config.yaml and plots. Needs the sweep extra: pip install 'quadenv[sweep]'.",
    )
    add_config_arguments(
        p,
        "sweep/ppo-hover, sweep/ppo-hover-seeds",
        "--set num_samples=16 --set 'overrides=[timesteps=1e6]'",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="an existing Ray cluster (host:port of `ray start --head`, or auto); default: a local"
        " Ray on this machine",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted sweep of this config's folder; finished trials are kept",
    )
    p.set_defaults(func=run_sweep)


def run_sweep(args: argparse.Namespace) -> int:
    from quadenv.train import sweep

    try:
        sweep.require_sweep_extra()
        config = sweep.load_sweep_config(args.config, args.overrides)
        results = sweep.run_sweep(config, address=args.address, resume=args.resume)
    except sweep.MissingExtra as error:
        return fail("sweep", str(error))
    except ValueError as error:
        return fail("sweep", str(error))
    folder = config.folder
    print(f"sweep folder: {folder}")
    print((folder / "results.md").read_text())
    failed = [t["trial_id"] for t in results["trials"] if t["status"] == "error"]
    if failed:
        print(f"quadenv sweep: {len(failed)} trial(s) failed: {failed}; their errors are in"
              f" {folder / 'tune'}/<trial>/error.txt", file=sys.stderr)  # fmt: skip
    return 1 if failed or not results["trials"] else 0


# export -------------------------------------------------------------------------------------------
def add_export(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="export an agent's deterministic policy as ONNX, C99 or numpy files",
        description="Write an agent's deterministic action (the training normalisation folded in,"
        " the output clipped or unscaled to the action space as SB3's predict does) as files that"
        " run without torch or SB3 (quadenv.train.export; docs/export.md): onnx: DIR/policy.onnx;"
        " c: DIR/quadenv_policy.h and DIR/quadenv_policy.c (C99 and libm, no allocation); numpy:"
        " DIR/policy.npz, run by quadenv.train.export.NumpyPolicy. The onnx format needs the"
        " export extra: pip install 'quadenv[export]'.",
    )
    p.add_argument(
        "agent", metavar="AGENT", help="a shipped agent's name, an agent or run folder, or an SB3 zip"
    )
    p.add_argument("--format", required=True, choices=("onnx", "c", "numpy"), help="what to write")
    p.add_argument("--out", required=True, metavar="DIR", help="the folder to write into")
    p.set_defaults(func=run_export)


def run_export(args: argparse.Namespace) -> int:
    import importlib.util

    if args.format == "onnx" and importlib.util.find_spec("onnx") is None:
        return fail("export", "--format onnx needs the onnx package: pip install 'quadenv[export]'")
    from quadenv.train.export import export

    try:
        paths = export(args.agent, args.format, args.out)
    except ValueError as error:
        return fail("export", str(error))
    for path in paths:
        print(f"{path} ({path.stat().st_size} bytes)")
    return 0


SUBCOMMANDS = (
    add_section3,
    add_reproduce,
    add_train,
    add_eval,
    add_benchmark,
    add_record,
    add_sweep,
    add_export,
    add_bound,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadenv",
        description="Gymnasium environments, baselines and training for the quadcopter of"
        " Luukkonen (2011).",
    )
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    if extra and not getattr(args, "passes_extra_args", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
