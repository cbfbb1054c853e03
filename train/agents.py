"""Trained agents as policies: exported without pickles, loaded as the baselines are used.

An exported agent is a folder of three plain files:

``policy.safetensors``
    the SB3 policy's weights (``state_dict``) as tensors;
``normalization.npz``
    the ``VecNormalize`` observation statistics (``mean``, ``var``, ``clip_obs``, ``epsilon``,
    ``norm_obs``);
``agent.json``
    the settings: algorithm, policy class and its keyword arguments, the spaces, the env id and
    the env keywords of the agent's interface (``action_mode``, ``include_last_action``, ...),
    and how it was trained (command, config, wall time, env steps, machine).

Loading them runs no code from the files: the policy is built from its class and keywords and
the tensors are copied in. :func:`load_agent` also takes an SB3 ``.zip`` (with a
``vecnormalize.pkl`` beside it, or in a run folder); SB3's zip format and VecNormalize's pickle
can run arbitrary code when loaded, so load only files you trust.

:class:`Agent` has SB3's ``predict(observation, state, episode_start, deterministic)`` for one
observation or a batch, so the benchmark and evaluation treat agents and baselines alike.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

AGENT_FILES = ("agent.json", "policy.safetensors", "normalization.npz")
# the repository's agents/ folder, installed as quadenv/train/shipped_agents
_CHECKOUT_AGENTS = Path(__file__).resolve().parent.parent / "agents"
SHIPPED_ROOT = (
    _CHECKOUT_AGENTS if _CHECKOUT_AGENTS.is_dir() else Path(__file__).resolve().parent / "shipped_agents"
)
FORMAT_VERSION = 1

# the SB3 policy classes an agent may use, by name: nothing else is ever instantiated
_POLICY_CLASSES = {
    "ActorCriticPolicy": "stable_baselines3.common.policies",
    "SACPolicy": "stable_baselines3.sac.policies",
    "TD3Policy": "stable_baselines3.td3.policies",
}
_ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU")


def shipped_agents() -> dict[str, Path]:
    """The agents shipped with quadenv, name -> folder (the repository's ``agents/<name>``)."""
    if not SHIPPED_ROOT.is_dir():
        return {}
    return {
        p.name: p for p in sorted(SHIPPED_ROOT.iterdir()) if p.is_dir() and (p / "agent.json").is_file()
    }


@dataclass
class Agent:
    """A trained policy with the observation normalisation it was trained with."""

    name: str
    env_id: str
    env_kwargs: dict
    algo: str
    policy: Any  # an SB3 BasePolicy (torch module)
    obs_mean: np.ndarray | None
    obs_var: np.ndarray | None
    clip_obs: float
    epsilon: float
    info: dict

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """VecNormalize's observation transform with the training statistics."""
        obs = np.asarray(observation, dtype=np.float64)
        if self.obs_mean is None:
            return obs.astype(np.float32)
        scaled = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action(s) for ``observation`` (obs_dim,) or (N, obs_dim); returns (action, state)."""
        obs = np.asarray(observation)
        expected = self.policy.observation_space.shape
        if obs.shape[-1:] != expected or obs.ndim not in (1, 2):
            raise ValueError(
                f"observation must have shape {expected} or (N, {expected[0]}), got {obs.shape}"
            )
        action, _ = self.policy.predict(self.normalize(obs), deterministic=deterministic)
        return action, state

    def __repr__(self) -> str:
        return f"Agent({self.name!r}, {self.algo}, {self.env_id}, {self.env_kwargs})"


def _space_to_json(space) -> dict:
    def bounds(values) -> list:  # strict JSON has no infinities: "inf" and "-inf" as strings
        return [v if np.isfinite(v) else str(v) for v in np.asarray(values, dtype=float).ravel()]

    return {
        "shape": list(space.shape),
        "low": bounds(space.low),
        "high": bounds(space.high),
        "dtype": str(space.dtype),
    }


def _space_from_json(data: dict):
    from gymnasium import spaces

    shape = tuple(data["shape"])
    low = np.array([float(v) for v in data["low"]], dtype=data["dtype"]).reshape(shape)
    high = np.array([float(v) for v in data["high"]], dtype=data["dtype"]).reshape(shape)
    return spaces.Box(low, high, shape, np.dtype(data["dtype"]))


def _kwargs_to_json(kwargs: dict) -> dict:
    out = {}
    for key, value in kwargs.items():
        if key == "activation_fn":
            value = value.__name__
        elif key == "net_arch" and isinstance(value, dict):
            value = {k: list(v) for k, v in value.items()}
        elif isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, (str, int, float, bool, list, dict, type(None))):
            raise ValueError(f"policy keyword {key}={value!r} cannot be exported as JSON")
        out[key] = value
    return out


def _kwargs_from_json(kwargs: dict) -> dict:
    import torch

    out = dict(kwargs)
    if "activation_fn" in out:
        name = out["activation_fn"]
        if name not in _ACTIVATIONS:
            raise ValueError(f"agent.json: activation_fn must be one of {_ACTIVATIONS}, got {name!r}")
        out["activation_fn"] = getattr(torch.nn, name)
    return out


def export_agent(model, vecnormalize, path: str | Path, *, env_id: str, env_kwargs: dict,
                 training: dict | None = None, name: str | None = None) -> Path:  # fmt: skip
    """Write ``model`` (an SB3 algorithm) and the observation statistics of ``vecnormalize`` (a
    ``VecNormalize``, or None) as an agent folder at ``path``; returns the folder."""
    from safetensors.torch import save_file

    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    policy = model.policy
    cls = type(policy).__name__
    if cls not in _POLICY_CLASSES:
        raise ValueError(f"cannot export a {cls}; supported: {sorted(_POLICY_CLASSES)}")
    state = {k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items()}
    save_file(state, str(folder / "policy.safetensors"))
    stats: dict[str, Any] = {"norm_obs": False, "clip_obs": 10.0, "epsilon": 1e-8}
    if vecnormalize is not None and vecnormalize.norm_obs:
        stats = {
            "norm_obs": True,
            "mean": vecnormalize.obs_rms.mean,
            "var": vecnormalize.obs_rms.var,
            "clip_obs": vecnormalize.clip_obs,
            "epsilon": vecnormalize.epsilon,
        }
    np.savez(folder / "normalization.npz", **stats)
    policy_kwargs = dict(model.policy_kwargs)
    if getattr(model, "use_sde", False):
        policy_kwargs["use_sde"] = True
    settings = {
        "format": FORMAT_VERSION,
        "name": name or folder.name,
        "algo": type(model).__name__.lower(),
        "policy_class": cls,
        "policy_kwargs": _kwargs_to_json(policy_kwargs),
        "observation_space": _space_to_json(model.observation_space),
        "action_space": _space_to_json(model.action_space),
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "training": training or {},
    }
    with open(folder / "agent.json", "w") as f:
        json.dump(settings, f, indent=2, default=str)
        f.write("\n")
    return folder


def load_agent(source: str | Path) -> Agent:
    """An agent from a shipped name (:func:`shipped_agents`), an agent folder, a run folder
    (its ``agent/``), or an SB3 ``.zip`` (trusted: unpickled) with its ``vecnormalize.pkl``."""
    shipped = shipped_agents()
    if isinstance(source, str) and source in shipped:
        return _load_folder(shipped[source])
    path = Path(source)
    if path.is_dir() and (path / "agent.json").is_file():
        return _load_folder(path)
    if path.is_dir() and (path / "agent" / "agent.json").is_file():
        return _load_folder(path / "agent")
    if path.suffix == ".zip" and path.is_file():
        return _load_zip(path)
    raise ValueError(
        f"agent {str(source)!r} is not a shipped agent ({sorted(shipped)}), an agent or run folder,"
        " or an SB3 .zip"
    )


def _load_folder(folder: Path) -> Agent:
    import importlib

    import torch
    from safetensors.torch import load_file

    missing = [f for f in AGENT_FILES if not (folder / f).is_file()]
    if missing:
        raise ValueError(f"agent folder {folder} lacks {missing}")
    with open(folder / "agent.json") as f:
        settings = json.load(f)
    if settings.get("format") != FORMAT_VERSION:
        raise ValueError(
            f"{folder}/agent.json: format {settings.get('format')!r}, expected {FORMAT_VERSION}"
        )
    cls_name = settings["policy_class"]
    if cls_name not in _POLICY_CLASSES:
        raise ValueError(f"{folder}/agent.json: unknown policy_class {cls_name!r}")
    cls = getattr(importlib.import_module(_POLICY_CLASSES[cls_name]), cls_name)
    policy = cls(
        _space_from_json(settings["observation_space"]),
        _space_from_json(settings["action_space"]),
        lambda _: 0.0,  # the optimiser's learning rate: unused by a loaded policy
        **_kwargs_from_json(settings["policy_kwargs"]),
    )
    policy.load_state_dict(load_file(str(folder / "policy.safetensors")))
    policy.set_training_mode(False)
    policy.to(torch.device("cpu"))
    with np.load(folder / "normalization.npz", allow_pickle=False) as stats:
        norm = bool(stats["norm_obs"])
        mean = stats["mean"] if norm else None
        var = stats["var"] if norm else None
        clip, eps = float(stats["clip_obs"]), float(stats["epsilon"])
    return Agent(
        name=settings.get("name", folder.name), env_id=settings["env_id"],
        env_kwargs=dict(settings.get("env_kwargs") or {}), algo=settings["algo"], policy=policy,
        obs_mean=mean, obs_var=var, clip_obs=clip, epsilon=eps, info=settings.get("training", {}),
    )  # fmt: skip


def _load_zip(path: Path) -> Agent:
    """An SB3 zip (and the VecNormalize pickle beside it): both are unpickled, so trusted."""
    import pickle

    from quadenv.train.training import algorithm_class, config_from_run

    algo = None
    run_dir = path.parent
    config = None
    if (run_dir / "config.yaml").is_file():
        config = config_from_run(run_dir)
        algo = config.algo
    if algo is None:
        raise ValueError(
            f"{path}: an SB3 zip is loaded from its run folder (config.yaml beside it says the "
            "algorithm and env)"
        )
    model = algorithm_class(algo).load(str(path), device="cpu")
    stats_path = run_dir / (
        "best_vecnormalize.pkl" if path.name == "best_model.zip" else "vecnormalize.pkl"
    )
    mean = var = None
    clip, eps = 10.0, 1e-8
    if stats_path.is_file():
        with open(stats_path, "rb") as f:
            stats = pickle.load(f)  # trusted, as the zip is
        if stats.norm_obs:
            mean, var, clip, eps = stats.obs_rms.mean, stats.obs_rms.var, stats.clip_obs, stats.epsilon
    model.policy.set_training_mode(False)
    return Agent(
        name=path.stem, env_id=config.env_id, env_kwargs=dict(config.env_kwargs), algo=algo,
        policy=model.policy, obs_mean=mean, obs_var=var, clip_obs=clip, epsilon=eps, info={},
    )  # fmt: skip
