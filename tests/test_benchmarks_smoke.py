"""The benchmark scripts run and print their tables (their figures are not checked: no timing here)."""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
TARGET_LINE = re.compile(r"^  .+  (PASS|FAIL)$")


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"_benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def target_lines(text: str) -> list[str]:
    return [line for line in text.split("targets:")[-1].splitlines() if TARGET_LINE.match(line)]


@pytest.fixture(scope="module")
def throughput():
    return load("throughput")


def test_measure_times_equal_runs_after_the_warm_up(throughput):
    sizes = []

    def run(n):
        sizes.append(n)
        sum(range(200 * n))

    rates = throughput.measure(run, budget=0.002, repeats=4, warmup=0.001)
    assert len(rates) == 4 and all(r > 0 for r in rates)
    assert len(sizes) >= 5
    assert len(set(sizes[-4:])) == 1  # every timed repeat runs the same number of calls
    assert sizes[: len(sizes) - 4] == [2**k for k in range(len(sizes) - 4)]  # the warm-up doubles


def test_paired_ratio_is_the_median_of_the_ratios_within_repeats(throughput):
    env = throughput.Case("env", lambda n: None, per_call=4)
    kernel = throughput.Case("kernel", lambda n: None, per_call=4)
    env.rates = [10.0, 10.0, 4.0]  # a burst of load in the third repeat
    kernel.rates = [20.0, 10.0, 8.0]  # and in the second
    # ratios 0.5, 1.0, 0.5: median 0.5 (the ratio of the medians would be 10 / 10 = 1.0)
    assert throughput.paired_ratio(env, kernel) == 0.5
    single = throughput.Case("single", lambda n: None, per_call=1)
    single.rates = [3.0, 3.0, 3.0]
    assert throughput.paired_ratio(single, kernel) == pytest.approx(3 / 40)


def test_per_env_array_bytes_counts_only_per_env_rows(throughput):
    holder = argparse.Namespace(
        per_env=np.zeros((5, 3)), flags=np.zeros(5, dtype=np.bool_), shared=np.zeros(7), other=[1]
    )
    assert throughput.per_env_array_bytes(holder, 5) == 3 * 8 + 1


def test_per_env_bytes_of_the_vector_env_hold_state_rotors_and_observation(throughput):
    env = gym.make_vec("quadenv/Hover-v0", num_envs=8)
    obs_size = env.single_observation_space.shape[0]
    # At least the 12-state and 4 rotor speeds (float64) and the float32 observation of each env.
    assert throughput.per_env_array_bytes(env.unwrapped, 8) >= 12 * 8 + 4 * 8 + obs_size * 4
    env.close()


def test_throughput_main_prints_every_figure(throughput, capsys):
    argv = [
        "--quick",
        "--budget",
        "0.01",
        "--repeats",
        "2",
        "--warmup",
        "0.005",
        "--sizes",
        "1",
        "4096",
        "--cold-runs",
        "0",
    ]
    assert throughput.main(argv) == 0
    out = capsys.readouterr().out
    for name in [
        "CartPole-v1, gymnasium.make",
        "Checkpoint-v0, gymnasium.make",
        "Hover-v0 thrust_torque, unwrapped",
        "vector env, N = 1 ",
        "vector env, N = 4096",
        "kernel integrate_batch, N = 4096",
        "kernel integrate_batch_parallel, N = 4096",
        "per-env arrays at N = 4096",
        "resident set growth",
        "numba threads",
        *[f"Hover-v0 {mode}, gymnasium.make" for mode in throughput.ACTION_MODES],
        "one core busy",
        "vector env, N = 4096, threads chosen",
        "vector env, N = 4096, 1 thread",
        "two Python threads",
    ]:
        assert name in out, name
    assert "PyFlyt" in out  # measured or skipped with a note
    for name in ("Hover-v0, gusts", "Hover-v0, observation noise", "Checkpoint-v0, random course",
                 "Track-v0, default course"):  # fmt: skip
        assert f"{name}" in out and "the time of" in out, name
    # single / CartPole, vector / 5e6, vector / kernel, busy core, import, first step warm (cold
    # skipped), five tasks and disturbances and seven realism switches against the plain step
    # (every disturbance at once has no target: it is their sum)
    assert len(target_lines(out)) == 18
    assert sum("realism: " in line and "target <= 1.3" in line for line in target_lines(out)) == 7
    assert "all: wind, gusts, noise, randomisation, lag" in out


@pytest.mark.slow
def test_throughput_quick_run_with_cold_start(throughput, capsys):
    assert throughput.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "cold (empty numba cache)" in out
    assert "cold, Track-v0 vector N = 4096" in out
    assert len(target_lines(out)) == 12  # the quick run's 11 and the cold first step


@pytest.fixture(scope="module")
def training():
    pytest.importorskip("stable_baselines3")
    return load("env_share")


@pytest.mark.parametrize("adapter", ["QuadSB3VecEnv", "DummyVecEnv"])
def test_training_clock_counts_every_env_call(training, adapter):
    args = argparse.Namespace(timesteps=128, rollout=64, batch_size=64)
    result = training.train_once(adapter, 2, args)
    assert result["timesteps"] == 128
    # learn() resets once, then 64 steps of 2 envs, each a step_async and a step_wait.
    assert result["env_calls"] == 1 + 2 * 64
    assert 0.0 < result["env"] <= result["wall"]


def test_training_main_prints_the_share_table(training, capsys):
    import torch

    threads = torch.get_num_threads()
    argv = ["--timesteps", "128", "--rollout", "64", "--num-envs", "1", "2", "--torch-threads", "1"]
    try:
        assert training.main(argv) == 0
    finally:
        torch.set_num_threads(threads)
    out = capsys.readouterr().out
    assert "torch threads 1" in out
    assert out.count("QuadSB3VecEnv ") == 2 and out.count("DummyVecEnv ") == 2
    assert len(target_lines(out)) == 2


def test_training_rejects_a_rollout_the_envs_do_not_divide(training):
    with pytest.raises(SystemExit):
        training.parse_args(["--rollout", "100", "--num-envs", "3"])


def test_sb3_adapter_prints_each_case_and_the_cost_per_env(capsys):
    pytest.importorskip("stable_baselines3")
    assert load("sb3_adapter").main(["--quick", "--num-envs", "4"]) == 0
    out = capsys.readouterr().out
    for name in ("N = 4", "vector env (same-step autoreset)", "QuadSB3VecEnv ", "us per env",
                 "DummyVecEnv over gymnasium.make envs", "load average"):  # fmt: skip
        assert name in out, name


def leaves(value, path=()):
    """(path, leaf) of every number, string and flag in nested dicts and lists."""
    if isinstance(value, dict):
        return [leaf for key, item in value.items() for leaf in leaves(item, (*path, key))]
    if isinstance(value, list):
        return [leaf for i, item in enumerate(value) for leaf in leaves(item, (*path, i))]
    return [(path, value)]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["model_study", "controller_study"])
def test_studies_reproduce_their_committed_results(name, capsys):
    # their figures depend on the code alone: a rerun gives the file in docs/results/ that the
    # docs quote (tests/test_docs_figures.py)
    assert load(name).main() == 0
    fresh = dict(leaves(json.loads(capsys.readouterr().out)))
    committed = dict(
        leaves(json.loads((BENCHMARKS.parent / "docs" / "results" / f"{name}.json").read_text()))
    )
    del fresh[("versions",)], committed[("versions",)]
    assert fresh.keys() == committed.keys()
    for path, value in committed.items():
        if isinstance(value, float):
            assert fresh[path] == pytest.approx(value, rel=1e-9, abs=1e-12), path
        else:
            assert fresh[path] == value, path
