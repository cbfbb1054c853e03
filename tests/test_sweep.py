"""quadenv sweep (quadenv.train.sweep): its config, the training hook it reports through, and tiny
sweeps on a local Ray (skipped without the sweep extra) and on a two-node Ray cluster on loopback."""

from __future__ import annotations

import importlib.util
import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from quadenv.train.cli import main
from quadenv.train.sweep import (
    SweepConfig,
    check_trial_configs,
    load_sweep_config,
    mean_interval,
    trial_overrides,
)
from quadenv.train.training import load_train_config, train

HAS_RAY = all(importlib.util.find_spec(m) is not None for m in ("ray", "optuna"))
needs_ray = pytest.mark.skipif(not HAS_RAY, reason="needs the sweep extra (ray[tune], optuna)")

TINY = [
    "timesteps=1024",
    "num_envs=4",
    "eval.freq=512",
    "eval.episodes=2",
    "checkpoint_freq=0",
    "progress_bar=false",
    "hyperparams.n_steps=128",
    "hyperparams.batch_size=256",
    "hyperparams.n_epochs=1",
]
SPACE = {
    "hyperparams.learning_rate": {"loguniform": [1.0e-4, 1.0e-3], "template": "lin_{}"},
    "env_kwargs.reward.alive": {"uniform": [0.25, 1.0]},
}


def write_sweep(path: Path, **values) -> Path:
    import yaml

    config = {"base": "train/ppo-hover-plain", "overrides": TINY, "space": SPACE, "num_samples": 2,
              "out": str(path.parent / "sweeps"), "name": "tiny", **values}  # fmt: skip
    path.write_text(yaml.safe_dump(config))
    return path


# Config -----------------------------------------------------------------------------------------
def test_shipped_sweep_configs_load_and_their_keys_exist():
    for name in ("sweep/ppo-hover", "sweep/ppo-hover-seeds"):
        config = load_sweep_config(name)
        check_trial_configs(config)  # every searched key is a training setting
    seeds = load_sweep_config("sweep/ppo-hover-seeds")
    assert seeds.space == {"seed": {"grid": [0, 1, 2, 3, 4]}} and seeds.scheduler == "fifo"
    assert load_sweep_config("sweep/ppo-hover").mode == "min"


def test_unknown_keys_and_bad_spaces_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"unknown sweep config key\(s\) \['num_sample'\]"):
        load_sweep_config(None, ["num_sample=3"])
    with pytest.raises(ValueError, match=r"space.seed must name one distribution"):
        SweepConfig(space={"seed": {"normal": [0, 1]}})
    with pytest.raises(ValueError, match=r"space.x.uniform must be \[low, high\]"):
        SweepConfig(space={"x": {"uniform": [1.0, 0.5]}})
    with pytest.raises(ValueError, match="needs searcher: random"):
        SweepConfig(space={"seed": {"grid": [0, 1]}})
    with pytest.raises(ValueError, match="metric must be one of"):
        SweepConfig(metric="rms")
    bad = SweepConfig(space={"hyperparms.gamma": {"uniform": [0.9, 0.99]}})
    with pytest.raises(
        ValueError, match=r"space.hyperparms.gamma: unknown train config key.*hyperparms"
    ):
        check_trial_configs(bad)
    with pytest.raises(ValueError, match=r"eval\.freq must be > 0"):
        check_trial_configs(SweepConfig(overrides=("eval.freq=0",)))
    path = write_sweep(tmp_path / "bad.yaml", schedular="asha")
    assert main(["sweep", "--config", str(path)]) == 2


def test_set_reaches_a_dotted_space_key():
    config = load_sweep_config("sweep/ppo-hover", ["space.hyperparams.n_epochs={choice: [7]}"])
    assert config.space["hyperparams.n_epochs"] == {"choice": [7]}
    assert "hyperparams" not in config.space and "hyperparams.learning_rate" in config.space


def test_trial_overrides_round_trip_through_the_training_config():
    config = SweepConfig(overrides=tuple(TINY), space=SPACE)
    overrides = trial_overrides(
        config, {"hyperparams.learning_rate": 2e-4, "env_kwargs.reward.alive": 0.5}
    )
    train_config = load_train_config("train/ppo-hover-plain", overrides)
    assert train_config.hyperparams["learning_rate"] == "lin_0.0002"
    assert train_config.env_kwargs["reward"] == {"alive": 0.5}
    assert train_config.timesteps == 1024


def test_missing_extra_names_it(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    assert main(["sweep", "--config", "sweep/ppo-hover"]) == 2
    error = capsys.readouterr().err
    assert "pip install 'quadenv[sweep]'" in error and "ray" in error


def test_mean_interval_is_student_t():
    stats = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.776 * (2.5**0.5) / 5**0.5  # t(0.975, 4 dof)
    assert stats["mean"] == 3.0 and stats["n"] == 5
    assert stats["ci95_low"] == pytest.approx(3.0 - half) and stats["ci95_high"] == pytest.approx(
        3.0 + half
    )
    assert mean_interval([0.3])["ci95_low"] is None


def test_train_calls_on_evaluation_with_each_entry(tmp_path):
    entries = []
    config = load_train_config(None, [f"out={tmp_path}", *TINY])
    result = train(config, on_evaluation=entries.append)
    history = json.loads((result.run_dir / "evaluations.json").read_text())
    assert entries == history and [e["timesteps"] for e in entries] == [512, 1024]


# Sweeps on Ray ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """A two-trial sweep (Optuna, ASHA) run to the end through the command line."""
    if not HAS_RAY:
        pytest.skip("needs the sweep extra (ray[tune], optuna)")
    path = write_sweep(tmp_path_factory.mktemp("sweep") / "tiny.yaml")
    assert main(["sweep", "--config", str(path)]) == 0
    return path, load_sweep_config(path).folder


@needs_ray
def test_two_trial_sweep_writes_its_outputs(tiny_sweep):
    _, folder = tiny_sweep
    results = json.loads((folder / "results.json").read_text())
    assert [t["rank"] for t in results["trials"]] == [1, 2]
    finals = [t["final"] for t in results["trials"]]
    assert finals == sorted(finals)  # ranked by RMS error, smallest first
    for trial in results["trials"]:
        assert set(trial["params"]) == set(SPACE)
        assert [e["timesteps"] for e in trial["history"]] == [512, 1024]
        run = Path(trial["run_dir"])
        assert (run / "summary.json").is_file() and (run / "agent").is_dir()
        assert (
            json.loads((run / "evaluations.json").read_text())[-1]["rms_position_error_m"]
            == trial["final"]
        )
    for name in ("results.md", "best_config.yaml", "metric_curves.png", "metric_vs_parameters.png"):
        assert (folder / name).is_file(), name
    assert results["trials"][0]["trial_id"] in (folder / "results.md").read_text()


@needs_ray
def test_best_config_trains_as_it_is(tiny_sweep, tmp_path):
    _, folder = tiny_sweep
    best = json.loads((folder / "results.json").read_text())["trials"][0]
    config = load_train_config(folder / "best_config.yaml")
    assert config.hyperparams["learning_rate"] == f"lin_{best['params']['hyperparams.learning_rate']}"
    assert config.env_kwargs["reward"]["alive"] == best["params"]["env_kwargs.reward.alive"]
    args = ["train", "--config", str(folder / "best_config.yaml"), "--set", f"out={tmp_path}", "--quiet"]
    assert main(args) == 0
    assert (tmp_path / config.run_name / "summary.json").is_file()


@needs_ray
def test_resume_keeps_finished_trials(tiny_sweep):
    path, folder = tiny_sweep
    summaries = sorted((folder / "trials").glob("*/summary.json"))
    stamps = [p.stat().st_mtime_ns for p in summaries]
    # --set changes nothing of a resumed sweep: it goes on as its sweep.yaml says
    assert main(["sweep", "--config", str(path), "--resume", "--set", "num_samples=5"]) == 0
    assert sorted((folder / "trials").glob("*/summary.json")) == summaries
    assert [p.stat().st_mtime_ns for p in summaries] == stamps
    results = json.loads((folder / "results.json").read_text())
    assert [t["status"] for t in results["trials"]] == ["completed", "completed"]
    assert main(["sweep", "--config", str(path)]) == 2  # the folder exists: no silent overwrite


@needs_ray
def test_seed_grid_reports_mean_and_interval(tmp_path, monkeypatch):
    # a base of one's own, by a path relative to here: trials run in folders (and on machines) of
    # their own, so they get its contents
    monkeypatch.chdir(tmp_path)
    Path("mine.yaml").write_text("env_kwargs: {action_mode: thrust_rates}\n")
    path = write_sweep(tmp_path / "seeds.yaml", base="mine.yaml", space={"seed": {"grid": [0, 1]}},
                       num_samples=1, searcher="random", scheduler="fifo", name="seeds")  # fmt: skip
    assert main(["sweep", "--config", str(path)]) == 0
    run = Path(
        json.loads((load_sweep_config(path).folder / "results.json").read_text())["trials"][0]["run_dir"]
    )
    assert load_train_config(run / "config.yaml").env_kwargs == {"action_mode": "thrust_rates"}
    results = json.loads((load_sweep_config(path).folder / "results.json").read_text())
    assert sorted(t["params"]["seed"] for t in results["trials"]) == [0, 1]
    (group,) = results["seeds"]
    assert sorted(group["seeds"]) == [0, 1] and group["n"] == 2
    expected = mean_interval([t["final"] for t in results["trials"]])
    assert group["mean"] == pytest.approx(expected["mean"])
    assert group["ci95_low"] == pytest.approx(expected["ci95_low"])
    assert group["ci95_low"] < group["mean"] < group["ci95_high"]
    assert "95 % interval" in (load_sweep_config(path).folder / "results.md").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop_processes_of(folder: str) -> None:
    """SIGTERM, then SIGKILL, the processes whose command line names ``folder`` (the Ray nodes
    started with it as their temp dir: GCS, raylets and their helpers), by PID."""
    import os
    import signal
    import time

    def pids() -> list[int]:
        found = []
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit() and int(entry.name) != os.getpid():
                try:
                    if folder in (entry / "cmdline").read_bytes().decode(errors="replace"):
                        found.append(int(entry.name))
                except OSError:
                    pass
        return found

    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 10
        while pids() and time.monotonic() < deadline:
            time.sleep(0.2)


@needs_ray
@pytest.mark.slow
def test_sweep_on_a_two_node_cluster_by_address(tmp_path):
    import shutil
    import tempfile

    ray = str(Path(sys.executable).parent / "ray")
    port = _free_port()
    address = f"127.0.0.1:{port}"
    temp = tempfile.mkdtemp(prefix="qray", dir="/tmp")  # short: Ray's sockets live under it
    node = ["--num-cpus=1", "--node-ip-address=127.0.0.1", "--disable-usage-stats"]
    try:
        head = [
            ray,
            "start",
            "--head",
            f"--port={port}",
            f"--temp-dir={temp}",
            "--include-dashboard=false",
        ]
        subprocess.run(head + node, check=True, capture_output=True, timeout=120)
        subprocess.run([ray, "start", f"--address={address}", *node], check=True, capture_output=True,
                       timeout=120)  # fmt: skip
        path = write_sweep(tmp_path / "cluster.yaml", name="cluster")
        assert main(["sweep", "--config", str(path), "--address", address]) == 0
        results = json.loads((load_sweep_config(path).folder / "results.json").read_text())
        assert [t["status"] for t in results["trials"]] == ["completed", "completed"]
    finally:
        _stop_processes_of(temp)
        shutil.rmtree(temp, ignore_errors=True)


@needs_ray
@pytest.mark.slow
def test_interrupted_sweep_resumes_without_rerunning_finished_trials(tmp_path):
    import signal
    import time

    path = write_sweep(tmp_path / "long.yaml", num_samples=3, max_concurrent_trials=1, name="cut")
    folder = load_sweep_config(path).folder
    command = [sys.executable, "-m", "quadenv.train.cli", "sweep", "--config", str(path)]
    sweep = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # one trial at a time: once the second has begun, Tune holds the first as finished
        deadline = time.monotonic() + 240
        while len(list((folder / "trials").glob("*"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        finished = {
            p.parent.name: p.stat().st_mtime_ns for p in (folder / "trials").glob("*/summary.json")
        }
        sweep.send_signal(signal.SIGINT)  # Tune saves its state and stops, as on Ctrl-C
        sweep.wait(timeout=120)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert len(finished) == 1
    assert len(list((folder / "trials").glob("*/summary.json"))) < 3  # it did stop before the end
    assert main(["sweep", "--config", str(path), "--resume"]) == 0
    after = {p.parent.name: p.stat().st_mtime_ns for p in (folder / "trials").glob("*/summary.json")}
    assert len(after) == 3 and all(after[name] == stamp for name, stamp in finished.items())
    results = json.loads((folder / "results.json").read_text())
    assert len(results["trials"]) == 3
