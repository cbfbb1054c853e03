"""Integral action on hover: how the LQR and the MPC fly with the position error's integral in
their observation (``error_integral``), for the settings its design chose among.

For each hover suite of the benchmark that the paper's vehicle flies (hover, wind, heavier and
lighter vehicle) and each variant (no integral; the integral summed everywhere, bound L; summed
within a radius r of the target; the integral gain k_I), the benchmark's own metrics over
``--episodes`` episodes on the development seeds 50000 + i (never the benchmark's): the RMS error,
the crash rate and the final error. The variants are baselines built as the benchmark builds
``lqr_integral`` (:data:`quadenv.train.policies.INTEGRAL_INTERFACE`), with their env keywords
changed. docs/baselines.md ("Integral action") quotes the output.

Nothing here is timed: the figures depend on the code alone.

    python benchmarks/integral_study.py > docs/results/integral_study.txt
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import quadenv  # noqa: F401  (registers the envs)
from quadenv.train import benchmark as bm
from quadenv.train.policies import INTEGRAL_INTERFACE, resolve

SUITES = ("hover", "hover_wind", "hover_heavy", "hover_light")
# name -> (the baseline it is a variant of, its env keywords, its policy keywords)
VARIANTS = {
    "none": ("lqr", {}, {}),
    "L 0.2, everywhere": ("lqr", {"error_integral": 0.2}, {}),
    "L 0.5, everywhere": ("lqr", {"error_integral": 0.5}, {}),
    "L 0.2, r 0.05": ("lqr", {"error_integral": 0.2, "error_integral_radius": 0.05}, {}),
    "L 0.2, r 0.1 (shipped)": ("lqr", dict(INTEGRAL_INTERFACE), {}),
    "L 0.2, r 0.2": ("lqr", {"error_integral": 0.2, "error_integral_radius": 0.2}, {}),
    "L 0.2, r 0.1, k_I 1": ("lqr", dict(INTEGRAL_INTERFACE), {"integral_gain": 1.0}),
    "mpc, none": ("mpc", {}, {}),
    "mpc, L 0.2, r 0.1 (shipped)": ("mpc", dict(INTEGRAL_INTERFACE), {}),
}


def variant(name: str, base: str, env_kwargs: dict, policy_kwargs: dict):
    """The baseline ``base`` as a policy source of its own: its env keywords and policy keywords."""
    import dataclasses

    from quadenv import baselines

    cls = {"lqr": baselines.LQRPolicy, "mpc": baselines.MPCPolicy}[base]

    def build(env, params=None, seed=None):
        return cls(env, params=params, **policy_kwargs)

    source = resolve("lqr_integral")  # which tasks it flies: one goal that holds still
    return dataclasses.replace(source, name=name, build=build, env_kwargs=env_kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--seed", type=int, default=50000)
    args = p.parse_args(argv)
    config = bm.BenchmarkConfig(episodes=args.episodes, seed=args.seed, plots=False)
    sources = [variant(name, *spec) for name, spec in VARIANTS.items()]
    print("integral action on hover: the benchmark's metrics on development seeds")
    print(f"{args.episodes} episodes per suite, seeds {args.seed}-{args.seed + args.episodes - 1}")
    print("L: the integral's bound [m s]; r: the radius it sums within [m]; k_I: the gain [1/s]")
    print()
    print(f"{'suite':<13}{'variant':<30}{'RMS error [m]':>14}{'crashes':>9}{'final error [mm]':>18}")
    for suite in SUITES:
        results, _, _ = bm.run_suite(suite, config.suites[suite], sources, config, log=lambda *a: None)
        for name in VARIANTS:
            m = results[name]
            final = 1000 * m["final_error_mean"]
            print(f"{suite:<13}{name:<30}{m['rms_error_mean']:>14.4f}{m['crash_rate']:>8.0%}"
                  f"{final:>18.1f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
