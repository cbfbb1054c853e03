"""Exported policies (quadenv.train.export): ONNX, C99 and numpy act as the torch agent does."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import re
import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

import quadenv  # noqa: F401  (registers the envs)
from quadenv.train.agents import export_agent, load_agent
from quadenv.train.cli import main
from quadenv.train.export import NumpyPolicy, export, policy_network
from quadenv.train.training import load_train_config, train

SHIPPED = ("ppo-hover", "ppo-checkpoint", "ppo-track", "ppo-hover-crazyflie21")
TINY = ("sac", "td3")
ACTION_TOLERANCE = 1e-5  # per action entry, against the torch agent
FLIGHT_TOLERANCE = 1e-4  # [m], position over a closed-loop flight
C_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
HAVE_ONNX = all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))

# reads float32 observations from IN and writes float32 actions to OUT ("-": stdin, stdout), one
# action per observation, flushed at once, so that a closed loop can drive it through pipes
C_DRIVER = r"""
#include <stdio.h>
#include <string.h>

#include "quadenv_policy.h"

int main(int argc, char **argv)
{
    float observation[QUADENV_POLICY_OBS_DIM], action[QUADENV_POLICY_ACT_DIM];
    FILE *in, *out;

    if (argc != 3) {
        fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
        return 2;
    }
    in = strcmp(argv[1], "-") == 0 ? stdin : fopen(argv[1], "rb");
    out = strcmp(argv[2], "-") == 0 ? stdout : fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        perror("fopen");
        return 1;
    }
    while (fread(observation, sizeof(float), QUADENV_POLICY_OBS_DIM, in) == QUADENV_POLICY_OBS_DIM) {
        quadenv_policy(observation, action);
        if (fwrite(action, sizeof(float), QUADENV_POLICY_ACT_DIM, out) != QUADENV_POLICY_ACT_DIM) {
            return 1;
        }
        fflush(out);
    }
    return 0;
}
"""

# tiny off-policy runs (a few hundred steps), with observation normalisation and the activations
# the shipped PPO agents do not use
TINY_RUN = [
    "timesteps=512",
    "num_envs=4",
    "eval.freq=256",
    "eval.episodes=1",
    "checkpoint_freq=512",
    "progress_bar=false",
    "normalize.obs=true",
]
TINY_HYPERPARAMS = {
    "sac": "hyperparams={learning_starts: 256, batch_size: 64, buffer_size: 4096,"
    " policy_kwargs: {net_arch: [32, 32], activation_fn: elu}}",
    "td3": "hyperparams={learning_starts: 256, batch_size: 64, buffer_size: 4096,"
    " action_noise: {type: normal, sigma: 0.1}, policy_kwargs: {net_arch: [48, 32],"
    " activation_fn: leaky_relu}}",
}


@pytest.fixture(scope="module")
def tiny_agents(tmp_path_factory):
    """Folders of a SAC and a TD3 agent trained on Hover-v0 for a few hundred steps."""
    folders = {}
    for algo in TINY:
        out = tmp_path_factory.mktemp(f"tiny-{algo}")
        env = ["env_kwargs={action_mode: thrust_rates, include_last_action: true}"]
        config = load_train_config(
            None, [f"algo={algo}", f"out={out}", *TINY_RUN, TINY_HYPERPARAMS[algo], *env]
        )
        folders[algo] = train(config).run_dir / "agent"
    return folders


@pytest.fixture(scope="module")
def agents(tiny_agents):
    """name -> loaded agent: the shipped ones and the tiny SAC and TD3."""
    loaded = {name: load_agent(name) for name in SHIPPED}
    loaded.update({algo: load_agent(folder) for algo, folder in tiny_agents.items()})
    return loaded


def flight_observations(agent, num_envs=100, steps=100, seed=0) -> np.ndarray:
    """(num_envs * steps, obs_dim) observations of the agent flying its env, with a random action
    in 30 % of the envs at every step to reach states the agent alone would not."""
    env = gym.make_vec(agent.env_id, num_envs=num_envs, **agent.env_kwargs)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    observations = []
    for _ in range(steps):
        observations.append(obs.copy())
        action, _ = agent.predict(obs)
        random = rng.random(num_envs) < 0.3
        action[random] = rng.uniform(-1.0, 1.0, (int(random.sum()), action.shape[1]))
        obs, *_ = env.step(action)
    env.close()
    return np.concatenate(observations).astype(np.float32)


@pytest.fixture(scope="module")
def observations(agents):
    return {name: flight_observations(agent) for name, agent in agents.items()}


CC = shutil.which("cc") or shutil.which("gcc")


def compiler() -> str:
    if CC is None:
        pytest.skip("no C compiler (cc or gcc) on PATH to build the exported C policy")
    return CC


def compile_with_export(folder, program: str, name: str) -> str:
    """Compile ``program`` (C source) with the C export in ``folder``, warnings as errors; the
    executable's path."""
    (folder / f"{name}.c").write_text(program)
    exe = folder / name
    command = [compiler(), *C_FLAGS, "-I", str(folder), "-o", str(exe), str(folder / f"{name}.c"),
               str(folder / "quadenv_policy.c"), "-lm"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, cwd=folder)
    assert result.returncode == 0 and not result.stderr, result.stderr
    return str(exe)


def build_c(folder) -> str:
    """Compile the C export in ``folder`` with the driver; the executable's path."""
    return compile_with_export(folder, C_DRIVER, "driver")


class CPolicy:
    """The compiled C export driven through pipes, one observation at a time."""

    def __init__(self, exe: str, act_dim: int) -> None:
        self.act_dim = act_dim
        self.process = subprocess.Popen([exe, "-", "-"], stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.process.stdin.write(np.asarray(observation, dtype=np.float32).tobytes())
        self.process.stdin.flush()
        raw = self.process.stdout.read(4 * self.act_dim)
        return np.frombuffer(raw, dtype=np.float32).copy(), state

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait(timeout=10)


class OnnxPolicy:
    def __init__(self, path) -> None:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(
            str(path), options, providers=["CPUExecutionProvider"]
        )

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        action = self.session.run(
            ["action"], {"observation": obs.reshape(1, -1) if obs.ndim == 1 else obs}
        )[0]
        return (action[0] if obs.ndim == 1 else action), state


def run_c(exe: str, obs: np.ndarray, act_dim: int, folder) -> np.ndarray:
    (folder / "obs.bin").write_bytes(obs.astype(np.float32).tobytes())
    subprocess.run([exe, str(folder / "obs.bin"), str(folder / "actions.bin")], check=True)
    return np.fromfile(folder / "actions.bin", dtype=np.float32).reshape(-1, act_dim)


def fly(policy, agent, seed=0, steps=1000) -> np.ndarray:
    """The positions (steps + 1, 3) [m] of one deterministic flight of ``policy`` in the agent's
    env, from the reset of ``seed``, up to the episode's end or ``steps`` steps (10 s)."""
    env = gym.make(agent.env_id, **agent.env_kwargs)
    obs, info = env.reset(seed=seed)
    positions = [info["state"][:3]]
    for _ in range(steps):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        positions.append(info["state"][:3])
        if terminated or truncated:
            break
    env.close()
    return np.array(positions)


# The actions of each format -----------------------------------------------------------------------
@pytest.mark.parametrize("name", [*SHIPPED, *TINY])
def test_numpy_export_acts_as_the_agent(name, agents, observations, tmp_path):
    agent, obs = agents[name], observations[name]
    export(agent, "numpy", tmp_path)
    policy = NumpyPolicy(tmp_path)
    expected, _ = agent.predict(obs, deterministic=True)
    got, _ = policy.predict(obs)
    assert got.dtype == np.float32 and got.shape == expected.shape == (10_000, 4)
    np.testing.assert_allclose(got, expected, rtol=0, atol=ACTION_TOLERANCE)
    single, _ = policy.predict(obs[0])
    assert single.shape == (4,)
    np.testing.assert_allclose(single, expected[0], rtol=0, atol=ACTION_TOLERANCE)


@pytest.mark.parametrize("name", [*SHIPPED, *TINY])
def test_onnx_export_acts_as_the_agent(name, agents, observations, tmp_path):
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    agent, obs = agents[name], observations[name]
    (path,) = export(agent, "onnx", tmp_path)
    expected, _ = agent.predict(obs, deterministic=True)
    got, _ = OnnxPolicy(path).predict(obs)
    assert got.dtype == np.float32 and got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=0, atol=ACTION_TOLERANCE)


@pytest.mark.parametrize("name", [*SHIPPED, *TINY])
def test_c_export_compiles_cleanly_and_acts_as_the_agent(name, agents, observations, tmp_path):
    agent, obs = agents[name], observations[name]
    export(agent, "c", tmp_path)
    exe = build_c(tmp_path)
    expected, _ = agent.predict(obs, deterministic=True)
    got = run_c(exe, obs, 4, tmp_path)
    np.testing.assert_allclose(got, expected, rtol=0, atol=ACTION_TOLERANCE)


@pytest.mark.parametrize("name", [*SHIPPED, *TINY])
def test_exports_fly_as_the_agent(name, agents, tmp_path):
    """A closed-loop flight of each export follows the torch agent's within 1e-4 m for 10 s."""
    agent = agents[name]
    reference = fly(agent, agent)
    export(agent, "numpy", tmp_path)
    policies = {"numpy": NumpyPolicy(tmp_path)}
    if HAVE_ONNX:  # the export extra
        policies["onnx"] = OnnxPolicy(export(agent, "onnx", tmp_path)[0])
    if CC is not None:  # test_c_export_compiles_cleanly_... says so where there is none
        export(agent, "c", tmp_path)
        policies["c"] = CPolicy(build_c(tmp_path), 4)
    try:
        for fmt, policy in policies.items():
            flight = fly(policy, agent)
            assert flight.shape == reference.shape, fmt
            error = np.abs(flight - reference).max()
            assert error < FLIGHT_TOLERANCE, f"{fmt}: {error} m"
    finally:
        if "c" in policies:
            policies["c"].close()


# Other policy structures: gSDE, the remaining activations, bounds other than [-1, 1] ---------------
def _hover_env(num_envs=4):
    from stable_baselines3.common.vec_env import VecNormalize

    from quadenv.train.sb3_vec_env import QuadSB3VecEnv

    venv = QuadSB3VecEnv(
        "quadenv/Hover-v0",
        num_envs=num_envs,
        seed=0,
        action_mode="thrust_rates",
        include_last_action=True,
    )
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
    venv.reset()
    for _ in range(50):  # observation statistics of random flight
        venv.step(np.random.default_rng(0).uniform(-1, 1, (num_envs, 4)).astype(np.float32))
    return venv


VARIANTS = {
    # PPO with gSDE and squash_output: tanh, then unscaled; ReLU
    "ppo-gsde-squash": (
        "ppo",
        {"use_sde": True},
        {"squash_output": True, "activation_fn": "ReLU", "net_arch": [16]},
    ),
    # SAC with gSDE: the mean clipped to +-clip_mean (Hardtanh) before tanh; LeakyReLU
    "sac-gsde": (
        "sac",
        {"use_sde": True, "learning_starts": 0},
        {"activation_fn": "LeakyReLU", "net_arch": [24, 24]},
    ),
    # PPO with Tanh and a wide first layer
    "ppo-tanh": ("ppo", {}, {"activation_fn": "Tanh", "net_arch": dict(pi=[96, 16], vf=[8])}),
}
BOUNDS = (np.array([-2.0, -1.0, 0.0, -1.0]), np.array([2.0, 1.0, 3.0, 0.5]))


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """name -> agent folder of untrained policies of each structure, one with an action space of
    other bounds (written into agent.json, from which the policy is built)."""
    import torch
    from stable_baselines3 import PPO, SAC

    venv = _hover_env()
    folders = {}
    for name, (algo, algo_kwargs, policy_kwargs) in VARIANTS.items():
        kwargs = dict(policy_kwargs, activation_fn=getattr(torch.nn, policy_kwargs["activation_fn"]))
        cls = {"ppo": PPO, "sac": SAC}[algo]
        model = cls("MlpPolicy", venv, policy_kwargs=kwargs, device="cpu", seed=0, **algo_kwargs)
        folder = tmp_path_factory.mktemp(name)
        export_agent(
            model,
            venv,
            folder,
            env_id="quadenv/Hover-v0",
            env_kwargs={"action_mode": "thrust_rates", "include_last_action": True},
        )
        folders[name] = folder
    settings = json.loads((folders["sac-gsde"] / "agent.json").read_text())
    settings["action_space"]["low"], settings["action_space"]["high"] = [b.tolist() for b in BOUNDS]
    (folders["sac-gsde"] / "agent.json").write_text(json.dumps(settings))
    return folders


@pytest.mark.parametrize("name", list(VARIANTS))
def test_every_policy_structure_exports_exactly(name, variants, observations, tmp_path):
    agent = load_agent(variants[name])
    obs = observations["sac"]  # the variants' interface: the tiny agents' (22 entries)
    expected, _ = agent.predict(obs, deterministic=True)
    if name == "sac-gsde":  # the action space's own bounds reach the actions
        assert np.all(expected >= BOUNDS[0] - 1e-6) and np.all(expected <= BOUNDS[1] + 1e-6)
        assert expected[:, 2].min() >= 0.0 and expected[:, 2].max() > 1.0
    export(agent, "numpy", tmp_path)
    results = {"numpy": NumpyPolicy(tmp_path).predict(obs)[0]}
    if HAVE_ONNX:  # the export extra
        results["onnx"] = OnnxPolicy(export(agent, "onnx", tmp_path)[0]).predict(obs)[0]
    if CC is not None:
        export(agent, "c", tmp_path)
        results["c"] = run_c(build_c(tmp_path), obs, 4, tmp_path)
    for fmt, got in results.items():
        np.testing.assert_allclose(got, expected, rtol=0, atol=ACTION_TOLERANCE, err_msg=fmt)


def test_network_description_follows_the_policy(agents, variants):
    network = policy_network(agents["td3"])
    assert [layer.weight.shape for layer in network.layers] == [(48, 22), (32, 48), (4, 32)]
    assert [layer.activation for layer in network.layers] == ["LeakyReLU", "LeakyReLU", "Tanh"]
    assert network.layers[0].params == pytest.approx((0.01,))
    assert network.output == "unscale" and not network.squash and network.obs_mean is not None
    sac = policy_network(agents["sac"])
    assert [layer.activation for layer in sac.layers] == ["ELU", "ELU", None]
    assert sac.output == "unscale" and sac.squash
    hover = policy_network(agents["ppo-hover"])
    assert [layer.activation for layer in hover.layers] == ["Tanh", "Tanh", None]
    assert hover.output == "clip" and not hover.squash and hover.obs_mean is None
    sde = policy_network(load_agent(variants["sac-gsde"]))
    assert sde.layers[-1].activation == "Hardtanh" and sde.layers[-1].params == (-2.0, 2.0)


# What the files say -------------------------------------------------------------------------------
def test_c_header_names_the_interface(agents, tmp_path):
    export(agents["ppo-checkpoint"], "c", tmp_path)
    header = (tmp_path / "quadenv_policy.h").read_text()
    assert "#define QUADENV_POLICY_OBS_DIM 26" in header
    assert "#define QUADENV_POLICY_ACT_DIM 4" in header
    assert "void quadenv_policy(const float *observation, float *action);" in header
    assert "env: quadenv/Checkpoint-v0, action_mode 'thrust_rates'" in header
    assert '"layout": "random"' in header  # the training env's keywords
    env = gym.make("quadenv/Checkpoint-v0", action_mode="thrust_rates", include_last_action=True)
    for entry, rows in env.unwrapped.observation_layout.items():
        assert f"[{rows.start:2d}:{rows.stop:2d}]  {entry}" in header
    source = (tmp_path / "quadenv_policy.c").read_text()
    assert "malloc" not in source and "static const float layer0_weight_t[1664]" in source


def test_onnx_model_is_valid_and_carries_the_interface(agents, tmp_path):
    onnx = pytest.importorskip("onnx")
    (path,) = export(agents["ppo-track"], "onnx", tmp_path)
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert [i.name for i in model.graph.input] == ["observation"]
    assert [o.name for o in model.graph.output] == ["action"]
    dims = [d.dim_param or d.dim_value for d in model.graph.input[0].type.tensor_type.shape.dim]
    assert dims == ["N", 37]
    assert {op.op_type for op in model.graph.node} <= {"Gemm", "Tanh", "Max", "Min"}
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["env_id"] == "quadenv/Track-v0" and meta["action_mode"] == "thrust_rates"
    assert json.loads(meta["observation_layout"])["lookahead_error"] == [9, 18]
    assert "[ 9:18]  lookahead_error" in model.doc_string


def test_numpy_file_is_plain_data(agents, tmp_path):
    (path,) = export(agents["sac"], "numpy", tmp_path)
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["metadata"]))
        assert data["obs_mean"].shape == (22,) and data["layer0_weight"].shape == (32, 22)
    assert meta["env_id"] == "quadenv/Hover-v0" and meta["algo"] == "sac"
    policy = NumpyPolicy(path)  # the file itself, or its folder
    assert (policy.name, policy.env_id, policy.env_kwargs) == (
        agents["sac"].name,
        agents["sac"].env_id,
        agents["sac"].env_kwargs,
    )


# The numpy policy in an agent's place -------------------------------------------------------------
def test_numpy_policy_stands_in_for_the_agent_in_the_benchmark(tmp_path):
    from quadenv.train import benchmark
    from quadenv.train.policies import resolve_all

    export("ppo-hover", "numpy", tmp_path / "numpy")
    policy = NumpyPolicy(tmp_path / "numpy")
    (source,) = resolve_all([policy])
    (reference,) = resolve_all(["ppo-hover"])
    assert (source.name, source.tasks, source.env_kwargs) == (
        reference.name,
        reference.tasks,
        reference.env_kwargs,
    )
    config = benchmark.BenchmarkConfig(
        suite_names=("hover",), episodes=2, plots=False, out=str(tmp_path / "bench")
    )
    results = [
        benchmark.run_benchmark(config, policies=[p], log=lambda *_: None)["suites"]["hover"]
        for p in (policy, "ppo-hover")
    ]
    got, expected = (r["policies"]["ppo-hover"] for r in results)
    assert got["episodes"] == 2
    # the flights differ by float32 rounding only: their RMS errors within the closed-loop
    # flights' tolerance (measured 4e-5 m). The final error is one instant of the agent's fast
    # corrections about the target, whose phase that rounding shifts (measured 7 mm apart).
    got_rms, expected_rms = got["per_episode"]["rms_error"], expected["per_episode"]["rms_error"]
    np.testing.assert_allclose(got_rms, expected_rms, rtol=0, atol=FLIGHT_TOLERANCE)
    np.testing.assert_array_equal(got["per_episode"]["length"], expected["per_episode"]["length"])


def test_numpy_policy_refuses_bad_input(tmp_path):
    export("ppo-hover", "numpy", tmp_path)
    policy = NumpyPolicy(tmp_path)
    n = load_agent("ppo-hover").policy.observation_space.shape[0]
    with pytest.raises(ValueError, match=rf"shape \({n},\) or \(N, {n}\)"):
        policy.predict(np.zeros(n - 1, dtype=np.float32))
    with pytest.raises(ValueError, match="deterministic"):
        policy.predict(np.zeros(n, dtype=np.float32), deterministic=False)
    with pytest.raises(ValueError, match="no exported numpy policy"):
        NumpyPolicy(tmp_path / "missing")


# Refusals and the command line --------------------------------------------------------------------
def test_unsupported_policies_are_refused_by_name(agents):
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy

    agent = agents["ppo-hover"]
    obs_space, act_space = agent.policy.observation_space, agent.policy.action_space
    dqn = DQNPolicy(obs_space, spaces.Discrete(3), lambda _: 0.0)
    with pytest.raises(ValueError, match=r"cannot export a DQNPolicy; supported: \['ActorCriticPolicy'"):
        policy_network(dataclasses.replace(agent, policy=dqn))
    silu = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, activation_fn=torch.nn.SiLU)
    with pytest.raises(ValueError, match=r"activation SiLU; supported: \['Tanh', 'ReLU', 'ELU'"):
        policy_network(dataclasses.replace(agent, policy=silu))
    discrete = ActorCriticPolicy(obs_space, spaces.Discrete(3), lambda _: 0.0)
    with pytest.raises(ValueError, match="actions Discrete"):
        policy_network(dataclasses.replace(agent, policy=discrete))
    with pytest.raises(ValueError, match="format must be one of"):
        export(agent, "tflite", "unused")


def test_cli_exports_each_format(tmp_path, capsys):
    for fmt, files in (("c", ["quadenv_policy.h", "quadenv_policy.c"]), ("numpy", ["policy.npz"])):
        assert main(["export", "ppo-hover", "--format", fmt, "--out", str(tmp_path / fmt)]) == 0
        out = capsys.readouterr().out
        for name in files:
            assert (tmp_path / fmt / name).is_file() and f"{tmp_path / fmt / name} (" in out
    assert main(["export", "no-such-agent", "--format", "c", "--out", str(tmp_path)]) == 2
    assert (
        "quadenv export: error: agent 'no-such-agent' is not a shipped agent" in capsys.readouterr().err
    )
    with pytest.raises(SystemExit):
        main(["export", "ppo-hover", "--format", "tflite", "--out", str(tmp_path)])


@pytest.mark.slow  # imports onnxruntime and flies 1000 envs: ~15 s on a 2-core machine
def test_benchmark_script_prints_its_table(capsys):
    """benchmarks/export.py runs end to end (its figures are not checked: no timing in tests)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "export.py"
    spec = importlib.util.spec_from_file_location("_benchmark_export", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--quick", "--budget", "0.001", "--repeats", "1", "--warmup", "0"]) == 0
    out = capsys.readouterr().out
    n = load_agent("ppo-hover").policy.observation_space.shape[0]
    assert f"ppo-hover: ppo, quadenv/Hover-v0, actor {n} -> 64 -> 64 -> 4" in out
    for row in ("torch (SB3 predict)", "numpy", "numpy (policy.npz)"):
        assert row in out


SHIPPED_EXPORTS = Path(__file__).resolve().parent.parent / "docs" / "results" / "exports"


@pytest.mark.parametrize("fmt", ["numpy", "c", "onnx"])
def test_the_committed_crazyflie_exports_act_as_the_shipped_agent(fmt, agents, observations, tmp_path):
    """docs/results/exports/ppo-hover-crazyflie21/ holds the shipped Crazyflie agent's three
    exports (``quadenv export ppo-hover-crazyflie21 --format F --out ...``): each, as committed,
    acts as the shipped torch agent on its flights' observations, so a stale file fails."""
    committed = SHIPPED_EXPORTS / "ppo-hover-crazyflie21"
    agent, obs = agents["ppo-hover-crazyflie21"], observations["ppo-hover-crazyflie21"]
    expected, _ = agent.predict(obs, deterministic=True)
    if fmt == "numpy":
        got, _ = NumpyPolicy(committed / "policy.npz").predict(obs)
    elif fmt == "onnx":
        pytest.importorskip("onnx")
        pytest.importorskip("onnxruntime")
        got, _ = OnnxPolicy(committed / "policy.onnx").predict(obs)
    else:
        for name in ("quadenv_policy.h", "quadenv_policy.c"):
            shutil.copy(committed / name, tmp_path / name)
        got = run_c(build_c(tmp_path), obs, 4, tmp_path)
    np.testing.assert_allclose(got, expected, rtol=0, atol=ACTION_TOLERANCE)


DOC = Path(__file__).resolve().parent.parent / "docs" / "export.md"


def doc_blocks(language: str) -> list[str]:
    """The fenced blocks of docs/export.md in ``language`` ('' for the unnamed ones), in order."""
    blocks = re.findall(r"^```(\w*)\n(.*?)^```$", DOC.read_text(), flags=re.M | re.S)
    return [body for lang, body in blocks if lang == language]


def test_the_docs_c_example_is_ppo_hover_s_export_and_prints_what_the_doc_says(agents, tmp_path):
    # docs/export.md quotes ppo-hover's header comment, a main.c calling it and that program's
    # output: each is checked against the export of the shipped agent, the output by running it
    agent = agents["ppo-hover"]
    export(agent, "c", tmp_path)
    header = (tmp_path / "quadenv_policy.h").read_text()
    quoted = next(b for b in doc_blocks("") if "quadenv policy 'ppo-hover'" in b)
    assert quoted.strip() in header
    dims = next(b for b in doc_blocks("c") if "void quadenv_policy" in b and "main" not in b)
    assert all(line in header for line in dims.strip().splitlines() if line.startswith("#define"))
    program = next(b for b in doc_blocks("c") if b.startswith("/* main.c */"))
    exe = compile_with_export(tmp_path, program, "main")
    printed = [float(v) for v in subprocess.run([exe], capture_output=True, text=True,
                                                check=True).stdout.split()]  # fmt: skip
    build = next(b for b in doc_blocks("bash") if "./hover_policy" in b)
    said = build.split("./hover_policy", 1)[1].split("#", 1)[1].split(",")[0].split()
    assert [f"{v:f}" for v in printed] == said
    # the observation main.c builds, for the agent's predict: its commands are a new episode's
    env = gym.make(agent.env_id, **agent.env_kwargs)
    start, _ = env.reset(seed=0)
    env.close()
    layout = env.unwrapped.observation_layout
    commands = slice(layout["last_action"].start, layout["action_history"].stop)
    thrust = float(re.search(r"#define HOVER_THRUST (\S+)f$", program, flags=re.M).group(1))
    hover = start[commands].reshape(-1, 4)
    assert np.all(hover[:, 0] == np.float32(thrust)) and np.all(hover[:, 1:] == 0)
    obs = np.zeros_like(start)
    obs[layout["target_error"].start] = 0.1  # x
    obs[layout["rotation"].start + np.array([0, 4, 8])] = 1.0  # R_IB = I, row-major
    obs[commands] = start[commands]
    np.testing.assert_allclose(printed, agent.predict(obs)[0], atol=ACTION_TOLERANCE)
