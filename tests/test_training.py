"""Training, exported agents and the strict configs of the command line (quadenv.train)."""

from __future__ import annotations

import json
import os
import pickle
import time

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

from quadenv.train.agents import export_agent, load_agent, shipped_agents
from quadenv.train.cli import main
from quadenv.train.config import apply_overrides, parse_override, resolve_config_path
from quadenv.train.training import TrainConfig, algorithm_kwargs, load_train_config, train

TINY = [
    "timesteps=1024",
    "num_envs=4",
    "eval.freq=512",
    "eval.episodes=2",
    "checkpoint_freq=512",
    "progress_bar=false",
    "normalize.obs=true",  # off by default; on here, so that exporting its statistics is tested
]
TINY_ALGO = {
    "ppo": ["hyperparams={n_steps: 128, batch_size: 256, n_epochs: 1}"],
    "sac": ["hyperparams={learning_starts: 256, batch_size: 64, buffer_size: 4096}"],
    "td3": [
        "hyperparams={learning_starts: 256, batch_size: 64, buffer_size: 4096,"
        " action_noise: {type: normal, sigma: 0.1}}"
    ],
}


def tiny_config(tmp_path, algo="ppo", *extra) -> TrainConfig:
    return load_train_config(None, [f"algo={algo}", f"out={tmp_path}", *TINY, *TINY_ALGO[algo], *extra])


def flown_again(run_dir, config: TrainConfig, timesteps: int) -> tuple[np.ndarray, np.ndarray]:
    """The RMS distance from the goal [m] of each evaluation episode, and its length in steps,
    with the model checkpointed at ``timesteps`` flying the evaluation's seeds again: on a native
    vector env (env i seeded ``eval.seed + i``), scored by the benchmark from the true state
    (hover: the target; track: the reference at each step's time), where the evaluation reads its
    figure from the observation. RMS over the states after each step up to the episode's end."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from quadenv.train import benchmark as bm

    folder = run_dir / "checkpoints"
    model = PPO.load(folder / f"model_{timesteps}_steps.zip", device="cpu")
    with open(folder / f"model_vecnormalize_{timesteps}_steps.pkl", "rb") as f:
        statistics = pickle.load(f)  # the run's own file

    class Checkpointed:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return model.predict(statistics.normalize_obs(observation), deterministic=True)[0], state

    env = gym.make_vec(config.env_id, num_envs=config.eval.episodes, **config.env_kwargs)
    record = bm.run_batch(env, Checkpointed(), seed=config.eval.seed)
    env.close()
    return np.sqrt(np.nanmean(record.errors[1:] ** 2, axis=0)), record.lengths


# Configs ------------------------------------------------------------------------------------------
def test_unknown_key_names_it_and_the_valid_keys():
    with pytest.raises(ValueError, match=r"unknown train config key\(s\) \['timestep'\].*'timesteps'"):
        load_train_config(None, ["timestep=10"])
    with pytest.raises(ValueError, match=r"train config.eval.*\['episode'\].*'episodes'"):
        load_train_config(None, ["eval.episode=3"])


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("algo=a2c", "algo must be one of"),
        ("num_envs=0", "num_envs must be a positive integer"),
        ("seed=-1", "seed must be a non-negative integer"),
        ("normalize.obs=yes please", "normalize.obs must be true or false"),
        ("time_limit_s=-5", "time_limit_s must be > 0"),
        ("env_kwargs=3", "env_kwargs must be a mapping"),
    ],
)
def test_bad_values_name_the_setting(override, message):
    with pytest.raises(ValueError, match=message):
        load_train_config(None, [override])


@pytest.mark.parametrize("value", ["lin_x", "exp_3e-4", "lin_0"])
def test_a_bad_schedule_names_the_hyperparameter(value):
    config = load_train_config(None, [f"hyperparams.learning_rate={value}"])
    with pytest.raises(ValueError, match=r"hyperparams\.learning_rate must be a positive"):
        algorithm_kwargs(config, None)


def test_a_linear_schedule_decays_from_its_value_to_zero():
    kwargs = algorithm_kwargs(load_train_config(None, ["hyperparams.learning_rate=lin_3e-4"]), None)
    assert [kwargs["learning_rate"](p) for p in (1.0, 0.5, 0.0)] == pytest.approx([3e-4, 1.5e-4, 0.0])


def test_overrides_parse_yaml_values_and_nest():
    assert parse_override("hyperparams.learning_rate=1e-4") == (["hyperparams", "learning_rate"], 1e-4)
    assert parse_override("a=[1, 2]") == (["a"], [1, 2])
    assert parse_override("a=true") == (["a"], True)
    values = apply_overrides({"a": {"b": 1}}, ["a.c=2", "d.e=x"])
    assert values == {"a": {"b": 1, "c": 2}, "d": {"e": "x"}}
    with pytest.raises(ValueError, match="key=value"):
        parse_override("novalue")
    with pytest.raises(ValueError, match="a is not a mapping"):
        apply_overrides({"a": 1}, ["a.b=2"])


def test_shipped_configs_resolve_and_load():
    path = resolve_config_path("train/ppo-hover")
    assert path.name == "ppo-hover.yaml"
    config = load_train_config("train/ppo-hover")
    assert config.algo == "ppo" and config.env_id == "quadenv/Hover-v0"
    with pytest.raises(ValueError, match=r"shipped:.*train/ppo-hover"):
        resolve_config_path("train/no-such-config")


def test_every_shipped_train_config_loads():
    from quadenv.train.config import config_roots

    paths = [p for root in config_roots() for p in (root / "train").glob("*.yaml")]
    assert paths
    for path in paths:
        config = load_train_config(path)
        assert config.timesteps > 0


def test_cli_reports_config_errors(capsys):
    assert main(["train", "--set", "timestep=1"]) == 2
    assert "unknown train config key(s) ['timestep']" in capsys.readouterr().err


# Training -----------------------------------------------------------------------------------------
def test_ppo_trains_and_writes_its_run_folder(tmp_path):
    config = tiny_config(tmp_path)
    started = time.perf_counter()
    result = train(config)
    elapsed = time.perf_counter() - started
    run = result.run_dir
    for name in ("config.yaml", "environment.json", "model.zip", "vecnormalize.pkl",
                 "best_model.zip", "best_vecnormalize.pkl", "evaluations.npz", "evaluations.json",
                 "summary.json", "learning_curve.png", "agent/agent.json"):  # fmt: skip
        assert (run / name).is_file(), name
    checkpoints = sorted(p.name for p in (run / "checkpoints").glob("model_*_steps.zip"))
    assert checkpoints == ["model_1024_steps.zip", "model_512_steps.zip"]  # every 512 env steps
    summary = json.loads((run / "summary.json").read_text())
    # two rollouts of 128 steps of 4 envs, within the time this call took (rounded to 10 ms)
    assert summary["env_steps"] == summary["env_steps_this_run"] == 1024
    assert summary["stopped_by"] == "timesteps" and summary["resumed_from_steps"] is None
    assert 0.0 < summary["wall_time_s"] <= round(elapsed, 2) + 0.01
    assert summary["machine"]["cores"] == os.cpu_count()
    history = json.loads((run / "evaluations.json").read_text())
    assert [e["timesteps"] for e in history] == [512, 1024]  # eval.freq, then the end
    assert summary["last_evaluation"] == history[-1]
    # the resolved config is the run's own, as quadenv train --config takes it
    assert load_train_config(run / "config.yaml") == config


@pytest.mark.parametrize("env_id", ["quadenv/Hover-v0", "quadenv/Track-v0"])
def test_evaluations_report_the_rms_distance_from_the_goal(tmp_path, env_id):
    """The evaluation's RMS position error, read from the observation's target_error (hover) or
    position_error (track) entry, is the RMS distance from the target or from the reference at
    each step's time: the benchmark's figure from the true state when each checkpoint flies the
    evaluation's seeds again (measured: within 3.5e-9 of it, on RMS errors of 1.5-2.2 m of the
    untrained agents, which crash). One evaluation env, observations not normalised: the cases
    that the two tests below find wrong are left out."""
    config = tiny_config(tmp_path, "ppo", f"env_id={env_id}", "eval.episodes=1", "normalize.obs=false")
    result = train(config)
    history = json.loads((result.run_dir / "evaluations.json").read_text())
    assert [e["timesteps"] for e in history] == [512, 1024]
    for entry in history:
        rms, _ = flown_again(result.run_dir, config, entry["timesteps"])
        assert entry["rms_position_error_m"] == pytest.approx(rms.mean(), rel=1e-6)


def test_the_evaluation_error_of_an_env_that_outlives_env_0_is_its_own(tmp_path):
    """Two evaluation envs whose episodes end at different steps: the reported RMS error is the
    mean of each episode's own."""
    config = tiny_config(tmp_path, "ppo", "normalize.obs=false")  # two evaluation envs
    result = train(config)
    history = json.loads((result.run_dir / "evaluations.json").read_text())
    outlived = False
    for entry in history:
        rms, lengths = flown_again(result.run_dir, config, entry["timesteps"])
        outlived |= bool(lengths[1] > lengths[0])
        assert entry["rms_position_error_m"] == pytest.approx(rms.mean(), rel=1e-6)
    if not outlived:
        pytest.fail(f"env 1 never outlives env 0 here (lengths {lengths}): nothing is checked")


def test_the_evaluation_error_of_a_crash_far_from_the_goal_is_not_clipped(tmp_path):
    """With normalised observations (one evaluation env), an episode that ends far off the
    reference counts its true last error."""
    config = tiny_config(tmp_path, "ppo", "env_id=quadenv/Track-v0", "eval.episodes=1")
    result = train(config)
    history = json.loads((result.run_dir / "evaluations.json").read_text())
    for entry in history:
        rms, _ = flown_again(result.run_dir, config, entry["timesteps"])
        assert entry["rms_position_error_m"] == pytest.approx(rms.mean(), rel=1e-6)


def test_run_folder_is_not_overwritten(tmp_path):
    train(tiny_config(tmp_path))
    with pytest.raises(ValueError, match="exists"):
        train(tiny_config(tmp_path))


def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    first = train(tiny_config(tmp_path))
    done = first.summary["env_steps"]
    config = load_train_config(first.run_dir / "config.yaml", ["timesteps=2048"])
    resumed = train(config, resume=first.run_dir)
    # from the checkpoint at the first run's end (1024 steps), two more rollouts of 512
    assert done == resumed.summary["resumed_from_steps"] == 1024
    assert resumed.summary["env_steps"] == 2048 and resumed.summary["env_steps_this_run"] == 1024
    # the evaluations go on from the checkpoint's
    history = json.loads((first.run_dir / "evaluations.json").read_text())
    assert [e["timesteps"] for e in history] == [512, 1024, 1536, 2048]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train(tmp_path, algo):
    result = train(tiny_config(tmp_path, algo))
    agent = load_agent(result.run_dir)
    assert agent.algo == algo
    obs = np.zeros((3, 18), dtype=np.float32)
    action, _ = agent.predict(obs)
    assert action.shape == (3, 4) and np.all(np.abs(action) <= 1.0)


def test_exported_agent_acts_exactly_as_the_trained_model(tmp_path):
    result = train(tiny_config(tmp_path))
    model, venv = result.model, result.model.get_vec_normalize_env()
    agent_dir = export_agent(model, venv, tmp_path / "exported", env_id="quadenv/Hover-v0",
                             env_kwargs={})  # fmt: skip
    agent = load_agent(agent_dir)
    rng = np.random.default_rng(0)
    obs = rng.normal(scale=2.0, size=(64, 18)).astype(np.float32)
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    got, _ = agent.predict(obs)
    np.testing.assert_array_equal(got, expected)
    single, _ = agent.predict(obs[0])  # torch's sums in a batch of one round differently
    np.testing.assert_array_equal(
        single, model.predict(venv.normalize_obs(obs[0]), deterministic=True)[0]
    )
    # the trusted path (SB3 zip and pickle) gives the same actions
    from_zip = load_agent(result.run_dir / "model.zip")
    np.testing.assert_array_equal(from_zip.predict(obs)[0], expected)


def test_agent_files_are_plain_data(tmp_path):
    result = train(tiny_config(tmp_path))
    folder = result.run_dir / "agent"
    settings = json.loads((folder / "agent.json").read_text())  # strict JSON: no Infinity
    assert "Infinity" not in (folder / "agent.json").read_text()
    assert settings["policy_class"] == "ActorCriticPolicy"
    with np.load(folder / "normalization.npz", allow_pickle=False) as stats:
        assert stats["mean"].shape == (18,)
    settings["policy_class"] = "os.system"
    (folder / "agent.json").write_text(json.dumps(settings))
    with pytest.raises(ValueError, match="unknown policy_class"):
        load_agent(folder)


def test_load_agent_errors():
    with pytest.raises(ValueError, match="not a shipped agent"):
        load_agent("no-such-agent")


def test_shipped_agents_load_and_act():
    import gymnasium as gym

    agents = shipped_agents()
    assert agents, "no shipped agent found"  # else the loop below checks nothing
    for name in agents:
        agent = load_agent(name)
        assert agent.name == name
        env = gym.make(agent.env_id, **agent.env_kwargs)
        obs, _ = env.reset(seed=0)
        action, _ = agent.predict(obs)
        assert action.shape == (4,) and env.action_space.contains(action.astype(np.float32))


def test_eval_runs_the_benchmark_for_its_policies(tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["eval", "cascade", "--suite", "hover", "--episodes", "2", "--out", str(out)]) == 0
    results = json.loads((out / "benchmark.json").read_text())
    assert list(results["suites"]) == ["hover"]
    assert results["suites"]["hover"]["policies"]["cascade"]["episodes"] == 2
    assert main(["eval", "no-such-policy", "--out", str(out)]) == 2
    assert "no-such-policy" in capsys.readouterr().err
