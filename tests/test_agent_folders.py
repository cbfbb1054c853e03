"""Agent folders are data only: every malicious or corrupt folder, built from a shipped agent, is
refused by ``load_agent``, ``policies.resolve`` and the commands with a ``ValueError`` (an error
line, not a traceback) naming the file and the field, and nothing the folder names is imported,
run or allocated past the loader's bounds."""

from __future__ import annotations

import importlib
import json
import re
import resource
import shutil
import sys
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium import spaces
from safetensors.torch import load_file, save_file

from quadenv.train import agents
from quadenv.train.agents import POLICY_SCHEMAS, export_agent, load_agent
from quadenv.train.cli import main
from quadenv.train.policies import resolve

SHIPPED = agents.shipped_agents()["ppo-hover"]
PAYLOAD = "quadenv_agent_payload"  # a module whose import leaves a mark: it must never run
# ppo-hover's observation size, as its agent.json declares it
N_OBS = json.loads((SHIPPED / "agent.json").read_text())["observation_space"]["shape"][0]


def copy_agent(tmp_path: Path) -> Path:
    folder = tmp_path / "agent"
    shutil.copytree(SHIPPED, folder)
    return folder


def settings(change):
    def corrupt(folder: Path) -> None:
        path = folder / "agent.json"
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))

    return corrupt


def settings_text(content: bytes):
    def corrupt(folder: Path) -> None:
        (folder / "agent.json").write_bytes(content)

    return corrupt


def tensors(change):
    def corrupt(folder: Path) -> None:
        path = folder / "policy.safetensors"
        state = load_file(str(path))
        change(state)
        save_file(state, str(path))

    return corrupt


def tensor_bytes(change):
    def corrupt(folder: Path) -> None:
        path = folder / "policy.safetensors"
        path.write_bytes(change(path.read_bytes()))

    return corrupt


def statistics(**arrays):
    """normalization.npz with observation statistics (norm_obs true, valid) changed by ``arrays``
    (None: left out)."""
    base = {"norm_obs": True, "mean": np.zeros(N_OBS), "var": np.ones(N_OBS), "clip_obs": 10.0,
            "epsilon": 1e-8}  # fmt: skip
    base.update(arrays)

    def corrupt(folder: Path) -> None:
        np.savez(folder / "normalization.npz", **{k: v for k, v in base.items() if v is not None})

    return corrupt


def huge_npy_header(folder: Path) -> None:
    """A mean whose header declares 10^10 float64 (80 GB) over no data."""
    path = folder / "normalization.npz"
    with zipfile.ZipFile(path, "w") as archive:
        for key, value in {"norm_obs": True, "var": np.ones(N_OBS), "clip_obs": 10.0,
                           "epsilon": 1e-8}.items():  # fmt: skip
            with archive.open(f"{key}.npy", "w") as f:
                np.lib.format.write_array(f, np.asarray(value))
        with archive.open("mean.npy", "w") as f:
            header = {"descr": "<f8", "fortran_order": False, "shape": (10**10,)}
            np.lib.format.write_array_header_1_0(f, header)


def link_out(name: str):
    def corrupt(folder: Path) -> None:
        outside = folder.parent / f"outside-{name}"
        shutil.copy(folder / name, outside)
        (folder / name).unlink()
        (folder / name).symlink_to(outside)

    return corrupt


def replace_by_folder(name: str):
    def corrupt(folder: Path) -> None:
        (folder / name).unlink()
        (folder / name).mkdir()

    return corrupt


def remove(name: str):
    def corrupt(folder: Path) -> None:
        (folder / name).unlink()

    return corrupt


def set_field(key, value):
    return settings(lambda s: s.__setitem__(key, value))


def set_kwarg(key, value):
    return settings(lambda s: s["policy_kwargs"].__setitem__(key, value))


def set_space(space, key, value):
    return settings(lambda s: s[space].__setitem__(key, value))


def nan_weight(state):
    state["action_net.weight"][0, 0] = float("nan")


# id -> (corruption, the file the error names, what it says of the field)
CASES = {
    "env_id_module_prefix": (
        set_field("env_id", f"{PAYLOAD}:Hover-v0"),
        "agent.json",
        r"env_id .*module to import",
    ),
    "env_id_this": (
        set_field("env_id", "this:Hover"),
        "agent.json",
        r"env_id 'this:Hover' names a module",
    ),
    "env_id_unregistered": (
        set_field("env_id", "quadenv/Nowhere-v0"),
        "agent.json",
        r"env_id .* not a registered env id",
    ),
    "env_id_not_a_string": (
        set_field("env_id", ["quadenv/Hover-v0"]),
        "agent.json",
        r"env_id must be an env id",
    ),
    "net_arch_huge_layer": (
        set_kwarg("net_arch", {"pi": [10**9], "vf": [64]}),
        "agent.json",
        r"policy_kwargs\.net_arch\.pi must be a list of at most 8 layer sizes in 1\.\.4096",
    ),
    "net_arch_deep": (
        set_kwarg("net_arch", [64] * 1000),
        "agent.json",
        r"policy_kwargs\.net_arch must be a list of at most 8",
    ),
    "net_arch_over_the_budget": (
        set_kwarg("net_arch", {"pi": [4096] * 8, "vf": [4096] * 8}),
        "agent.json",
        r"policy_kwargs\.net_arch: .* up to [\d,]+ parameters, more than an agent may \(16,777,216\)",
    ),
    "net_arch_not_layers": (
        set_kwarg("net_arch", "big"),
        "agent.json",
        r"policy_kwargs\.net_arch must be a list of layer sizes or an object",
    ),
    "net_arch_unknown_key": (
        set_kwarg("net_arch", {"pi": [64], "qf": [64]}),
        "agent.json",
        r"policy_kwargs\.net_arch must be .* keys \['pi', 'vf'\]",
    ),
    "kwarg_unknown": (
        set_kwarg("features_extractor_class", "os.system"),
        "agent.json",
        r"policy_kwargs\.features_extractor_class is not a keyword of a ActorCriticPolicy",
    ),
    "kwarg_of_another_class": (
        set_kwarg("n_critics", 2),
        "agent.json",
        r"policy_kwargs\.n_critics is not a keyword",
    ),
    "kwarg_wrong_type": (
        set_kwarg("ortho_init", "yes"),
        "agent.json",
        r"policy_kwargs\.ortho_init must be true or false",
    ),
    "kwarg_out_of_bounds": (
        set_kwarg("log_std_init", 1e308),
        "agent.json",
        r"policy_kwargs\.log_std_init must be a number in \[-20, 20\]",
    ),
    "kwarg_huge_integer": (
        set_kwarg("log_std_init", 10**400),
        "agent.json",
        r"policy_kwargs\.log_std_init must be a number",
    ),
    "activation_unknown": (
        set_kwarg("activation_fn", "Softmax"),
        "agent.json",
        r"policy_kwargs\.activation_fn must be one of",
    ),
    "optimizer_unknown_setting": (
        set_kwarg("optimizer_kwargs", {"foreach": True}),
        "agent.json",
        r"policy_kwargs\.optimizer_kwargs\.foreach is not an optimiser setting",
    ),
    "kwargs_sb3_refuses_together": (  # squash_output is valid with gSDE only
        settings(lambda s: s["policy_kwargs"].update(use_sde=False, squash_output=True)),
        "agent.json",
        r"policy_kwargs do not build a ActorCriticPolicy: squash_output",
    ),
    "policy_class_unknown": (
        set_field("policy_class", "os.system"),
        "agent.json",
        r"unknown policy_class 'os\.system'",
    ),
    "policy_class_not_a_name": (
        set_field("policy_class", ["ActorCriticPolicy"]),
        "agent.json",
        r"unknown policy_class \['ActorCriticPolicy'\]",
    ),
    "algo_of_another_class": (
        set_field("algo", "sac"),
        "agent.json",
        r"algo must be one of \('ppo', 'a2c'\)",
    ),
    "format_other": (set_field("format", 2), "agent.json", r"format 2, expected 1"),
    "format_true": (set_field("format", True), "agent.json", r"format True, expected 1"),
    "field_unknown": (set_field("__reduce__", "os.system"), "agent.json", r"unknown field '__reduce__'"),
    "field_missing_env_id": (
        settings(lambda s: s.pop("env_id")),
        "agent.json",
        r"lacks the field 'env_id'",
    ),
    "field_missing_policy_kwargs": (
        settings(lambda s: s.pop("policy_kwargs")),
        "agent.json",
        r"lacks the field 'policy_kwargs'",
    ),
    "name_not_a_line": (
        set_field("name", "ppo\n| forged | row |"),
        "agent.json",
        r"name must be a line",
    ),
    "env_kwargs_not_an_object": (
        set_field("env_kwargs", ["action_mode"]),
        "agent.json",
        r"env_kwargs must be an object",
    ),
    "observation_space_huge": (
        set_space("observation_space", "shape", [10**8]),
        "agent.json",
        r"observation_space\.shape must be \[n\] with n in 1\.\.1024",
    ),
    "observation_space_2d": (
        set_space("observation_space", "shape", [N_OBS, 1]),
        "agent.json",
        r"observation_space\.shape must be \[n\]",
    ),
    "observation_space_bounds_length": (
        set_space("observation_space", "low", ["-inf"] * 3),
        "agent.json",
        rf"observation_space\.low must be a list of {N_OBS} bounds",
    ),
    "observation_space_dtype": (
        set_space("observation_space", "dtype", "object"),
        "agent.json",
        r"observation_space\.dtype must be float32 or float64",
    ),
    "action_space_nan_bound": (
        settings(lambda s: s["action_space"]["low"].__setitem__(1, "nan")),
        "agent.json",
        r"action_space\.low\[1\] must be a number",
    ),
    "action_space_low_above_high": (
        settings(lambda s: s["action_space"]["low"].__setitem__(0, 2.0)),
        "agent.json",
        r"action_space\.low\[0\] is above action_space\.high\[0\]",
    ),
    "action_space_extra_key": (
        set_space("action_space", "__class__", "Dict"),
        "agent.json",
        r"action_space must be an object with exactly the keys",
    ),
    "json_not_an_object": (
        settings_text(b"[1, 2]"),
        "agent.json",
        r"must hold a JSON object \(the settings\), got list",
    ),
    "json_not_utf8": (
        settings_text(b'{"format": 1, "name": "\xff\xfe"}'),
        "agent.json",
        r"is not UTF-8 text",
    ),
    "json_invalid": (settings_text(b'{"format": 1,'), "agent.json", r"is not valid JSON"),
    "json_nan": (
        settings_text(b'{"format": NaN}'),
        "agent.json",
        r"is not valid JSON \(NaN is not strict JSON\)",
    ),
    "json_nested_too_deep": (settings_text(b"[" * 200_000), "agent.json", r"is not valid JSON"),
    "json_too_large": (
        settings_text(b" " * (2 << 20) + b"{}"),
        "agent.json",
        r"[\d,]+ bytes, more than an agent's may hold \(1,048,576\)",
    ),
    "tensor_missing": (
        tensors(lambda s: s.pop("log_std")),
        "policy.safetensors",
        r"missing \['log_std'\], extra \[\]",
    ),
    "tensor_extra": (
        tensors(lambda s: s.__setitem__("payload", torch.zeros(3))),
        "policy.safetensors",
        r"missing \[\], extra \['payload'\]",
    ),
    "tensor_wrong_dtype": (
        tensors(lambda s: s.__setitem__("log_std", s["log_std"].double())),
        "policy.safetensors",
        r"tensor 'log_std' is F64 of shape \([\d, ]+\), the policy's is F32",
    ),
    "tensor_wrong_shape": (
        tensors(lambda s: s.__setitem__("action_net.weight", torch.zeros(64, 4))),
        "policy.safetensors",
        r"tensor 'action_net\.weight' is F32 of shape \(64, 4\), the policy's is F32 of shape \(4, 64\)",
    ),
    "tensor_nan": (
        tensors(nan_weight),
        "policy.safetensors",
        r"tensor 'action_net\.weight' holds non-finite values",
    ),
    "tensors_truncated": (
        tensor_bytes(lambda data: data[: len(data) // 2]),
        "policy.safetensors",
        r"is not a readable safetensors file",
    ),
    "tensors_garbage": (
        tensor_bytes(lambda data: b"\xff" * 100),
        "policy.safetensors",
        r"is not a readable safetensors file",
    ),
    "tensors_empty": (
        tensor_bytes(lambda data: b""),
        "policy.safetensors",
        r"is not a readable safetensors file",
    ),
    "link_settings_out": (link_out("agent.json"), "agent.json", r"is a symbolic link"),
    "link_tensors_out": (link_out("policy.safetensors"), "policy.safetensors", r"is a symbolic link"),
    "folder_for_a_file": (
        replace_by_folder("normalization.npz"),
        "normalization.npz",
        r"is not a plain file",
    ),
    "file_missing": (remove("normalization.npz"), "normalization.npz", r"normalization\.npz: missing"),
    "npz_object_array": (
        statistics(mean=np.array([{"__reduce__": "os.system"}] * N_OBS, dtype=object)),
        "normalization.npz",
        r"mean is an object array",
    ),
    "npz_wrong_shape": (
        statistics(mean=np.zeros(3)),
        "normalization.npz",
        rf"mean is float64 of shape \(3,\), expected float32 or float64 of shape \({N_OBS},\)",
    ),
    "npz_declared_huge_shape": (
        huge_npy_header,
        "normalization.npz",
        r"mean is float64 of shape \(10000000000,\)",
    ),
    "npz_int_dtype": (
        statistics(var=np.ones(N_OBS, dtype=np.int64)),
        "normalization.npz",
        r"var is int64 .* expected float32 or float64",
    ),
    "npz_nan": (
        statistics(mean=np.full(N_OBS, np.nan)),
        "normalization.npz",
        r"mean holds non-finite values",
    ),
    "npz_negative_var": (
        statistics(var=-np.ones(N_OBS)),
        "normalization.npz",
        r"var holds negative values",
    ),
    "npz_zero_epsilon": (statistics(epsilon=0.0), "normalization.npz", r"epsilon must be > 0"),
    "npz_missing_array": (statistics(clip_obs=None), "normalization.npz", r"lacks the array 'clip_obs'"),
    "npz_missing_mean": (
        statistics(mean=None),
        "normalization.npz",
        r"norm_obs is true but it lacks \['mean'\]",
    ),
    "npz_extra_array": (
        statistics(payload=np.zeros(1)),
        "normalization.npz",
        r"unknown array 'payload\.npy'",
    ),
    "npz_not_a_zip": (
        lambda folder: (folder / "normalization.npz").write_bytes(b"\x93NUMPY"),
        "normalization.npz",
        r"is not a readable \.npz archive",
    ),
}


@pytest.fixture(params=sorted(CASES))
def bad_folder(request, tmp_path):
    """A copy of ppo-hover corrupted as ``CASES`` says; (folder, file, field pattern)."""
    corrupt, file, field = CASES[request.param]
    folder = copy_agent(tmp_path)
    corrupt(folder)
    return folder, file, field


def assert_names_the_cause(message: str, file: str, field: str) -> None:
    assert file in message, message
    assert re.search(field, message), message


def test_load_agent_refuses_it(bad_folder):
    folder, file, field = bad_folder
    with pytest.raises(ValueError) as error:
        load_agent(folder)
    assert_names_the_cause(str(error.value), str(folder / file), field)


def test_resolve_refuses_it(bad_folder):
    folder, file, field = bad_folder
    with pytest.raises(ValueError) as error:
        resolve(str(folder))
    message = str(error.value)
    assert message.startswith(f"policy {str(folder)!r}: ")
    assert_names_the_cause(message, file, field)


def test_the_commands_refuse_it_with_an_error_line(bad_folder, tmp_path, capsys):
    folder, file, field = bad_folder
    commands = {
        "record": ["record", "--policy", str(folder), "--out", str(tmp_path / "x.gif")],
        "eval": ["eval", str(folder), "--episodes", "1", "--out", str(tmp_path / "eval")],
        "benchmark": ["benchmark", "--policy", str(folder), "--out", str(tmp_path / "bench")],
    }
    for command, argv in commands.items():
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"quadenv {command}: error: policy ") and "Traceback" not in err
        assert_names_the_cause(err, file, field)
    assert main(["export", str(folder), "--format", "numpy", "--out", str(tmp_path / "np")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadenv export: error: ") and "Traceback" not in err
    assert_names_the_cause(err, file, field)
    assert not any((tmp_path / name).exists() for name in ("x.gif", "eval", "bench", "np"))


@pytest.fixture
def payload(tmp_path, monkeypatch):
    """The path whose existence says that the module ``PAYLOAD`` (importable now) was imported."""
    modules = tmp_path / "modules"
    modules.mkdir()
    mark = tmp_path / "payload-ran"
    (modules / f"{PAYLOAD}.py").write_text(f"open({str(mark)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(modules))
    monkeypatch.delitem(sys.modules, "this", raising=False)
    yield mark
    sys.modules.pop(PAYLOAD, None)


@pytest.mark.parametrize("env_id", [f"{PAYLOAD}:Hover-v0", "this:Hover"])
def test_a_module_prefix_is_never_imported(env_id, payload, tmp_path, capsys):
    folder = copy_agent(tmp_path)
    set_field("env_id", env_id)(folder)
    run = tmp_path / "run"  # a run folder whose config.yaml names the module
    (run / "checkpoints").mkdir(parents=True)
    config = (SHIPPED / "config.yaml").read_text().replace("quadenv/Hover-v0", env_id)
    (run / "config.yaml").write_text(config)
    (run / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match="names a module to import"):
        load_agent(folder)
    with pytest.raises(ValueError, match="names a module to import"):
        resolve(str(folder))
    with pytest.raises(ValueError, match=r"config\.yaml: env_id .* names a module to import"):
        load_agent(run / "model.zip")
    assert main(["record", "--policy", str(folder), "--out", str(tmp_path / "x.gif")]) == 2
    assert main(["eval", str(folder), "--episodes", "1", "--out", str(tmp_path / "eval")]) == 2
    assert main(["benchmark", "--policy", str(folder), "--out", str(tmp_path / "bench")]) == 2
    assert main(["export", str(folder), "--format", "numpy", "--out", str(tmp_path / "np")]) == 2
    assert main(["train", "--resume", str(run), "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert err.count("names a module to import") == 5 and f"{run / 'config.yaml'}: env_id" in err
    assert "Beautiful is better than ugly" not in out + err  # this's import prints the Zen
    assert "this" not in sys.modules and PAYLOAD not in sys.modules and not payload.exists()


def test_the_payload_marks_its_import(payload):
    """The detector of the test above detects: Gymnasium imports the module of such an id."""
    import gymnasium

    with pytest.raises(gymnasium.error.Error):
        gymnasium.make(f"{PAYLOAD}:Hover-v0")
    assert payload.exists()


def test_resume_refuses_an_unregistered_env_id(tmp_path, capsys):
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    config = (SHIPPED / "config.yaml").read_text().replace("quadenv/Hover-v0", "quadenv/Nowhere-v0")
    (run / "config.yaml").write_text(config)
    assert main(["train", "--resume", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"quadenv train: error: {run / 'config.yaml'}: env_id 'quadenv/Nowhere-v0'")
    assert "not a registered env id" in err


@pytest.mark.parametrize(
    "net_arch",
    [{"pi": [10**9], "vf": [64]}, {"pi": [4096] * 8, "vf": [4096] * 8}, [2048] * 8],
    ids=["a_billion_units", "widest_and_deepest", "within_the_layer_bounds_over_the_budget"],
)
def test_a_huge_net_is_refused_before_anything_is_built(net_arch, tmp_path, monkeypatch):
    from stable_baselines3.common.policies import ActorCriticPolicy

    built = []
    init = ActorCriticPolicy.__init__

    def counting_init(self, *args, **kwargs):
        built.append(kwargs.get("net_arch"))
        init(self, *args, **kwargs)

    monkeypatch.setattr(ActorCriticPolicy, "__init__", counting_init)
    load_agent(SHIPPED)  # the count sees a policy being built
    assert len(built) == 1
    folder = copy_agent(tmp_path)
    set_kwarg("net_arch", net_arch)(folder)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ValueError, match=r"agent\.json: policy_kwargs\.net_arch"):
        load_agent(folder)
    assert len(built) == 1  # nothing built for the huge one
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak_kib < 64 * 1024


OBS = spaces.Box(-np.inf, np.inf, (N_OBS,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (4,), np.float32)
VARIANTS = {
    "ActorCriticPolicy": [{}, {"net_arch": []}, {"net_arch": [7, 5], "activation_fn": "ReLU"},
                          {"use_sde": True, "full_std": False, "log_std_init": -2.0},
                          {"use_sde": True, "squash_output": True, "net_arch": {"pi": [8]}},
                          {"share_features_extractor": False, "optimizer_kwargs": {"eps": 1e-5}}],
    "SACPolicy": [{}, {"net_arch": {"pi": [16], "qf": [8, 8]}, "n_critics": 3},
                  {"use_sde": True, "clip_mean": 1.5, "activation_fn": "ELU"}],
    "TD3Policy": [{}, {"net_arch": [12, 6], "n_critics": 1, "activation_fn": "LeakyReLU"}],
}  # fmt: skip
ALGOS = {"ActorCriticPolicy": "PPO", "SACPolicy": "SAC", "TD3Policy": "TD3"}


def sb3_policy(cls_name: str, json_kwargs: dict):
    schema = POLICY_SCHEMAS[cls_name]
    cls = getattr(importlib.import_module(schema.module), cls_name)
    kwargs = dict(json_kwargs)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = getattr(torch.nn, kwargs["activation_fn"])
    return cls(OBS, ACT, lambda _: 0.0, **kwargs), kwargs


@pytest.mark.parametrize(
    "cls_name, json_kwargs", [(c, v) for c, variants in VARIANTS.items() for v in variants]
)
def test_the_parameter_bound_covers_what_sb3_builds(cls_name, json_kwargs):
    schema = POLICY_SCHEMAS[cls_name]
    policy, _ = sb3_policy(cls_name, json_kwargs)
    built = sum(t.numel() for t in policy.state_dict().values())
    net_arch = json_kwargs.get("net_arch", list(schema.default_net_arch))
    actor, critic = agents._net_arch(schema, net_arch)
    assert built <= schema.parameters(actor, critic, json_kwargs, N_OBS, 4) <= 1.1 * built + 100


@pytest.mark.parametrize(
    "cls_name, json_kwargs", [(c, v) for c, variants in VARIANTS.items() for v in variants]
)
def test_every_exported_policy_loads_and_acts_as_it(cls_name, json_kwargs, tmp_path):
    torch.manual_seed(0)
    policy, kwargs = sb3_policy(cls_name, json_kwargs)
    policy.set_training_mode(False)
    model_class = type(ALGOS[cls_name], (), {})  # export_agent reads the algorithm's name
    model = model_class()
    model.__dict__.update(policy=policy, policy_kwargs=kwargs, observation_space=OBS,
                          action_space=ACT, use_sde=False)  # fmt: skip
    rms = SimpleNamespace(mean=np.full(N_OBS, 0.5), var=np.full(N_OBS, 4.0))
    stats = SimpleNamespace(norm_obs=True, clip_obs=5.0, epsilon=1e-8, obs_rms=rms)
    folder = export_agent(model, stats, tmp_path / "agent", env_id="quadenv/Hover-v0", env_kwargs={})
    agent = load_agent(folder)
    obs = np.random.default_rng(0).normal(size=(8, N_OBS)).astype(np.float32)
    expected, _ = policy.predict(agent.normalize(obs), deterministic=True)
    np.testing.assert_array_equal(agent.predict(obs)[0], expected)
    np.testing.assert_allclose(
        agent.normalize(obs[:1]), np.clip((obs[:1] - 0.5) / 2.0, -5, 5), rtol=1e-6
    )


def test_export_writes_only_what_loads(tmp_path):
    policy, kwargs = sb3_policy("ActorCriticPolicy", {})
    model = type("PPO", (), {})()
    model.__dict__.update(policy=policy, policy_kwargs={"features_extractor_kwargs": {}},
                          observation_space=OBS, action_space=ACT)  # fmt: skip
    with pytest.raises(ValueError, match=r"agent\.json: policy_kwargs\.features_extractor_kwargs"):
        export_agent(model, None, tmp_path / "agent", env_id="quadenv/Hover-v0", env_kwargs={})
    assert not (tmp_path / "agent").exists()
    model.policy_kwargs = {}
    folder = export_agent(model, None, tmp_path / "agent", env_id="my_tasks:quadenv/Hover-v0",
                          env_kwargs={})  # fmt: skip
    assert load_agent(folder).env_id == "quadenv/Hover-v0"  # the registered id, no module
