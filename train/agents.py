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

A folder is data only: loading it imports and runs nothing that its files name, and its memory is
bounded before anything is built. Every file is checked as a schema first (:func:`load_agent`;
the limits are the constants below), and any file that fails is refused with a ``ValueError``
naming the file and the field: the three must be plain files in the folder (no links); the env id
must be registered already, without a module prefix (:func:`check_env_id`); the policy class one
of :data:`POLICY_SCHEMAS`, with only the keywords it lists, of the right types and within bounds,
and the network's parameters counted before it is built; the spaces one-dimensional and small;
the tensors exactly the built policy's (names, shapes, dtypes) and finite; the statistics arrays
of the observation's shape, float, finite, ``var >= 0``, and never object arrays.

:func:`load_agent` also takes an SB3 ``.zip`` (with a ``vecnormalize.pkl`` beside it, or in a run
folder); SB3's zip format and VecNormalize's pickle can run arbitrary code when loaded, so load
only files you trust.

:class:`Agent` has SB3's ``predict(observation, state, episode_start, deterministic)`` for one
observation or a batch, so the benchmark and evaluation treat agents and baselines alike.
"""

from __future__ import annotations

import itertools
import json
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadenv.train.backends import TORCH_ACTIVATIONS as _ACTIVATIONS

AGENT_FILES = ("agent.json", "policy.safetensors", "normalization.npz")
# the repository's agents/ folder, installed as quadenv/train/shipped_agents
_CHECKOUT_AGENTS = Path(__file__).resolve().parent.parent / "agents"
SHIPPED_ROOT = (
    _CHECKOUT_AGENTS if _CHECKOUT_AGENTS.is_dir() else Path(__file__).resolve().parent / "shipped_agents"
)
FORMAT_VERSION = 1


# What an agent folder may hold. Nothing is read whole, allocated or built before the part of
# the folder it depends on passes these, so a folder cannot make loading take more memory than
# they allow (about MAX_PARAMETERS float32 twice: the built policy and the tensors read).
MAX_SETTINGS_BYTES = 1 << 20  # agent.json: a shipped one is ~2.6 kB, most of it the training summary
MAX_NORMALIZATION_BYTES = 1 << 20  # normalization.npz: two rows of MAX_SPACE_SIZE float64 (16 kB)
MAX_SAFETENSORS_HEADER = 1 << 20  # policy.safetensors' JSON header: ~100 bytes a tensor
# entries of an observation or action: quadenv's largest observation has 37 (track, with its last
# action), its actions 4; the room is for a user's task
MAX_SPACE_SIZE = 1024
MAX_LAYERS = 8  # hidden layers of each network: SB3's defaults have 2
MAX_UNITS = 4096  # units of each layer: SB3's defaults have 64 (PPO) to 400 (TD3)
MAX_CRITICS = 10  # n_critics: SB3's default is 2, critic ensembles (REDQ) use 10
# every tensor of the policy together: 64 MiB in float32, ~20x SB3's largest default (TD3's
# (400, 300) with its target networks, ~0.8 M) and ~1600x a shipped agent (~10 k)
MAX_PARAMETERS = 1 << 24


def _mlp_parameters(sizes: list[int]) -> int:
    """The weights and biases of linear layers between consecutive ``sizes``."""
    return sum((a + 1) * b for a, b in itertools.pairwise(sizes))


def _actor_critic_parameters(pi: list[int], vf: list[int], kwargs: dict, n_obs: int,
                             n_act: int) -> int:  # fmt: skip
    # the policy MLP with its action head, log_std, the value MLP with its head; the features
    # extractor (Flatten) has none. log_std is (action,) for a Gaussian, and under gSDE a
    # (latent, action) matrix, or (latent, 1) without full_std
    latent = pi[-1] if pi else n_obs
    if kwargs.get("use_sde", False):
        log_std = latent * (n_act if kwargs.get("full_std", True) else 1)
    else:
        log_std = n_act
    return _mlp_parameters([n_obs, *pi, n_act]) + log_std + _mlp_parameters([n_obs, *vf, 1])


def _sac_parameters(pi: list[int], qf: list[int], kwargs: dict, n_obs: int, n_act: int) -> int:
    # the actor (its MLP, the mean and the log_std heads), n_critics Q-networks and their targets
    latent = pi[-1] if pi else n_obs
    critics = 2 * kwargs.get("n_critics", 2) * _mlp_parameters([n_obs + n_act, *qf, 1])
    return _mlp_parameters([n_obs, *pi, n_act]) + n_act * (latent + 1) + critics


def _td3_parameters(pi: list[int], qf: list[int], kwargs: dict, n_obs: int, n_act: int) -> int:
    # the actor and its target, n_critics Q-networks and their targets
    critics = 2 * kwargs.get("n_critics", 2) * _mlp_parameters([n_obs + n_act, *qf, 1])
    return 2 * _mlp_parameters([n_obs, *pi, n_act]) + critics


@dataclass(frozen=True)
class PolicySchema:
    """What an agent of one policy class may hold in ``agent.json``.

    ``module``: where the class is (nothing else is ever instantiated); ``algos``: the algorithms
    that train it (``agent.json``'s ``algo``); ``kwargs``: the ``policy_kwargs`` it takes, the
    JSON-valued keywords of its constructor (all that :func:`export_agent` can write; each is
    checked by :data:`POLICY_KWARGS`); ``net_arch_keys``: the actor's and the critic's key of a
    ``net_arch`` mapping (a list is both); ``default_net_arch``: the class's own default;
    ``parameters(actor, critic, kwargs, n_obs, n_act)``: an upper bound of the parameters it
    builds (``MAX_PARAMETERS``), counted before anything is built."""

    module: str
    algos: tuple[str, ...]
    kwargs: frozenset[str]
    net_arch_keys: tuple[str, str]
    default_net_arch: tuple[int, ...]
    parameters: Callable[[list[int], list[int], dict, int, int], int]


_SB3_KWARGS = frozenset(
    {"net_arch", "activation_fn", "share_features_extractor", "normalize_images", "optimizer_kwargs"}
)
# the policy classes an agent may use, by name
POLICY_SCHEMAS = {
    "ActorCriticPolicy": PolicySchema(
        "stable_baselines3.common.policies", ("ppo", "a2c"),
        _SB3_KWARGS
        | {"ortho_init", "use_sde", "log_std_init", "full_std", "use_expln", "squash_output"},
        ("pi", "vf"), (64, 64), _actor_critic_parameters,
    ),
    "SACPolicy": PolicySchema(
        "stable_baselines3.sac.policies", ("sac",),
        _SB3_KWARGS | {"use_sde", "log_std_init", "use_expln", "clip_mean", "n_critics"},
        ("pi", "qf"), (256, 256), _sac_parameters,
    ),
    "TD3Policy": PolicySchema(
        "stable_baselines3.td3.policies", ("td3", "ddpg"), _SB3_KWARGS | {"n_critics"},
        ("pi", "qf"), (400, 300), _td3_parameters,
    ),
}  # fmt: skip


def _short(value: Any) -> str:
    """``repr(value)``, cut to a line: a message never carries a whole file."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _boolean(field: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{field} must be true or false, got {_short(value)}")
    return value


def _number(field: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    """A JSON number in ``[low, high]`` (``(low, high]`` where ``low_open``); the bounds are finite,
    so that a huge integer fails the comparison instead of overflowing a float."""
    number = (isinstance(value, (int, float)) and not isinstance(value, bool)
              and (low < value if low_open else low <= value) and value <= high)  # fmt: skip
    if not number:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
        raise ValueError(f"{field} must be a number in {interval}, got {_short(value)}")
    return float(value)


def _layers(field: str, value: Any) -> list[int]:
    if not (isinstance(value, list) and len(value) <= MAX_LAYERS
            and all(_is_int(v) and 1 <= v <= MAX_UNITS for v in value)):  # fmt: skip
        raise ValueError(
            f"{field} must be a list of at most {MAX_LAYERS} layer sizes in 1..{MAX_UNITS},"
            f" got {_short(value)}"
        )
    return list(value)


def _activation(field: str, value: Any) -> str:
    if value not in _ACTIVATIONS:
        raise ValueError(f"{field} must be one of {_ACTIVATIONS}, got {_short(value)}")
    return value


def _count(field: str, value: Any, high: int) -> int:
    if not (_is_int(value) and 1 <= value <= high):
        raise ValueError(f"{field} must be an integer in 1..{high}, got {_short(value)}")
    return value


def _betas(field: str, value: Any) -> list[float]:
    if not (isinstance(value, list) and len(value) == 2):
        raise ValueError(f"{field} must be a pair of numbers, got {_short(value)}")
    return [_number(f"{field}[{i}]", beta, 0.0, 1.0) for i, beta in enumerate(value)]


def _optimizer_kwargs(field: str, value: Any) -> dict:
    # Adam's settings (SB3's optimiser, built with the policy though a loaded one never steps it)
    checks = {
        "eps": lambda f, v: _number(f, v, 0.0, 1.0),
        "weight_decay": lambda f, v: _number(f, v, 0.0, 1.0),
        "amsgrad": _boolean,
        "betas": _betas,
    }
    if not isinstance(value, dict):
        raise ValueError(f"{field} must be an object, got {_short(value)}")
    for key, item in value.items():
        if key not in checks:
            raise ValueError(f"{field}.{key} is not an optimiser setting ({sorted(checks)})")
        checks[key](f"{field}.{key}", item)
    return value


# each policy keyword an agent may hold -> its check (field name, JSON value); net_arch's layers
# are checked by _net_arch, which knows the class's keys
POLICY_KWARGS: dict[str, Callable[[str, Any], Any]] = {
    "activation_fn": _activation,
    "ortho_init": _boolean,
    "use_sde": _boolean,
    "full_std": _boolean,
    "use_expln": _boolean,
    "squash_output": _boolean,
    "share_features_extractor": _boolean,
    "normalize_images": _boolean,
    # the initial log of the action noise's standard deviation: e^20 spans any action's scale
    "log_std_init": lambda field, value: _number(field, value, -20.0, 20.0),
    "clip_mean": lambda field, value: _number(field, value, 0.0, 1e3, low_open=True),
    "n_critics": lambda field, value: _count(field, value, MAX_CRITICS),
    "optimizer_kwargs": _optimizer_kwargs,
}


def _net_arch(schema: PolicySchema, value: Any) -> tuple[list[int], list[int]]:
    """The actor's and the critic's hidden layers of a ``net_arch`` (a list is both)."""
    if isinstance(value, list):
        layers = _layers("policy_kwargs.net_arch", value)
        return layers, layers
    if not isinstance(value, dict) or not set(value) <= set(schema.net_arch_keys):
        raise ValueError(
            f"policy_kwargs.net_arch must be a list of layer sizes or an object with keys"
            f" {list(schema.net_arch_keys)}, got {_short(value)}"
        )
    actor, critic = schema.net_arch_keys
    return (
        _layers(f"policy_kwargs.net_arch.{actor}", value.get(actor, [])),
        _layers(f"policy_kwargs.net_arch.{critic}", value.get(critic, [])),
    )


def _bound(field: str, value: Any) -> float:
    """A space bound: a finite number, or ``"inf"`` / ``"-inf"`` (strict JSON has no infinities)."""
    if value in ("inf", "-inf"):
        return float(value)
    return _number(field, value, -1e300, 1e300)


def _check_space(field: str, data: Any) -> dict:
    """A one-dimensional ``Box`` as :func:`_space_to_json` writes it."""
    keys = ("shape", "low", "high", "dtype")
    if not isinstance(data, dict) or set(data) != set(keys):
        raise ValueError(f"{field} must be an object with exactly the keys {list(keys)}")
    shape = data["shape"]
    if not (isinstance(shape, list) and len(shape) == 1 and _is_int(shape[0])
            and 1 <= shape[0] <= MAX_SPACE_SIZE):  # fmt: skip
        raise ValueError(f"{field}.shape must be [n] with n in 1..{MAX_SPACE_SIZE}, got {_short(shape)}")
    if data["dtype"] not in ("float32", "float64"):
        raise ValueError(f"{field}.dtype must be float32 or float64, got {_short(data['dtype'])}")
    bounds = {}
    for key in ("low", "high"):
        values = data[key]
        if not isinstance(values, list) or len(values) != shape[0]:
            raise ValueError(f"{field}.{key} must be a list of {shape[0]} bounds, got {_short(values)}")
        bounds[key] = np.array([_bound(f"{field}.{key}[{i}]", v) for i, v in enumerate(values)])
    above = np.flatnonzero(bounds["low"] > bounds["high"])
    if above.size:
        raise ValueError(f"{field}.low[{above[0]}] is above {field}.high[{above[0]}]")
    return data


def check_env_id(env_id: Any, field: str = "env_id") -> str:
    """``env_id`` if it is an id in Gymnasium's registry written without a module prefix;
    ``ValueError`` naming ``field`` otherwise.

    ``gymnasium.make("module:Env-v0")`` imports ``module`` first, running its code, so an env id
    read from a file (an agent's ``agent.json``, a run's ``config.yaml``) must name an env this
    process has registered already: quadenv's (registered on ``import quadenv``), or a user's
    task whose module the user imported."""
    import gymnasium

    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"{field} must be an env id such as quadenv/Hover-v0, got {_short(env_id)}")
    if ":" in env_id:
        raise ValueError(
            f"{field} {_short(env_id)} names a module to import (before the ':'); it must be a"
            " registered env id such as quadenv/Hover-v0"
        )
    if env_id not in gymnasium.registry:
        quadenv_ids = sorted(k for k in gymnasium.registry if k.startswith("quadenv/"))
        raise ValueError(
            f"{field} {_short(env_id)} is not a registered env id (quadenv's: {quadenv_ids})"
        )
    return env_id


# agent.json's fields -> whether an agent must have it
SETTINGS_FIELDS = {
    "format": True, "name": False, "algo": True, "policy_class": True, "policy_kwargs": True,
    "observation_space": True, "action_space": True, "env_id": True, "env_kwargs": False,
    "training": False,
}  # fmt: skip


def _check_settings(settings: Any) -> dict:
    """``agent.json``'s content if it is a valid agent's; ``ValueError`` naming the field."""
    if not isinstance(settings, dict):
        raise ValueError(f"must hold a JSON object (the settings), got {type(settings).__name__}")
    unknown = sorted(set(settings) - set(SETTINGS_FIELDS))
    if unknown:
        raise ValueError(f"unknown field {unknown[0]!r} (an agent has {list(SETTINGS_FIELDS)})")
    missing = [k for k, required in SETTINGS_FIELDS.items() if required and k not in settings]
    if missing:
        raise ValueError(f"lacks the field {missing[0]!r}")
    if not _is_int(settings["format"]) or settings["format"] != FORMAT_VERSION:
        raise ValueError(f"format {_short(settings['format'])}, expected {FORMAT_VERSION}")
    name = settings.get("name", "")
    if not isinstance(name, str) or len(name) > 100 or not name.isprintable():
        raise ValueError(f"name must be a line of at most 100 characters, got {_short(name)}")
    cls_name = settings["policy_class"]
    if not isinstance(cls_name, str) or cls_name not in POLICY_SCHEMAS:
        raise ValueError(f"unknown policy_class {_short(cls_name)} (known: {sorted(POLICY_SCHEMAS)})")
    schema = POLICY_SCHEMAS[cls_name]
    if settings["algo"] not in schema.algos:
        raise ValueError(
            f"algo must be one of {schema.algos} for a {cls_name}, got {_short(settings['algo'])}"
        )
    for key in ("env_kwargs", "training"):
        if not isinstance(settings.get(key, {}), dict):
            raise ValueError(f"{key} must be an object, got {_short(settings[key])}")
    check_env_id(settings["env_id"])
    n_obs = _check_space("observation_space", settings["observation_space"])["shape"][0]
    n_act = _check_space("action_space", settings["action_space"])["shape"][0]
    kwargs = settings["policy_kwargs"]
    if not isinstance(kwargs, dict):
        raise ValueError(f"policy_kwargs must be an object, got {_short(kwargs)}")
    for key, value in kwargs.items():
        if key not in schema.kwargs:
            raise ValueError(
                f"policy_kwargs.{key} is not a keyword of a {cls_name} agent"
                f" (known: {sorted(schema.kwargs)})"
            )
        if key != "net_arch":
            POLICY_KWARGS[key](f"policy_kwargs.{key}", value)
    actor, critic = _net_arch(schema, kwargs.get("net_arch", list(schema.default_net_arch)))
    parameters = schema.parameters(actor, critic, kwargs, n_obs, n_act)
    if parameters > MAX_PARAMETERS:
        raise ValueError(
            f"policy_kwargs.net_arch: a {cls_name} of these layers holds up to {parameters:,}"
            f" parameters, more than an agent may ({MAX_PARAMETERS:,})"
        )
    return settings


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
    """Checked policy keywords (:func:`_check_settings`) as the constructor takes them."""
    import torch

    out = dict(kwargs)
    if "activation_fn" in out:
        out["activation_fn"] = getattr(torch.nn, out["activation_fn"])
    return out


def export_agent(model, vecnormalize, path: str | Path, *, env_id: str, env_kwargs: dict,
                 training: dict | None = None, name: str | None = None) -> Path:  # fmt: skip
    """Write ``model`` (an SB3 or SBX algorithm) and the observation statistics of ``vecnormalize`` (a
    ``VecNormalize``, or None) as an agent folder at ``path``; returns the folder."""
    from safetensors.torch import save_file

    from quadenv.train.backends import torch_policy

    folder = Path(path)
    policy, policy_kwargs, algo = torch_policy(model)  # an SBX model's as SB3's torch policy
    cls = type(policy).__name__
    if cls not in POLICY_SCHEMAS:
        raise ValueError(f"cannot export a {cls}; supported: {sorted(POLICY_SCHEMAS)}")
    settings = {
        "format": FORMAT_VERSION,
        "name": name or folder.name,
        "algo": algo,
        "policy_class": cls,
        "policy_kwargs": _kwargs_to_json(policy_kwargs),
        "observation_space": _space_to_json(model.observation_space),
        "action_space": _space_to_json(model.action_space),
        # gymnasium registers "module:Env-v0" as "Env-v0": the agent names its env by that id
        "env_id": env_id.rpartition(":")[2],
        "env_kwargs": env_kwargs,
        "training": training or {},
    }
    text = json.dumps(settings, indent=2, default=str) + "\n"
    try:  # what the loader accepts, so that every exported folder loads
        _check_settings(json.loads(text))
    except ValueError as error:
        raise ValueError(f"cannot export {folder}: agent.json: {error}") from None
    folder.mkdir(parents=True, exist_ok=True)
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
    (folder / "agent.json").write_text(text)
    return folder


def record_training(folder: str | Path, training: dict) -> None:
    """Set the ``training`` record of the agent folder's ``agent.json`` (how a run fills in the
    times it measures once the agent is exported)."""
    path = Path(folder) / "agent.json"
    settings = json.loads(path.read_text())
    settings["training"] = training
    path.write_text(json.dumps(settings, indent=2, default=str) + "\n")


def load_agent(source: str | Path) -> Agent:
    """An agent from a shipped name (:func:`shipped_agents`), an agent folder, a run folder
    (its ``agent/``), or an SB3 ``.zip`` (trusted: unpickled) with its ``vecnormalize.pkl``.

    A folder is checked as data before anything is built from it (module docstring); whatever
    is wrong with it is a ``ValueError`` naming the file and the field."""
    shipped = shipped_agents()
    if isinstance(source, str) and source in shipped:
        return _load_folder(shipped[source])
    path = Path(source)
    if path.is_dir() and os.path.lexists(path / "agent.json"):
        return _load_folder(path)
    if path.is_dir() and os.path.lexists(path / "agent" / "agent.json"):
        return _load_folder(path / "agent")
    if path.suffix == ".zip" and path.is_file():
        return _load_zip(path)
    raise ValueError(
        f"agent {str(source)!r} is not a shipped agent ({sorted(shipped)}), an agent or run folder,"
        " or an SB3 .zip"
    )


def _plain_file(folder: Path, name: str, max_bytes: int) -> Path:
    """``folder/name`` if it is a regular file of at most ``max_bytes`` in ``folder`` itself: not a
    link (which could point anywhere), a device or a pipe (which could block)."""
    path = folder / name
    try:
        info = path.lstat()
        inside = path.resolve().parent == folder.resolve()
    except OSError as error:
        raise ValueError(f"{path}: cannot be read ({error.strerror or error})") from None
    if stat.S_ISLNK(info.st_mode):
        raise ValueError(f"{path}: is a symbolic link; an agent's files are plain files in its folder")
    if not stat.S_ISREG(info.st_mode) or not inside:
        raise ValueError(f"{path}: is not a plain file in {folder}")
    if info.st_size > max_bytes:
        raise ValueError(
            f"{path}: {info.st_size:,} bytes, more than an agent's may hold ({max_bytes:,})"
        )
    return path


def _read_settings(path: Path) -> dict:
    """``agent.json``: strict JSON (no NaN or Infinity) in UTF-8, checked (:func:`_check_settings`)."""

    def refuse_constant(name: str):
        raise ValueError(f"{name} is not strict JSON")

    with open(path, "rb") as f:
        data = f.read(MAX_SETTINGS_BYTES + 1)  # bounded even if the file grew since its lstat
    if len(data) > MAX_SETTINGS_BYTES:
        raise ValueError(f"{path}: more than {MAX_SETTINGS_BYTES:,} bytes")
    try:
        settings = json.loads(data.decode("utf-8"), parse_constant=refuse_constant)
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: is not UTF-8 text ({error})") from None
    except (ValueError, RecursionError) as error:  # RecursionError: nesting too deep
        raise ValueError(f"{path}: is not valid JSON ({error})") from None
    try:
        return _check_settings(settings)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _build_policy(settings: dict, path: Path):
    """The SB3 policy of checked settings, on the CPU."""
    import importlib

    cls_name = settings["policy_class"]
    cls = getattr(importlib.import_module(POLICY_SCHEMAS[cls_name].module), cls_name)
    try:
        return cls(
            _space_from_json(settings["observation_space"]),
            _space_from_json(settings["action_space"]),
            lambda _: 0.0,  # the optimiser's learning rate: unused by a loaded policy
            **_kwargs_from_json(settings["policy_kwargs"]),
        )
    except (TypeError, ValueError, KeyError, AssertionError, RuntimeError) as error:
        # settings each valid that SB3 refuses together (squash_output without use_sde, ...)
        raise ValueError(f"{path}: policy_kwargs do not build a {cls_name}: {error}") from None


# torch dtype -> safetensors' name of it
_SAFETENSORS_DTYPES = {"float32": "F32", "float64": "F64", "float16": "F16", "bfloat16": "BF16"}


def _read_tensors(path: Path, policy) -> dict:
    """The tensors of ``policy.safetensors``: exactly ``policy``'s (names, shapes, dtypes), each
    checked in the file's header before any is read, and finite."""
    import torch
    from safetensors import SafetensorError, safe_open

    state = policy.state_dict()
    expected = {}
    for name, tensor in state.items():
        dtype = str(tensor.dtype).removeprefix("torch.")
        expected[name] = (tuple(tensor.shape), _SAFETENSORS_DTYPES.get(dtype, dtype))
    size = sum(t.numel() * t.element_size() for t in state.values())
    if path.stat().st_size > 8 + MAX_SAFETENSORS_HEADER + size:
        raise ValueError(
            f"{path}: {path.stat().st_size:,} bytes, more than the policy's {size:,} and a header"
        )
    try:
        with safe_open(str(path), framework="pt") as f:
            names = set(f.keys())
            missing, extra = sorted(set(expected) - names), sorted(names - set(expected))
            if missing or extra:
                raise ValueError(
                    f"{path}: the tensors are not the policy's: missing {_short(missing)}, extra"
                    f" {_short(extra)}"
                )
            for name, (shape, dtype) in expected.items():
                found = f.get_slice(name)
                got = (tuple(found.get_shape()), found.get_dtype())
                if got != (shape, dtype):
                    raise ValueError(
                        f"{path}: tensor {name!r} is {got[1]} of shape {got[0]}, the policy's is"
                        f" {dtype} of shape {shape}"
                    )
            tensors = {name: f.get_tensor(name) for name in expected}
    except (SafetensorError, OSError) as error:
        raise ValueError(f"{path}: is not a readable safetensors file ({error})") from None
    for name, tensor in tensors.items():
        if not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{path}: tensor {name!r} holds non-finite values")
    return tensors


# normalization.npz's arrays -> their dtype kind (b: bool, f: float) and whether each is a row
# of the observation's size (or a scalar)
_NORMALIZATION_ARRAYS = {
    "norm_obs": ("b", False), "clip_obs": ("f", False), "epsilon": ("f", False),
    "mean": ("f", True), "var": ("f", True),
}  # fmt: skip


def _read_npy(archive, info, path: Path, n_obs: int) -> tuple[str, np.ndarray]:
    """One array of ``normalization.npz``, its header checked (dtype, shape) before it is read:
    no object array is unpickled and no declared shape allocated."""
    fmt = np.lib.format
    key = info.filename.removesuffix(".npy")
    if key not in _NORMALIZATION_ARRAYS or not info.filename.endswith(".npy"):
        raise ValueError(
            f"{path}: unknown array {_short(info.filename)} (an agent's are"
            f" {list(_NORMALIZATION_ARRAYS)})"
        )
    kind, row = _NORMALIZATION_ARRAYS[key]
    wanted = (n_obs,) if row else ()
    with archive.open(info) as f:
        try:
            version = fmt.read_magic(f)
            if version not in ((1, 0), (2, 0)):
                raise ValueError(f"unsupported .npy version {version}")
            header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, _, dtype = header(f)
        except ValueError as error:
            raise ValueError(f"{path}: {key} is not a .npy array ({error})") from None
    if dtype.hasobject:
        raise ValueError(f"{path}: {key} is an object array (a pickle); an agent's are numbers")
    if dtype.kind != kind or (kind == "f" and dtype.itemsize not in (4, 8)) or shape != wanted:
        names = "bool" if kind == "b" else "float32 or float64"
        raise ValueError(
            f"{path}: {key} is {dtype} of shape {shape}, expected {names} of shape {wanted}"
        )
    with archive.open(info) as f:
        try:
            return key, fmt.read_array(f, allow_pickle=False)
        except ValueError as error:
            raise ValueError(f"{path}: {key} cannot be read ({error})") from None


def _read_normalization(path: Path, n_obs: int) -> dict:
    """``normalization.npz``'s arrays: ``norm_obs``, ``clip_obs`` and ``epsilon``, and ``mean`` and
    ``var`` where ``norm_obs``; each of its dtype and shape, finite, ``clip_obs``, ``epsilon`` > 0,
    ``var`` >= 0."""
    import zipfile
    import zlib

    arrays: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                key, value = _read_npy(archive, info, path, n_obs)
                if key in arrays:
                    raise ValueError(f"{path}: holds {key} twice")
                arrays[key] = value
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, NotImplementedError,
            RuntimeError) as error:  # fmt: skip
        raise ValueError(f"{path}: is not a readable .npz archive ({error})") from None
    for key in ("norm_obs", "clip_obs", "epsilon"):
        if key not in arrays:
            raise ValueError(f"{path}: lacks the array {key!r}")
    norm = bool(arrays["norm_obs"])
    rows = {"mean", "var"}
    if norm and not rows <= set(arrays):
        raise ValueError(f"{path}: norm_obs is true but it lacks {sorted(rows - set(arrays))}")
    if not norm and rows & set(arrays):
        raise ValueError(f"{path}: norm_obs is false but it holds {sorted(rows & set(arrays))}")
    for key, value in arrays.items():
        if key != "norm_obs" and not np.all(np.isfinite(value)):
            raise ValueError(f"{path}: {key} holds non-finite values")
    for key in ("clip_obs", "epsilon"):
        if not arrays[key] > 0:
            raise ValueError(f"{path}: {key} must be > 0, got {float(arrays[key])!r}")
    if norm and np.any(arrays["var"] < 0):
        raise ValueError(f"{path}: var holds negative values")
    return arrays


def _load_folder(folder: Path) -> Agent:
    import torch

    missing = [f for f in AGENT_FILES if not os.path.lexists(folder / f)]
    if missing:
        raise ValueError(f"{folder / missing[0]}: missing (an agent folder holds {list(AGENT_FILES)})")
    settings_path = _plain_file(folder, "agent.json", MAX_SETTINGS_BYTES)
    normalization_path = _plain_file(folder, "normalization.npz", MAX_NORMALIZATION_BYTES)
    # float64 at most, the exact size once the policy is built (_read_tensors)
    tensors_bound = 8 + MAX_SAFETENSORS_HEADER + 8 * MAX_PARAMETERS
    tensors_path = _plain_file(folder, "policy.safetensors", tensors_bound)
    settings = _read_settings(settings_path)
    stats = _read_normalization(normalization_path, settings["observation_space"]["shape"][0])
    policy = _build_policy(settings, settings_path)
    policy.load_state_dict(_read_tensors(tensors_path, policy))
    policy.set_training_mode(False)
    policy.to(torch.device("cpu"))
    norm = bool(stats["norm_obs"])
    return Agent(
        name=settings.get("name", folder.name), env_id=settings["env_id"],
        env_kwargs=dict(settings.get("env_kwargs") or {}), algo=settings["algo"], policy=policy,
        obs_mean=stats["mean"].astype(np.float64) if norm else None,
        obs_var=stats["var"].astype(np.float64) if norm else None,
        clip_obs=float(stats["clip_obs"]), epsilon=float(stats["epsilon"]),
        info=settings.get("training", {}),
    )  # fmt: skip


def _load_zip(path: Path) -> Agent:
    """An SB3 zip (and the VecNormalize pickle beside it): both are unpickled, so trusted."""
    import pickle

    from quadenv.config import load_yaml
    from quadenv.train.backends import algorithm_class

    algo = None
    run_dir = path.parent
    config = {}
    if (run_dir / "config.yaml").is_file():  # the run's config, as data: its algorithm and env
        config = load_yaml(run_dir / "config.yaml") or {}
        algo = config.get("algo")
        try:
            check_env_id(config.get("env_id"))
        except ValueError as error:
            raise ValueError(f"{run_dir / 'config.yaml'}: {error}") from None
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
        name=path.stem, env_id=config["env_id"], env_kwargs=dict(config.get("env_kwargs") or {}),
        algo=algo,
        policy=model.policy, obs_mean=mean, obs_var=var, clip_obs=clip, epsilon=eps, info={},
    )  # fmt: skip
