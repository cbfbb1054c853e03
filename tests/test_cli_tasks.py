"""A task of one's own through the command line: ``quadenv train|eval|benchmark --import MODULE``
trains, evaluates and benchmarks the land-on-pad example (docs/examples/land_on_pad.py) and a task
of the tests' own (tests/data/reach_task.py), each by its declared evaluation, with ``random`` and
the task's reference policy; a distribution's ``quadenv.tasks`` entry point brings a task in
without ``--import``.

Each command runs as a user runs it: the ``quadenv`` script, in the folder of the task's module,
one numba cache for the module's commands (the first compiles the task's step, the others load
it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS = {  # module -> (its folder, its env id, its suites, its reference policy)
    "land_on_pad": (
        ROOT / "docs" / "examples",
        "landing/LandOnPad-v0",
        ("land", "land_wind"),
        "tracker",
    ),
    "reach_task": (ROOT / "tests" / "data", "tests/Reach-v0", ("reach", "reach_far"), "cascade"),
}


def quadenv_command() -> list[str]:
    script = Path(sys.executable).parent / "quadenv"
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadenv.train.cli"]


def quadenv(args, cwd, cache, extra_path=None, check=True) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("PYTHONPATH", None)
    if extra_path is not None:
        env["PYTHONPATH"] = str(extra_path)
    done = subprocess.run(
        [*quadenv_command(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=1500
    )
    if check and done.returncode != 0:
        raise AssertionError(
            f"quadenv {' '.join(args)}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
        )
    return done


def test_import_names_the_module_it_cannot_find(tmp_path):
    done = quadenv(
        ["benchmark", "--import", "no_such_task_module"], tmp_path, tmp_path / "numba", check=False
    )
    assert done.returncode == 2
    assert "--import no_such_task_module: no module 'no_such_task_module'" in done.stderr


@pytest.mark.parametrize("module", list(TASKS))
def test_an_imported_task_s_suites_join_the_defaults(module, tmp_path):
    """``--import`` registers the task, and its declared suites are the benchmark's: a suite
    that is none of them is refused with every known one listed (nothing compiles)."""
    folder, _, suites, _ = TASKS[module]
    done = quadenv(
        ["benchmark", "--import", module, "--suite", "nowhere"], folder, tmp_path / "numba", check=False
    )
    assert done.returncode == 2 and "unknown suite(s) ['nowhere']" in done.stderr
    for suite in (*suites, "hover", "track_wind"):
        assert f"'{suite}'" in done.stderr


def test_an_entry_point_brings_the_task_in(tmp_path):
    """A distribution whose ``quadenv.tasks`` entry point names the module's register function:
    its suites are known without ``--import``."""
    site = tmp_path / "site"
    info = site / "reach_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: reach-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[quadenv.tasks]\nreach = reach_task:register\n")
    shutil.copy(ROOT / "tests" / "data" / "reach_task.py", site / "reach_task.py")
    done = quadenv(["benchmark", "--suite", "nowhere"], tmp_path, tmp_path / "numba", site, check=False)
    assert done.returncode == 2 and "'reach'" in done.stderr and "'reach_far'" in done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("module", list(TASKS))
def test_train_eval_and_benchmark_a_task_of_one_s_own(module, tmp_path):
    pytest.importorskip("stable_baselines3")
    folder, env_id, suites, reference = TASKS[module]
    cache, runs = tmp_path / "numba", tmp_path / "runs"
    train = quadenv(
        ["train", "--import", module, "--quiet", "--set", f"env_id={env_id}",
         "--set", "timesteps=4096", "--set", "num_envs=8", "--set", "hyperparams.n_steps=256",
         "--set", "eval.freq=2048", "--set", "eval.episodes=4", "--set", "checkpoint_freq=0",
         "--set", f"out={runs}", "--set", "name=mine"],
        folder, cache,
    )  # fmt: skip
    print(train.stdout, train.stderr)
    assert "quadenv: compiling its step of" in train.stderr  # the first compile, announced
    run = runs / "mine"
    assert (run / "agent" / "agent.json").is_file()
    history = json.loads((run / "evaluations.json").read_text())
    assert [e["timesteps"] for e in history] == [2048, 4096]
    assert all(len(e["headline_score"]) == 2 for e in history)  # by the task's headline metric
    assert "completion_time_s" in history[-1]  # the task's time metric: success by reason

    args = ["eval", str(run), "--import", module, "--episodes", "3", "--out", str(tmp_path / "eval")]
    evaluated = quadenv([*args, "--set", "plots=false"], folder, cache)
    print(evaluated.stdout)
    assert "compiling" not in evaluated.stderr  # cached by the training's process
    results = json.loads((tmp_path / "eval" / "benchmark.json").read_text())
    assert tuple(results["suites"]) == suites
    for suite in results["suites"].values():
        assert suite["headline"] == "completion_time" and suite["task"] != "hover"
        assert suite["policies"]["mine"]["episodes"] == 3

    out = tmp_path / "bench"
    args = ["benchmark", "--import", module, "--suite", suites[0], "--policy", "random"]
    args += ["--policy", "reference", "--episodes", "4", "--out", str(out)]
    bench = quadenv(args, folder, cache)
    print(bench.stdout)
    results = json.loads((out / "benchmark.json").read_text())
    ran = results["suites"][suites[0]]["policies"]
    assert set(ran) == {"random", "reference"} and not any("skipped" in m for m in ran.values())
    assert ran["reference"]["resolved"] == reference
    assert ran["random"]["crash_rate"] >= 0.5 and ran["reference"]["success_rate"] == 1.0
    assert f"reference ({reference})" in bench.stdout
    assert (out / f"trajectory_{suites[0]}.png").is_file()


MAKE_ONLY = """
import gymnasium as gym
import reach_task  # registers tests/Reach-v0
env = gym.make_vec("tests/Reach-v0", num_envs=2, num_threads=1)
"""
FIRST_STEP = (
    MAKE_ONLY
    + """
env.reset(seed=0)
env.step(env.action_space.sample())
"""
)


def test_a_task_s_first_compile_is_announced_again_when_its_source_changes(tmp_path):
    """The notice speaks where numba's cache holds no fresh step of the task: at the first
    process, not at the next one (cached), and again after an edit of the task's file, whose
    cached step is then stale (the cache is keyed by the file's contents)."""
    folder, cache = tmp_path / "task", tmp_path / "numba"
    folder.mkdir()
    shutil.copy(ROOT / "tests" / "data" / "reach_task.py", folder / "reach_task.py")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(folder)}

    def first_step(script: str = FIRST_STEP) -> str:
        done = subprocess.run([sys.executable, "-c", script], cwd=folder, env=env,
                              capture_output=True, text=True, timeout=600)  # fmt: skip
        assert done.returncode == 0, done.stderr
        return done.stderr

    notice = "quadenv: compiling its step of reach_task.ReachTask"
    assert notice in first_step()
    assert "compiling" not in first_step()  # the same source: the cached step
    with open(folder / "reach_task.py", "a") as file:
        file.write("\n# an edit: the file's contents change, so the cached step is stale\n")
    # the notice comes as the env is made, before anything compiles: no step is needed to see it
    assert notice in first_step(MAKE_ONLY)
