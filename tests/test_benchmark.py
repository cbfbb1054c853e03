"""``quadenv benchmark``: its outputs, its metrics on facts, its config and its command line."""

from __future__ import annotations

import dataclasses
import functools
import json
import os

import numpy as np
import pytest

from quadenv.envs import task_class
from quadenv.tasks import HoverTask
from quadenv.train import benchmark as bm
from quadenv.train.agents import shipped_agents
from quadenv.train.cli import main
from quadenv.train.machine import cpu_name
from quadenv.train.policies import BASELINES, one_torch_thread, resolve, resolve_all

PNG = b"\x89PNG\r\n\x1a\n"
PLOTS = ("trajectory_hover", "trajectory_checkpoint_L", "ratio_rms_error", "ratio_time", "ratio_effort",
         "success_rate", "crash_rate")  # fmt: skip


class StandInAgent:
    """A trained agent's interface (name, env_id, env_kwargs, batched predict) around the cascade,
    built for the interface it says it was trained with (rates actions, last action observed),
    trained in a wind that the benchmark must not apply (the suites set the disturbances)."""

    def __init__(self) -> None:
        import gymnasium as gym

        from quadenv.baselines import HoverCascadePolicy

        self.name = "stand_in"
        self.env_id = "quadenv/Hover-v0"
        self.env_kwargs = {"action_mode": "thrust_rates", "include_last_action": True,
                           "disturbances": {"wind_velocity": [3.0, 0.0, 0.0]}}  # fmt: skip

        env = gym.make(self.env_id, **self.env_kwargs)
        self._policy = HoverCascadePolicy(env)  # acts on the 22 entries of this interface only
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        assert deterministic
        self.calls += 1
        return self._policy.predict(observation, state, episode_start)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """A 3-episode benchmark of three baselines and a stand-in agent on hover and checkpoint L."""
    out = tmp_path_factory.mktemp("benchmark")
    config = bm.load_benchmark_config(
        "benchmark/quick", [f"out={out}", "suite_names=[hover, checkpoint_L]"]
    )
    agent = StandInAgent()
    results = bm.run_benchmark(
        config, ["random", "pd_stabiliser", "cascade", agent], log=lambda *a: None
    )
    return out, results, agent


def test_writes_every_output(quick_run):
    out, results, _ = quick_run
    md = (out / "benchmark.md").read_text()
    assert "### hover" in md and "### checkpoint_L" in md
    for name in PLOTS:
        assert (out / f"{name}.png").read_bytes()[:8] == PNG, name
    data = json.loads((out / "benchmark.json").read_text())
    assert data["seeds"] == [100000, 100001, 100002]
    assert data["config"]["episodes"] == 3
    assert data["versions"]["numpy"] == np.__version__
    assert data["machine"]["cores"] == os.cpu_count() and data["machine"]["cpu"] == cpu_name()
    cascade = data["suites"]["hover"]["policies"]["cascade"]
    for key in ("success_rate", "crash_rate", "crash_reasons", "return_mean", "return_std",
                "rms_error_mean", "final_error_mean", "settling_time_mean", "effort_mean",
                "env_steps", "wall_s", "per_episode"):  # fmt: skip
        assert key in cascade, key
    assert "completion_time_mean" in data["suites"]["checkpoint_L"]["policies"]["cascade"]
    # three envs through the 1000-step episode for each policy but random, whose batch ends with
    # its last crash
    hover = data["suites"]["hover"]
    random_steps = max(hover["policies"]["random"]["per_episode"]["length"])
    assert hover["env_steps"] == 3 * (3 * 1000 + random_steps) and hover["wall_s"] > 0


def test_metrics_are_right_on_facts(quick_run):
    _, results, _ = quick_run
    hover = results["suites"]["hover"]["policies"]
    cascade, stabiliser, random = hover["cascade"], hover["pd_stabiliser"], hover["random"]
    assert cascade["crash_rate"] == 0.0 and cascade["success_rate"] == 1.0
    assert cascade["rms_error_mean"] < stabiliser["rms_error_mean"]
    assert cascade["final_error_mean"] < 0.01 and 0.0 < cascade["settling_time_mean"] < 10.0
    assert random["crash_rate"] == 1.0 and random["success_rate"] == 0.0
    assert sum(random["crash_reasons"].values()) == 3
    assert max(random["per_episode"]["length"]) < 300  # random actions crash within 3 s
    assert random["effort_mean"] > 10 * cascade["effort_mean"]
    assert cascade["env_steps"] == 3 * 1000  # one batch of 3 envs over the 1000-step episode
    course = results["suites"]["checkpoint_L"]["policies"]["cascade"]
    assert course["success_rate"] == 1.0
    assert course["final_error_mean"] <= 0.2 + 1e-9  # within the reach radius of the last one
    assert 0.0 < course["completion_time_mean"] < 20.0


def test_agent_runs_with_its_interface_and_is_skipped_elsewhere(quick_run):
    out, results, agent = quick_run
    assert agent.calls == 1000  # once per batch step of the hover suite's 1000-step episodes
    hover = results["suites"]["hover"]["policies"]["stand_in"]
    cascade = results["suites"]["hover"]["policies"]["cascade"]
    # the cascade through the rates interface, in no wind, flies as the cascade does: 0.3427 m
    # RMS against the cascade's 0.3427 m on these 3 seeds, within 2e-4 of it on six sets of 3
    # seeds (100000-100014, 200000-200002); in its training wind of 3 m/s it gives 0.426 m
    assert hover["crash_rate"] == 0.0
    assert hover["rms_error_mean"] == pytest.approx(cascade["rms_error_mean"], rel=1e-3)
    assert "skipped" in results["suites"]["checkpoint_L"]["policies"]["stand_in"]
    table = (out / "benchmark.md").read_text().split("### checkpoint_L")[1]
    assert "| stand_in | skipped: applies to ['quadenv/Hover-v0'], not quadenv/Checkpoint-v0 |" in table
    assert results["policies"]["stand_in"]["env_kwargs"] == {
        "action_mode": "thrust_rates",
        "include_last_action": True,
    }
    assert list(results["policies"]["stand_in"]["ignored_env_kwargs"]) == ["disturbances"]


def test_episode_start_and_first_episodes_only():
    """episode_start is True where an observation begins an episode (the first, and the one
    after each NEXT_STEP autoreset); only first episodes are scored."""
    import gymnasium as gym

    class Recorder:
        def __init__(self, env):
            self.inner = resolve_all(["random"])[0].build(env, None, 0)
            self.starts = []

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            self.starts.append(np.array(episode_start))
            return self.inner.predict(observation)

    env = gym.make_vec("quadenv/Hover-v0", num_envs=4)
    done = []
    step = env.step

    def recording_step(action):
        result = step(action)
        done.append(result[2] | result[3])
        return result

    env.step = recording_step
    policy = Recorder(env)
    record = bm.run_batch(env, policy, seed=7)
    starts = policy.starts
    assert starts[0].all() and not starts[1].any()
    for c in range(2, len(starts)):
        assert (starts[c] == done[c - 2]).all()
    assert any(s.any() for s in starts[1:])  # some env started its second episode
    assert record.batch_steps == len(done) == record.lengths.max()
    assert all(r in ("tilt", "out_of_bounds") for r in record.reasons)


def test_metric_definitions_on_a_made_up_record():
    dt, n_steps = 0.01, 300
    errors = np.full((n_steps + 1, 2), 0.5)
    errors[151:, 0] = 0.05  # env 0 inside 0.1 m from step 151 on: settles at 1.51 s
    errors[250:, 1] = np.nan  # env 1 crashed at step 249
    record = bm.EpisodeRecord(
        returns=np.array([10.0, 2.0]), lengths=np.array([300, 249]), reasons=["truncated", "tilt"],
        errors=errors, effort=np.array([1.0, 3.0]), positions=np.zeros((n_steps + 1, 1, 3)),
        goals=np.zeros((2, 1, 3)), evaluation=HoverTask.evaluation, batch_steps=300, wall_s=0.1,
    )  # fmt: skip
    m = bm.episode_metrics(record, dt=dt, time_limit=300, radius=0.1, window=1.0)
    assert m["success_rate"] == 0.5 and m["crash_rate"] == 0.5 and m["crash_reasons"] == {"tilt": 1}
    assert m["settling_time_mean"] == pytest.approx(1.51) and m["settling_time_count"] == 1
    rms0 = np.sqrt((150 * 0.25 + 150 * 0.0025) / 300)
    assert m["per_episode"]["rms_error"] == pytest.approx([rms0, 0.5])
    assert m["per_episode"]["final_error"] == pytest.approx([0.05, 0.5])
    assert m["return_mean"] == 6.0 and m["return_std"] == 4.0
    assert m["env_steps"] == 600
    errors[250, 0] = 0.2  # out of the radius within the last second: no success
    m = bm.episode_metrics(record, dt=dt, time_limit=300, radius=0.1, window=1.0)
    assert m["success_rate"] == 0.0 and m["settling_time_mean"] == pytest.approx(2.51)


def test_default_yaml_is_the_default_config():
    assert bm.load_benchmark_config("benchmark/default") == bm.BenchmarkConfig()
    quick = bm.load_benchmark_config("benchmark/quick")
    assert quick.episodes == 3 and quick.suites == bm.BenchmarkConfig().suites


def test_overrides_change_only_what_they_name():
    config = bm.load_benchmark_config(
        None,
        ["suites.hover_wind.kwargs.disturbances.gust_std=1.0", "suites.hover_light=null",
         "suites.mine.kwargs.target=[0, 0, 2]", "policies=[cascade]"],
    )  # fmt: skip
    wind = config.suites["hover_wind"].kwargs["disturbances"]
    assert wind["gust_std"] == 1.0 and wind["wind_velocity"] == [1.0, 0.5, 0.0]
    assert "hover_light" not in config.suites and "hover" in config.suites
    assert config.suites["mine"] == bm.SuiteConfig("quadenv/Hover-v0", {"target": [0, 0, 2]})
    assert config.policies == ("cascade",)
    assert dataclasses.replace(config, episodes=5).suites == config.suites


@pytest.mark.parametrize(
    ("override", "named", "valid"),
    [
        ("episode=3", "episode", "episodes"),
        ("suites.hover.kwarg={}", "kwarg", "vehicle"),
        ("suites.hover_heavy.vehicle.mass=1.2", "mass", "Ax"),
        ("suites.hover_heavy.vehicle.Ixx=1.2", "Ixx", "action mapping"),
        ("suite_names=[hover, nowhere]", "nowhere", "checkpoint_L"),
    ],
)
def test_config_errors_name_the_key_and_the_valid_ones(override, named, valid):
    with pytest.raises(ValueError, match=named) as error:
        bm.load_benchmark_config(None, [override])
    assert valid in str(error.value)


def test_cli_reports_config_errors(capsys):
    assert main(["benchmark", "--set", "episode=3"]) == 2
    err = capsys.readouterr().err
    assert "quadenv benchmark: error:" in err and "'episode'" in err and "episodes" in err


def test_cli_unknown_policy(capsys, tmp_path):
    assert main(["benchmark", "--policy", "nobody", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown policy 'nobody'" in err and "cascade" in err


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["benchmark", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for option in ("--config", "--set", "--out", "--episodes", "--policy"):
        assert option in out


@pytest.mark.slow
def test_cli_quick_config_runs_every_suite(tmp_path, capsys):
    assert main(["benchmark", "--config", "benchmark/quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "benchmark.json").read_text())
    assert list(data["suites"]) == list(bm.default_suites())
    for name, suite in data["suites"].items():
        baseline = "track_pd" if suite["task"] == "TrackTask" else "cascade"  # each task's own
        assert suite["policies"][baseline]["crash_rate"] == 0.0, name
        assert (tmp_path / f"trajectory_{name}.png").is_file()
    out = capsys.readouterr().out
    assert "### checkpoint_wind" in out and "### track_wind" in out


@pytest.mark.slow
def test_an_exported_agent_goes_through_load_agent(tmp_path):
    """A real (untrained) PPO agent, exported and loaded by path: benchmarked on its own task
    with its interface only, on one torch thread, and skipped on the other."""
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO

    from quadenv.train.agents import export_agent
    from quadenv.train.sb3_vec_env import QuadSB3VecEnv

    kwargs = {"action_mode": "thrust_rates", "include_last_action": True, "reward": {"crash": 1.0}}
    model = PPO("MlpPolicy", QuadSB3VecEnv("quadenv/Hover-v0", num_envs=2, seed=0, **kwargs), n_steps=8)
    path = export_agent(model, None, tmp_path / "ppo", env_id="quadenv/Hover-v0", env_kwargs=kwargs)
    threads = torch.get_num_threads()
    config = bm.load_benchmark_config(
        "benchmark/quick",
        [f"out={tmp_path / 'out'}", "suite_names=[hover, checkpoint_L]", "plots=false"],
    )
    results = bm.run_benchmark(config, [str(path)], log=lambda *a: None)
    assert torch.get_num_threads() == threads
    assert results["policies"]["ppo"]["ignored_env_kwargs"] == {"reward": {"crash": 1.0}}
    assert results["suites"]["hover"]["policies"]["ppo"]["episodes"] == 3
    assert "skipped" in results["suites"]["checkpoint_L"]["policies"]["ppo"]


def test_same_seeds_same_starts_same_numbers():
    import gymnasium as gym

    def run(name, layout="random"):
        env = gym.make_vec("quadenv/Checkpoint-v0", num_envs=3, layout=layout)
        return bm.run_batch(env, resolve_all([name])[0].build(env, None, 100000), seed=100000)

    cascade, again, random = run("cascade"), run("cascade"), run("random")
    assert np.array_equal(cascade.returns, again.returns)
    assert np.array_equal(cascade.errors[0], random.errors[0])  # the same starts
    assert np.array_equal(cascade.goals, random.goals)  # the same random courses
    assert len({tuple(g.ravel()) for g in cascade.goals}) == 3  # one course per seed
    assert np.array_equal(random.returns, run("random").returns)  # seeded random actions


def test_agents_stands_for_every_shipped_agent(monkeypatch):
    from quadenv.train import agents

    loaded = {name: StandInAgent() for name in ("b_agent", "a_agent")}
    for name, agent in loaded.items():
        agent.name = name
    monkeypatch.setattr(agents, "shipped_agents", lambda: {name: f"/shipped/{name}" for name in loaded})
    monkeypatch.setattr(agents, "load_agent", lambda name: loaded[name])
    sources = resolve_all(["cascade", "agents", "a_agent"])
    assert [s.name for s in sources] == ["cascade", "a_agent", "b_agent"]
    assert [s.kind for s in sources] == ["baseline", "agent", "agent"]
    assert sources[1].tasks == ("quadenv/Hover-v0",) and sources[1].build(None) is loaded["a_agent"]


def test_a_suite_is_scored_by_its_task_s_declared_evaluation():
    import types

    import gymnasium as gym

    from quadenv.tasks import CheckpointTask, HoverTask, TrackTask

    for env_id, task in (("quadenv/Hover-v0", HoverTask), ("quadenv/Checkpoint-v0", CheckpointTask),
                         ("quadenv/Track-v0", TrackTask)):  # fmt: skip
        env = gym.make_vec(env_id, num_envs=2)
        assert bm.suite_evaluation(env) is task.evaluation
        env.close()
    with pytest.raises(ValueError, match="object declares none"):
        bm.suite_evaluation(types.SimpleNamespace(task=object(), evaluation=None))
    # the default suites are the tasks' declared ones, under the ids they are registered as
    suites = bm.default_suites()
    assert [n for n in suites if suites[n].env_id == "quadenv/Track-v0"] == list(
        TrackTask.evaluation.suites
    )
    assert suites["hover_heavy"] == bm.SuiteConfig("quadenv/Hover-v0", vehicle={"m": 1.2})


def test_a_skipped_policy_says_why_and_random_runs_everywhere():
    config = bm.BenchmarkConfig(episodes=2, plots=False)
    results, _, scoring = bm.run_suite(
        "track", config.suites["track"], resolve_all(["cascade"]), config, log=lambda *a: None
    )
    assert "flies to a goal that holds still" in results["cascade"]["skipped"]
    assert scoring == {"task": "TrackTask", "headline": "rms_error", "time_metric": "settling_time",
                       "reference_policy": "track_pd"}  # fmt: skip
    assert all(resolve("random").applies_to(env_id) for env_id in PLAIN_SUITES)


def test_track_suites_score_the_tracking_error():
    """track_pd follows the reference (the baseline's 21 mm RMS over the default course) and
    locks on within a second; random crashes. A random trajectory per episode is drawn again from
    each env's seed (checked against the first observation)."""
    config = bm.BenchmarkConfig(episodes=4, plots=False, suite_names=("track",))
    suite = config.selected_suites()["track"]
    results, flights, scoring = bm.run_suite("track", suite, resolve_all(["random", "track_pd"]),
                                             config, log=lambda *a: None)  # fmt: skip
    assert scoring["task"] == "TrackTask"
    pd, random = results["track_pd"], results["random"]
    assert pd["success_rate"] == 1.0 and pd["crash_rate"] == 0.0
    assert pd["rms_error_mean"] < 0.03 and pd["settling_time_mean"] < 1.0
    assert random["crash_rate"] == 1.0
    assert flights["track_pd"]["reference"].shape == flights["track_pd"]["positions"].shape
    random_course = bm.SuiteConfig("quadenv/Track-v0", {"trajectory": "random"})
    results, _, _ = bm.run_suite("track_random", random_course, resolve_all(["track_pd"]), config,
                                 log=lambda *a: None)  # fmt: skip
    assert results["track_pd"]["rms_error_mean"] < 0.05


# The shipped agents against the baselines ---------------------------------------------------------
PLAIN_SUITES = {"quadenv/Hover-v0": "hover", "quadenv/Checkpoint-v0": "checkpoint_L",
                "quadenv/Track-v0": "track"}  # fmt: skip
FAST_EPISODES, FULL_EPISODES = 8, 100  # the first 8 of the benchmark's seeds, and all 100
# (agent, baseline, episodes) where the agent loses today: strict xfails, which fail once it wins
KNOWN_LOSSES = {
    ("ppo-hover", "mpc", FAST_EPISODES): "ppo-hover, the MPC's clone tuned by evolution strategies, "
    "beats the MPC over the benchmark's 100 hover episodes (0.1777 m RMS against 0.1791 m) but "
    "not over the first 8: 0.2107 m against 0.2100 m",
    ("ppo-hover", "mpc_integral", FAST_EPISODES): "on the plain hover suite mpc_integral flies as "
    "the MPC (no force acts, so its integral stays near 0): 0.2107 m against 0.2100 m over the "
    "first 8 episodes",
}


def needs_agents() -> None:
    """Skip unless the shipped agents can load: torch, SB3 and safetensors (the train extra)."""
    for module in ("torch", "stable_baselines3", "safetensors"):
        pytest.importorskip(module)


# the plain suite of an agent trained for another vehicle than the default (env kwarg params)
VEHICLE_PLAIN_SUITES = {"crazyflie21": "hover_crazyflie"}


def agent_tasks() -> dict[str, str]:
    """Each shipped agent's env id, read from its agent.json (which needs no torch)."""
    return {name: json.loads((folder / "agent.json").read_text())["env_id"]
            for name, folder in shipped_agents().items()}  # fmt: skip


def agent_plain_suite(agent: str) -> str:
    """The plain suite of a shipped agent: its task's, on the vehicle it was trained for."""
    meta = json.loads((shipped_agents()[agent] / "agent.json").read_text())
    params = (meta.get("env_kwargs") or {}).get("params")
    return VEHICLE_PLAIN_SUITES[params] if params else PLAIN_SUITES[meta["env_id"]]


def agent_baseline_pairs() -> list:
    """(agent, baseline, episodes) for every shipped agent and every baseline that applies to its
    task, over the fast and (slow) the full episode count; known losses as strict xfails."""
    pairs = []
    for agent, env_id in agent_tasks().items():
        for baseline in BASELINES:
            if not resolve(baseline).applies_to(env_id):
                continue
            for episodes in (FAST_EPISODES, FULL_EPISODES):
                loss = KNOWN_LOSSES.get((agent, baseline, episodes))
                marks = [pytest.mark.slow] if episodes == FULL_EPISODES else []
                if loss:
                    marks.append(pytest.mark.xfail(strict=True, raises=AssertionError, reason=loss))
                pairs.append(pytest.param(agent, baseline, episodes, marks=marks,
                                          id=f"{agent}-{baseline}-{episodes}"))  # fmt: skip
    return pairs


@functools.cache
def plain_suite_metrics(policy: str, suite: str, episodes: int) -> dict:
    """The metrics of ``policy`` on the plain suite ``suite`` (hover, checkpoint_L, track,
    hover_crazyflie: no disturbance, the nominal vehicle), over its first ``episodes`` seeds."""
    config = bm.BenchmarkConfig(episodes=episodes, plots=False)
    with one_torch_thread():  # as the benchmark runs agents: on a busy machine 2 threads cost 100x
        results, _, _ = bm.run_suite(suite, config.suites[suite], resolve_all([policy]), config,
                                     log=lambda *a: None)  # fmt: skip
    return results[policy]


def test_agents_are_shipped_for_tasks_with_a_plain_suite():
    """The comparison below is over every shipped agent, so it needs some (an empty list of
    parameters would pass), each for a task that has a plain suite to compare on."""
    tasks = agent_tasks()
    assert {"ppo-hover", "ppo-checkpoint", "ppo-track"} <= set(tasks)
    assert set(tasks.values()) <= set(PLAIN_SUITES)


@pytest.mark.parametrize(("agent", "baseline", "episodes"), agent_baseline_pairs())
def test_every_shipped_agent_beats_each_baseline_of_its_task(agent, baseline, episodes):
    """The README's claim, against every baseline of the task: on its task's plain suite each
    shipped agent beats the baseline's headline figure, the RMS error [m] with no more crashes
    (hover, track) or the completion time [s] with no lower success rate (checkpoint).

    The figures over all 100 episodes are the benchmark's (docs/results/benchmark.md); the pairs
    an agent loses, over 8 episodes or 100, are KNOWN_LOSSES, with their figures."""
    needs_agents()
    env_id, suite = agent_tasks()[agent], agent_plain_suite(agent)
    ours = plain_suite_metrics(agent, suite, episodes)
    theirs = plain_suite_metrics(baseline, suite, episodes)
    if task_class(env_id).evaluation.headline == "completion_time":
        assert ours["success_rate"] >= theirs["success_rate"]
        assert ours["completion_time_mean"] is not None
        if theirs["completion_time_mean"] is not None:  # none where no course was completed
            assert ours["completion_time_mean"] < theirs["completion_time_mean"]
    else:
        assert ours["crash_rate"] <= theirs["crash_rate"]
        assert ours["rms_error_mean"] < theirs["rms_error_mean"]


def test_the_shipped_track_agent_follows_the_reference():
    """ppo-track on the track suite's first 8 episodes: no crash, within 35 mm RMS of the
    reference (0.011 m; 0.0105 m over the benchmark's 100 episodes; random actions: 0.22 m,
    every episode crashed)."""
    needs_agents()
    agent = plain_suite_metrics("ppo-track", "track", FAST_EPISODES)
    assert agent["crash_rate"] == 0.0 and agent["success_rate"] == 1.0
    assert agent["rms_error_mean"] < 0.035


def test_hover_suites_report_their_gap_to_the_optimal_control_bound(tmp_path):
    """The hover suite's bound (the committed cache) is below every policy on every episode, and
    each policy's gap is its mean RMS error over the bound's mean, minus 1; a suite without a
    bound (wind) reports none, and a preset-named vehicle suite resolves its nominal parameters."""
    config = bm.load_benchmark_config(
        "benchmark/quick", [f"out={tmp_path}", "suite_names=[hover, hover_wind]", "plots=false"]
    )
    results = bm.run_benchmark(config, ["cascade", "pd_stabiliser"], log=lambda *a: None)
    hover, windy = results["suites"]["hover"], results["suites"]["hover_wind"]
    bound = np.array(hover["bound"]["per_episode"])
    assert bound.shape == (3,) and hover["bound"]["rms_error_mean"] == pytest.approx(bound.mean())
    for name, m in hover["policies"].items():
        rms = np.array(m["per_episode"]["rms_error"])
        assert (rms >= bound).all(), name
        assert m["optimality_gap"] == pytest.approx(rms.mean() / bound.mean() - 1.0)
    assert "bound" not in windy and "optimality_gap" not in windy["policies"]["cascade"]
    suite = bm.SuiteConfig("quadenv/Hover-v0", {"params": "crazyflie21"}, vehicle={"m": 1.1})
    kwargs, nominal = bm.suite_env_kwargs(suite, {})
    assert nominal.m == pytest.approx(0.027) and kwargs["params"].m == pytest.approx(0.0297)


class CrazyflieStandIn(StandInAgent):
    """The cascade through the rates interface on the Crazyflie preset: an agent trained for
    that vehicle."""

    def __init__(self) -> None:
        import gymnasium as gym

        from quadenv.baselines import HoverCascadePolicy

        self.name = "cf_stand_in"
        self.env_id = "quadenv/Hover-v0"
        self.env_kwargs = {"action_mode": "thrust_rates", "params": "crazyflie21"}
        self._policy = HoverCascadePolicy(gym.make(self.env_id, **self.env_kwargs))
        self.calls = 0


def test_an_agent_flies_only_the_suites_of_its_vehicle(tmp_path):
    config = bm.load_benchmark_config(
        "benchmark/quick", [f"out={tmp_path}", "suite_names=[hover, hover_crazyflie]", "plots=false"]
    )
    results = bm.run_benchmark(
        config, ["cascade", CrazyflieStandIn(), StandInAgent()], log=lambda *a: None
    )
    hover, crazyflie = (results["suites"][s]["policies"] for s in ("hover", "hover_crazyflie"))
    assert hover["cf_stand_in"]["skipped"] == (
        "trained for the crazyflie21 vehicle, not the suite's luukkonen2011"
    )
    assert crazyflie["stand_in"]["skipped"] == (
        "trained for the luukkonen2011 vehicle, not the suite's crazyflie21"
    )
    # on its own vehicle it flies as the Crazyflie's cascade does (the same controller), and the
    # vehicle reaches its env: the Crazyflie's hover speed
    assert crazyflie["cf_stand_in"]["crash_rate"] == 0.0
    assert crazyflie["cf_stand_in"]["rms_error_mean"] == pytest.approx(
        crazyflie["cascade"]["rms_error_mean"], rel=2e-2
    )
    assert results["policies"]["cf_stand_in"]["env_kwargs"]["params"] == "crazyflie21"
