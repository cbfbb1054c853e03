"""How long does training take to beat the paper's controller? Time and env steps, per seed.

For each config and training seed in one run, ``quadenv train --config CONFIG --set seed=S`` runs as
a fresh process, timed from its start to its exit (the whole process: imports, kernel loading,
training, evaluations, the exported agent). Then:

* **to beat the reference**: the first evaluation during training (on the training's own
  evaluation seeds, 10000 + i) whose RMS error is below the reference baseline's on the same
  episodes (the cascade on hover and checkpoint, track_pd on track; ``--reference``), with the
  process's age then and the env steps so far;
* **the exported agent**: flown on the benchmark's plain suite of its task (100 episodes on seeds
  100000 + i, none used in training or selection) against the reference on the same episodes:
  the headline metric (RMS error; completion time on checkpoint), crashes, final error.

It prints a table per config with the machine, the versions and the load other processes put on
it during each run, writes ``training.json`` and ``training.png`` (each seed's evaluation error
against the process's wall time, the seeds' band and the reference's line) into ``--out``.

    python benchmarks/training.py                                   # train/hover-fast, seeds 0-4
    python benchmarks/training.py --config train/hover-fast --config train/track-fast
    python benchmarks/training.py --set algo=sbx_ppo --seeds 0 1    # a variant, two seeds
    python benchmarks/training.py --quick                           # a smoke run: tiny budgets
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

import quadenv  # noqa: F401  (registers the envs)
from quadenv.train import benchmark as bm
from quadenv.train.machine import environment_info
from quadenv.train.training import load_train_config

# the plain benchmark suite of each task, and the baseline a fast config must beat on it
SUITES = {
    "quadenv/Hover-v0": "hover",
    "quadenv/Checkpoint-v0": "checkpoint_L",
    "quadenv/Track-v0": "track",
}
REFERENCES = {"quadenv/Hover-v0": "cascade", "quadenv/Checkpoint-v0": "cascade",
              "quadenv/Track-v0": "track_pd"}  # fmt: skip
TIME_TARGET_S = 30.0  # hover-fast: beat the cascade within this much whole-process wall time


def evaluate(policy_name: str, env_id: str, env_kwargs: dict, episodes: int, seed: int) -> dict:
    """``policy_name`` on ``episodes`` episodes of ``env_id`` from ``seed``, as the benchmark scores
    them (its interface keywords on top of ``env_kwargs``)."""
    import gymnasium as gym

    from quadenv.train.policies import one_torch_thread, resolve

    source = resolve(policy_name)
    kwargs = {**env_kwargs, **source.env_kwargs}
    env = gym.make_vec(env_id, num_envs=episodes, **kwargs)
    try:
        with one_torch_thread():
            record = bm.run_batch(env, source.build(env, None, seed), seed)
        return bm.episode_metrics(record, dt=env.dt, time_limit=env.max_episode_steps, radius=0.1,
                                  window=1.0)  # fmt: skip
    finally:
        env.close()


def headline(metrics: dict, env_id: str) -> float | None:
    """The headline figure, by the task's declared evaluation: the completion time where it ranks
    by it (checkpoint), the RMS error otherwise."""
    from quadenv.envs import task_class

    completion = task_class(env_id).evaluation.headline == "completion_time"
    return metrics["completion_time_mean"] if completion else metrics["rms_error_mean"]


def run_one(config_name: str, seed: int, overrides: Sequence[str], out: Path) -> dict:
    """One training run as a fresh process; its summary, evaluations and wall time."""
    name = f"{Path(config_name).stem}-s{seed}"
    settings = [f"seed={seed}", f"out={out}", f"name={name}", "progress_bar=false", *overrides]
    command = ["quadenv", "train", "--config", config_name]
    for setting in settings:
        command += ["--set", setting]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
    run_dir = out / name
    return {
        "seed": seed,
        "command": " ".join(command),
        "wall_s": wall,
        "summary": json.loads((run_dir / "summary.json").read_text()),
        "evaluations": json.loads((run_dir / "evaluations.json").read_text()),
        "agent": str(run_dir / "agent"),
    }


def study(config_name: str, seeds: Sequence[int], overrides: Sequence[str], out: Path,
          episodes: int, reference: str | None, log=print) -> dict:  # fmt: skip
    config = load_train_config(config_name, list(overrides))
    env_id = config.env_id
    suite_name = SUITES.get(env_id)
    if suite_name is None:
        raise ValueError(f"no benchmark suite for {env_id}; known: {sorted(SUITES)}")
    reference = reference or REFERENCES[env_id]
    suite = bm.BenchmarkConfig().suites[suite_name]
    # the reference on the training's evaluation episodes and on the benchmark's
    on_eval = evaluate(reference, env_id, dict(config.env_kwargs), config.eval.episodes,
                       config.eval.seed)  # fmt: skip
    on_suite = evaluate(reference, env_id, dict(suite.kwargs), episodes, bm.BenchmarkConfig().seed)
    ref_eval, ref_suite = headline(on_eval, env_id), headline(on_suite, env_id)
    runs = []
    for seed in seeds:
        run = run_one(config_name, seed, overrides, out)
        beaten = [
            e for e in run["evaluations"] if e["crash_rate"] == 0.0 and _below(e, env_id, ref_eval)
        ]
        beat = beaten[0] if beaten else None
        agent = evaluate(run["agent"], env_id, dict(suite.kwargs), episodes, bm.BenchmarkConfig().seed)
        figure = headline(agent, env_id)
        run.update(
            beat_process_s=None if beat is None else beat.get("process_time_s"),
            beat_env_steps=None if beat is None else beat["timesteps"],
            agent_metrics={k: v for k, v in agent.items() if k != "per_episode"},
            agent_figure=figure,
            beats_reference=bool(
                agent["crash_rate"] == 0.0 and figure is not None and figure < ref_suite
            ),
        )
        runs.append(run)
        log(_row(run, ref_suite))
    return {"config": config_name, "overrides": list(overrides), "env_id": env_id, "suite": suite_name,
            "reference": reference, "reference_on_evaluation": ref_eval,
            "reference_on_suite": ref_suite, "episodes": episodes, "runs": runs}  # fmt: skip


def _below(entry: dict, env_id: str, reference: float) -> bool:
    figure = _figure(entry, env_id)
    return figure is not None and figure < reference


def _figure(entry: dict, env_id: str) -> float | None:
    if SUITES[env_id].startswith("checkpoint"):
        return entry.get("completion_time_s") if entry.get("success_rate") == 1.0 else None
    return entry["rms_position_error_m"]


HEAD = ("seed  process [s]  env steps  beats it at [s] / [steps]  agent on the suite  crash  final [mm]"
        "  beats it  others busy [cores]")  # fmt: skip


def _row(run: dict, ref: float) -> str:
    s, m = run["summary"], run["agent_metrics"]
    beat = (
        "-"
        if run["beat_process_s"] is None
        else f"{run['beat_process_s']:.1f} / {run['beat_env_steps']}"
    )
    busy = (s.get("load") or {}).get("other_cores_busy")
    cells = [
        f"{run['seed']:>4}",
        f"{run['wall_s']:>11.1f}",
        f"{s['env_steps']:>9}",
        f"{beat:>25}",
        f"{run['agent_figure']:>18.4f}",
        f"{100 * m['crash_rate']:>4.0f}%",
        f"{1000 * m['final_error_mean']:>10.1f}",
        f"{'yes' if run['beats_reference'] else 'NO':>8}",
        f"{'-' if busy is None else f'{busy:.2f}':>19}",
    ]
    return "  ".join(cells)


def plot(studies: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(studies), figsize=(6 * len(studies), 4), squeeze=False)
    for ax, result in zip(axes[0], studies):
        grid = np.linspace(0, max(r["wall_s"] for r in result["runs"]), 200)
        curves = []
        for run in result["runs"]:
            points = [
                (e.get("process_time_s"), _figure(e, result["env_id"])) for e in run["evaluations"]
            ]
            points = [(t, v) for t, v in points if t is not None and v is not None]
            if not points:
                continue
            t, v = np.array(points).T
            ax.plot(t, v, lw=0.8, alpha=0.6, label=f"seed {run['seed']}")
            curves.append(np.interp(grid, t, v, left=np.nan, right=v[-1]))
        if curves:
            curves = np.array(curves)
            seen = ~np.all(np.isnan(curves), axis=0)  # the band from the first evaluation on
            ax.fill_between(grid[seen], np.nanmin(curves[:, seen], 0), np.nanmax(curves[:, seen], 0),
                            color="C0", alpha=0.15, label="seeds' range")  # fmt: skip
        ax.axhline(result["reference_on_evaluation"], color="k", ls="--", lw=1,
                   label=f"{result['reference']} (same episodes)")  # fmt: skip
        if result["env_id"] == "quadenv/Hover-v0":
            ax.axvline(TIME_TARGET_S, color="r", ls=":", lw=1, label=f"{TIME_TARGET_S:.0f} s")
        ax.set_yscale("log")
        ax.set_xlabel("whole-process wall time [s]")
        ax.set_ylabel("evaluation " + ("completion time [s]" if result["suite"].startswith("checkpoint")
                                       else "RMS position error [m]"))  # fmt: skip
        ax.set_title(f"{result['config']} {' '.join(result['overrides'])}", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", action="append", help="a training config (default: train/hover-fast)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="an override for every config (quadenv train --set)")  # fmt: skip
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--episodes", type=int, default=100, help="episodes of the benchmark suite")
    p.add_argument("--reference", help="the baseline to beat (default: the cascade, track_pd on track)")
    p.add_argument("--out", default="out/training-benchmark", help="training.json and training.png")
    p.add_argument("--quick", action="store_true", help="tiny budgets: a smoke run")
    args = p.parse_args(argv)
    configs = args.config or ["train/hover-fast"]
    overrides = list(args.overrides)
    if args.quick:
        overrides += ["timesteps=4096", "num_envs=8", "eval.freq=2048", "eval.episodes=4"]
        args.seeds, args.episodes = args.seeds[:1], 4
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = environment_info()
    machine = info["machine"]
    versions = ", ".join(f"{k} {v}" for k, v in info["versions"].items() if v)
    print("quadenv training benchmark: time and env steps to beat the reference, per seed")
    print(
        f"machine: {machine['cpu']}, {machine['cores']} CPUs, {platform.system()} {platform.release()}"
    )
    print(f"python {info['python']}, {versions}; load average now {os.getloadavg()[0]:.2f}")
    studies = []
    with tempfile.TemporaryDirectory() as runs:
        for config in configs:
            print(f"{config} {' '.join(overrides)}:")
            print(HEAD)
            result = study(config, args.seeds, overrides, Path(runs), args.episodes, args.reference,
                           log=lambda line: print(line, flush=True))  # fmt: skip
            studies.append(result)
    print()
    for result in studies:
        figure = "completion time [s]" if result["suite"].startswith("checkpoint") else "RMS error [m]"
        print(f"{result['config']} {' '.join(result['overrides'])}: {result['env_id']}, the agent on"
              f" the {result['suite']} suite ({result['episodes']} episodes), {figure};"
              f" {result['reference']}: {result['reference_on_suite']:.4f} there,"
              f" {result['reference_on_evaluation']:.4f} on the evaluation episodes")  # fmt: skip
        print(HEAD)
        for run in result["runs"]:
            print(_row(run, result["reference_on_suite"]))
        walls = [r["wall_s"] for r in result["runs"]]
        wins = sum(r["beats_reference"] for r in result["runs"])
        print(
            f"  {wins} of {len(result['runs'])} seeds beat {result['reference']};"
            f" whole-process wall time {min(walls):.1f}-{max(walls):.1f} s"
        )
        if result["env_id"] == "quadenv/Hover-v0":
            fast = sum(r["beats_reference"] and r["wall_s"] <= TIME_TARGET_S for r in result["runs"])
            print(
                f"  target: beat the cascade within {TIME_TARGET_S:.0f} s: {fast} of"
                f" {len(result['runs'])} seeds  {'PASS' if fast == len(result['runs']) else 'FAIL'}"
            )
        print()
    record = {"machine": machine, "versions": info["versions"], "studies": studies}
    (out / "training.json").write_text(json.dumps(record, indent=1, default=str) + "\n")
    plot(studies, out / "training.png")
    print(f"wrote {out}/training.json and {out}/training.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
