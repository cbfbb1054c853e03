"""Configs of the command line: YAML files plus ``--set key=value`` overrides, built strictly.

Every subcommand's settings are a frozen dataclass; :func:`load_config` builds one from a YAML
file (``yaml.safe_load``) with dotted overrides applied on top, through
:func:`quadenv.config.from_mapping`, so an unknown key anywhere is a ``ValueError`` that names it
and lists the valid keys. A mapping nested in a dataclass field overrides only the keys it names.

``--config`` takes a path, or the name of a config shipped in ``configs/`` (for example
``train/ppo-hover``), which is found both in a checkout and in an installed package.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from quadenv.config import from_mapping, load_yaml

T = TypeVar("T")

CONFIG_ROOT = Path(__file__).resolve().parent.parent / "configs"  # in a checkout


def config_roots() -> list[Path]:
    """Where shipped configs are looked up: the checkout's ``configs/``, then the installed copy."""
    roots = [CONFIG_ROOT]
    installed = Path(__file__).resolve().parent / "configs"
    if installed != CONFIG_ROOT:
        roots.append(installed)
    return [root for root in roots if root.is_dir()]


def resolve_config_path(name: str | Path) -> Path:
    """A config file: ``name`` as a path, else a shipped config (``train/ppo-hover`` or
    ``train/ppo-hover.yaml`` under ``configs/``); ``ValueError`` listing what is shipped."""
    path = Path(name)
    if path.is_file():
        return path
    for root in config_roots():
        for candidate in (root / path, root / path.with_suffix(".yaml")):
            if candidate.is_file():
                return candidate
    shipped = sorted(
        str(p.relative_to(root).with_suffix("")) for root in config_roots() for p in root.rglob("*.yaml")
    )
    raise ValueError(f"config {str(name)!r} is neither a file nor a shipped config; shipped: {shipped}")


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b=value"`` -> (["a", "b"], value); the value is read as YAML (``1e-3``, ``[1, 2]``,
    ``true``, ``null``; anything else stays a string)."""
    import yaml

    from quadenv.config import safe_load

    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ValueError(f"--set takes key=value (dotted keys for nested settings), got {text!r}")
    try:
        value = safe_load(raw)
    except yaml.YAMLError as error:
        raise ValueError(f"--set {key}: cannot read {raw!r} as a value: {error}") from None
    return key.split("."), value


def apply_overrides(values: dict, overrides: Sequence[str]) -> dict:
    """``values`` with each ``--set`` override applied (a new dict; nested mappings copied)."""
    result = _copy(values)
    for text in overrides:
        keys, value = parse_override(text)
        node = result
        for depth, key in enumerate(keys[:-1]):
            child = node.get(key)
            if child is None:
                child = node[key] = {}
            elif not isinstance(child, dict):
                where = ".".join(keys[: depth + 1])
                raise ValueError(f"--set {'.'.join(keys)}: {where} is not a mapping ({child!r})")
            node = child
        node[keys[-1]] = value
    return result


def _copy(values: Any) -> Any:
    if isinstance(values, Mapping):
        return {k: _copy(v) for k, v in values.items()}
    return values


def load_config(cls: type[T], path: str | Path | None = None, overrides: Sequence[str] = (),
                where: str = "config") -> T:  # fmt: skip
    """The ``cls`` dataclass from the YAML file ``path`` (a path or a shipped config name; None:
    the defaults) with ``overrides`` (``key=value`` strings) applied; unknown keys raise."""
    values = load_yaml(resolve_config_path(path)) if path is not None else {}
    values = apply_overrides(values, overrides)
    return from_mapping(cls, values, where)


def to_dict(config: Any) -> Any:
    """A config dataclass as plain data (dicts, lists, numbers, strings), for YAML and JSON."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, Mapping):
        return {str(k): to_dict(v) for k, v in config.items()}
    if isinstance(config, (list, tuple)):
        return [to_dict(v) for v in config]
    if hasattr(config, "item") and callable(config.item):  # numpy scalars
        return config.item()
    return config


def check_mapping(name: str, value: Any) -> dict:
    """A free-form mapping setting (env kwargs, algorithm hyperparameters) as a plain dict."""
    if value is None:
        return {}
    if not isinstance(value, typing.Mapping):
        raise ValueError(f"{name} must be a mapping, got {value!r}")
    return {str(k): _copy(v) for k, v in value.items()}


def linear_schedule(initial: float):
    """SB3 schedule from ``initial`` at the start to 0 at the end (``progress_remaining``)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def rate(name: str, value: Any):
    """A positive number, or ``lin_<number>`` written as data: a :func:`linear_schedule` from it;
    ``ValueError`` naming ``name`` for anything else."""
    from quadenv.config import check_number

    if isinstance(value, str):
        kind, _, number = value.partition("_")
        try:
            initial = float(number)
        except ValueError:
            initial = None
        if kind != "lin" or initial is None or not initial > 0.0 or initial == float("inf"):
            raise ValueError(f"{name} must be a positive number or lin_<number>, got {value!r}")
        return linear_schedule(initial)
    return check_number(name, value, low=0.0, low_open=True)
