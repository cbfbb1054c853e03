"""The layers the folders show, from the sources' imports (every import statement, at module level
or in a function): quadenv's foundation (``_jit``, ``_threads``, ``config``, ``shipped``), then
``quadenv/sim``, ``quadenv/tasks``, ``quadenv/envs``, then what registers and builds the envs
(``quadenv/__init__.py``, ``_aot``), then ``baselines/`` and ``train/`` (installed as
``quadenv.baselines`` and ``quadenv.train``). No module imports a layer above its own, no modules
import each other in a circle, no package defines a lazy loader (a module ``__getattr__``) but
quadenv's top level (for its model functions, which import numba), ``train/`` uses only the
envs' public API, and quadenv itself imports none of the training stack."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# (folder, the package it installs as)
TREES = (("quadenv", "quadenv"), ("baselines", "quadenv.baselines"), ("train", "quadenv.train"))
LAYERS = (
    ("foundation", ("quadenv._jit", "quadenv._threads", "quadenv.config", "quadenv.shipped")),
    ("sim", ("quadenv.sim",)),
    ("tasks", ("quadenv.tasks",)),
    ("envs", ("quadenv.envs",)),
    ("registration and build", ("quadenv", "quadenv._aot")),
    ("baselines", ("quadenv.baselines",)),
    ("train", ("quadenv.train",)),
)
# what train/ may import of quadenv: the envs' public API and the configuration helpers
TRAIN_MAY_IMPORT = ("quadenv", "quadenv.config", "quadenv.envs", "quadenv.sim.params")
TRAINING_STACK = ("torch", "stable_baselines3", "sbx", "jax", "casadi", "osqp", "onnx", "ray")


def modules() -> dict[str, Path]:
    """Every module of the three trees, by its installed name."""
    found = {}
    for folder, package in TREES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((package, *parts))] = path
    return found


MODULES = modules()


def imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(imported module, line) of every import in the source: ``from a import b`` names the
    module ``a.b`` where that is one of the trees' modules, else ``a``."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.append((full if full in MODULES else base, node.lineno))
    return found


def layer(module: str) -> int | None:
    """The layer of a module of the trees (the longest matching prefix), None outside them."""
    best, rank = -1, None
    for k, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            inside = module == prefix or (prefix != "quadenv" and module.startswith(prefix + "."))
            if inside and len(prefix) > best:
                best, rank = len(prefix), k
    return rank


GRAPH = {name: imports(name, path) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    assert [m for m in MODULES if layer(m) is None] == []


def test_no_module_imports_a_layer_above_its_own():
    upward = []
    for name, edges in GRAPH.items():
        for target, line in edges:
            if target in MODULES and layer(target) > layer(name):
                upward.append(
                    f"{name} ({LAYERS[layer(name)][0]}) imports {target}"
                    f" ({LAYERS[layer(target)][0]}) at {MODULES[name].relative_to(ROOT)}:{line}"
                )
    assert upward == []


def test_no_modules_import_each_other_in_a_circle():
    edges = {name: {t for t, _ in GRAPH[name] if t in MODULES and t != name} for name in MODULES}
    # a package's __init__ importing its own submodules is no circle unless they import it back
    cycles, state = [], {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for target in sorted(edges[node]):
            if state.get(target) == "open":
                cycles.append(" -> ".join([*path[path.index(target) :], target]))
            elif target not in state:
                visit(target, [*path, target])
        state[node] = "done"

    for name in MODULES:
        if name not in state:
            visit(name, [name])
    assert cycles == []


def test_no_lazy_loader_but_the_top_level_s():
    loaders = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name == "__getattr__" and name != "quadenv":
                loaders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert loaders == []


def test_train_uses_the_public_env_api_only():
    private, outside = [], []
    for name, path in MODULES.items():
        if layer(name) != len(LAYERS) - 1:
            continue
        for target, line in GRAPH[name]:
            core = target.startswith("quadenv") and layer(target) is not None
            if core and layer(target) <= 4 and target not in TRAIN_MAY_IMPORT:
                outside.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in ("_batch", "_args", "_kernels"):
                private.append(f"{path.relative_to(ROOT)}:{node.lineno} reads .{node.attr}")
    assert outside == [] and private == []


@pytest.mark.parametrize("stack", TRAINING_STACK)
def test_quadenv_itself_imports_no_training_stack(stack):
    found = [
        f"{MODULES[name].relative_to(ROOT)}:{line}"
        for name, edges in GRAPH.items()
        if layer(name) <= 4
        for target, line in edges
        if target == stack or target.startswith(stack + ".")
    ]
    assert found == []


def test_the_check_sees_an_upward_import(tmp_path):
    """The checks above fail where a module imports upward: a sim module importing the envs."""
    source = tmp_path / "kernel.py"
    source.write_text("from quadenv.envs import QuadBatch\nfrom . import rows\n")
    edges = imports("quadenv.sim.kernel", source)
    assert edges == [("quadenv.envs", 1), ("quadenv.sim.rows", 2)]
    assert layer("quadenv.envs") > layer("quadenv.sim.kernel")
