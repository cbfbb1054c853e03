"""``quadenv bound``: the optimal-control bound of the benchmark's hover suites, into its cache.

For each suite of the benchmark config (``--config`` and ``--set`` as ``quadenv benchmark``) whose
dynamics are deterministic and known (:func:`quadenv.baselines.optimal.bound_settings`: by default
hover, hover_heavy and hover_light), every episode of its seeds (the config's ``seed`` and
``episodes``) is solved by :func:`quadenv.baselines.optimal.compute_bound` and stored in the cache,
``baselines/data/optimal_bound.json`` unless ``--cache`` says otherwise. Episodes already in the
cache for the same model digest are kept, so an interrupted run resumes. docs/baselines.md says
what it computes and what it costs (about 20-40 s per episode on this project's 2-core machine).

    quadenv bound                                  # every hover suite, 100 episodes each
    quadenv bound --suite hover --episodes 5       # the first five episodes of the hover suite
    python -m quadenv.train.bound --suite hover    # the same without the quadenv command
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence


def add_bound(subparsers) -> None:
    from quadenv.train.cli_common import BENCHMARK_SET_EXAMPLES, add_config_arguments

    p = subparsers.add_parser(
        "bound",
        help="compute the optimal-control bound of the hover suites (CasADi and IPOPT)",
        description="Solve, per episode of the benchmark's hover suites with deterministic"
        " dynamics (hover, heavier and lighter vehicle), the trajectory optimisation of the full"
        " model from the episode's start state that minimises its RMS position error, replay it"
        " through the env and store the per-episode RMS in the cache that the benchmark reads"
        " (quadenv.baselines.optimal). Needs the optimal extra: pip install 'quadenv[optimal]'.",
    )
    add_config_arguments(p, "benchmark/default, benchmark/quick", BENCHMARK_SET_EXAMPLES)
    p.add_argument(
        "--suite",
        dest="suites",
        action="append",
        metavar="NAME",
        help="compute this suite (default: every suite with a bound); repeatable",
    )
    p.add_argument(
        "--episodes", type=int, metavar="N", help="episodes per suite (default: the config's)"
    )
    p.add_argument(
        "--cache", metavar="FILE.json", help="the cache to read and write (default: the package's)"
    )
    p.set_defaults(func=run_bound)


def run_bound(args: argparse.Namespace) -> int:
    from quadenv.train.cli_common import fail

    try:
        from quadenv.baselines import optimal

        optimal._casadi()
    except ModuleNotFoundError as error:
        return fail("bound", str(error))
    from quadenv.train import benchmark

    try:
        config = benchmark.load_benchmark_config(args.config, args.overrides)
        episodes = config.episodes if args.episodes is None else args.episodes
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
            raise ValueError(f"--episodes must be a positive integer, got {episodes!r}")
        names = tuple(args.suites) if args.suites else tuple(config.suites)
        unknown = [n for n in names if n not in config.suites]
        if unknown:
            raise ValueError(f"unknown suite(s) {unknown}; known: {list(config.suites)}")
    except ValueError as error:
        return fail("bound", str(error))
    seeds = [config.seed + i for i in range(episodes)]
    rows = []
    for name in names:
        suite = config.suites[name]
        if optimal.bound_settings(suite) is None:
            if args.suites:
                return fail("bound", f"suite {name!r} has no bound (wind, gusts, a motor lag, a"
                                     " randomised vehicle, or not a hover task)")  # fmt: skip
            print(f"bound: {name}: skipped (no bound: not a hover suite with deterministic dynamics)")
            continue
        begin = time.perf_counter()
        entry = optimal.compute_bound(name, suite, seeds, path=args.cache)
        wall = time.perf_counter() - begin
        episodes_of = [entry["episodes"][str(s)] for s in seeds]
        rms = [e["rms"] for e in episodes_of]
        solve_s = sum(e["wall_s"] for e in episodes_of)
        rows.append((name, sum(rms) / len(rms), max(rms), solve_s / len(rms), wall))
    if rows:
        print("\n| suite | bound: mean RMS [m] | max RMS [m] | solve per episode [s] | this run [s] |")
        print("|---|---|---|---|---|")
        for name, mean, worst, per_episode, wall in rows:
            print(f"| {name} | {mean:.4f} | {worst:.4f} | {per_episode:.1f} | {wall:.0f} |")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="quadenv")
    add_bound(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["bound", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
