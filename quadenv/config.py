"""Frozen configuration dataclasses built from mappings (keyword arguments or YAML).

Unknown keys raise ``ValueError`` naming the key, so a typo in a config file never passes
silently. Nested dataclass fields accept mappings; tuple fields accept lists.
"""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def from_mapping(cls: type[T], values: Any, where: str | None = None, base: T | None = None) -> T:
    """Build dataclass ``cls`` from ``values`` (an instance of it, a mapping, or None for defaults).

    A mapping sets the fields it names and leaves the others at ``base`` (default: the class's
    defaults); a mapping for a nested dataclass field likewise overrides only the keys it names of
    that field's default, so ``reward={"position": 2.0}`` keeps a task's other reward weights."""
    where = where or cls.__name__
    if values is None:
        return cls() if base is None else base
    if isinstance(values, cls):
        return values
    if not isinstance(values, typing.Mapping):
        raise ValueError(f"{where} must be a {cls.__name__} or a mapping, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"unknown {where} key(s) {unknown}; known: {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in values.items():
        hint = hints.get(name)
        if dataclasses.is_dataclass(hint) and not isinstance(value, hint):
            current = getattr(base, name) if base is not None else _field_default(fields[name])
            value = from_mapping(hint, value, f"{where}.{name}", base=current)
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        kwargs[name] = value
    return cls(**kwargs) if base is None else dataclasses.replace(base, **kwargs)


def _field_default(field: dataclasses.Field) -> Any:
    """A field's default value (None where it has none)."""
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


# YAML 1.2's floats: PyYAML (YAML 1.1) reads 1e-4 and 3e6, which have no dot, as strings
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


def yaml_loader():
    """PyYAML's ``SafeLoader`` (no objects, only plain data) that reads ``1e-4`` as a number."""
    try:
        import yaml
    except ImportError as exc:  # pragma: no cover
        raise ImportError("reading YAML configs needs PyYAML: pip install pyyaml") from exc

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    return Loader


def safe_load(text):
    """``yaml.safe_load`` with YAML 1.2's floats (:func:`yaml_loader`)."""
    import yaml

    return yaml.load(text, Loader=yaml_loader())  # a SafeLoader: plain data only


def load_yaml(path: str | Path) -> dict:
    """A YAML file as a dict (needs PyYAML: ``pip install "quadenv[train]"``), read with
    ``yaml.safe_load``'s loader (:func:`safe_load`)."""
    with open(path) as f:
        data = safe_load(f) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a config file must hold a mapping, got {type(data).__name__}")
    return data


ENV_CONFIG_KEYS = ("id", "kwargs")


def env_config(config: str | Path | typing.Mapping) -> tuple[str, dict]:
    """``(id, kwargs)`` of an env config: a mapping or a YAML file with ``id`` and ``kwargs``.

    ``gymnasium.make(*env_config("configs/envs/hover-windy.yaml"))`` builds the env; unknown keys
    (here, or in ``kwargs`` when the env is built) raise ``ValueError`` naming them.
    """
    values = load_yaml(config) if isinstance(config, (str, Path)) else dict(config)
    unknown = sorted(set(values) - set(ENV_CONFIG_KEYS))
    if unknown:
        raise ValueError(f"unknown env config key(s) {unknown}; known: {list(ENV_CONFIG_KEYS)}")
    if "id" not in values:
        raise ValueError("an env config needs an 'id', e.g. quadenv/Hover-v0")
    kwargs = values.get("kwargs") or {}
    if not isinstance(kwargs, typing.Mapping):
        raise ValueError(f"env config 'kwargs' must be a mapping, got {kwargs!r}")
    return str(values["id"]), dict(kwargs)


def check_vector(name: str, value, size: int = 3) -> tuple[float, ...]:
    """A finite vector of ``size`` floats, as a tuple; ``ValueError`` naming ``name`` otherwise."""
    import numpy as np

    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return tuple(float(v) for v in array)


def check_count(name: str, value) -> int:
    """A positive integer (numpy integers too, booleans not); ``ValueError`` naming ``name``."""
    import numpy as np

    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_number(name: str, value, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False) -> float:  # fmt: skip
    """A finite float within bounds; ``ValueError`` naming ``name`` otherwise."""
    import math

    numeric = isinstance(value, (int, float)) or hasattr(value, "__float__")
    if isinstance(value, bool) or not numeric:
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (value < low or (low_open and value == low)):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value!r}")
    return value


def check_bool(name: str, value) -> bool:
    """A bool (Python's or numpy's); ``ValueError`` naming ``name`` for anything else, so that a
    string such as ``"False"`` or ``"no"`` never switches something on."""
    import numpy as np

    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_config_value(name: str, cls: type, value) -> None:
    """``ValueError`` naming ``name`` where ``value`` is the class ``cls`` itself (an instance or a
    mapping of its fields is meant) or neither an instance, a mapping nor None."""
    if value is None or isinstance(value, (cls, typing.Mapping)):
        return
    if value is cls:
        raise ValueError(
            f"{name} must be a {cls.__name__} instance or a mapping of its fields, got the class "
            f"{cls.__name__} itself (write {cls.__name__}())"
        )
    raise ValueError(
        f"{name} must be a {cls.__name__} or a mapping of its fields, got {type(value).__name__} "
        f"{value!r}"
    )
