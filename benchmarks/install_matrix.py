"""Installs quadenv in the orders a user meets, each in a fresh virtual environment, and checks
``import quadenv``, the command line and the envs from a folder outside the clone after each step.

    python benchmarks/install_matrix.py                 # every order (12 minutes on 2 busy cores)
    python benchmarks/install_matrix.py --order upgrade --python python3.13 --keep

The orders (one venv each, all installing the same copy of this working tree):

* ``wheel-editable``: ``pip install .``, then ``pip install -e .`` (the README's Quick start in one
  clone), then ``pip uninstall quadenv``;
* ``editable-wheel``: the same the other way round;
* ``upgrade``: ``pip install .``, then ``pip install .`` of a newer version of the same tree (its
  version raised in pyproject.toml);
* ``read-only``: ``pip install .``, its site-packages made read-only (``chmod -R a-w``), checked as
  an unprivileged user (nobody) with a home of its own and with no writable home at all.

A check runs in fresh processes from a folder outside the clone: ``import quadenv`` (a regular
package, from where the last install put it: site-packages or the clone), a compiled function
(numba's cache: ``XDG_CACHE_HOME`` points to a folder of the run), the single env's steps (the
install-built kernel, which must be in use), a vector env's in the read-only order, and ``quadenv
section3``; each file under site-packages/quadenv must be one its install recorded (RECORD): none
written at run time, none left over. After an uninstall nothing of quadenv is left in
site-packages.

Lean by design: numpy, gymnasium, numba and setuptools are installed once into a folder that each
venv reads through a ``.pth`` file, quadenv installs with ``--no-deps --no-build-isolation``, and
its builds share one numba cache (``NUMBA_CACHE_DIR``, which only the builds see) and one build
cache (``QUADENV_BUILD_CACHE``: the builds after the first copy its compiled files); no extra is
installed (the checks need none). It prints each step's result as a table with the machine and the
versions; the exit status is 1 when a step failed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
ORDERS = ("wheel-editable", "editable-wheel", "upgrade", "read-only")
DEPENDENCIES = ("numpy", "gymnasium", "numba", "setuptools>=68")
NOBODY = 65534  # uid and gid of nobody / nogroup

# what each check runs in a fresh interpreter, outside the clone; prints one JSON line
CHILD = r"""
import importlib.metadata, json, sys
import numpy as np
import gymnasium as gym
import quadenv
from quadenv import _jit
assert getattr(quadenv, "__file__", None), f"quadenv is a namespace package: {quadenv.__path__}"
p = quadenv.QuadParams()
wrench = quadenv.rotor_wrench(np.full(4, p.hover_omega), p)  # a compiled function: numba's cache
env = gym.make("quadenv/Hover-v0")
obs, _ = env.reset(seed=0)
for _ in range(10):
    obs, *_ = env.step(env.action_space.sample())
assert np.all(np.isfinite(obs)) and abs(wrench[0] - p.m * p.g) < 1e-6
if "--vector" in sys.argv:
    envs = gym.make_vec("quadenv/Hover-v0", num_envs=4)
    envs.reset(seed=0)
    for _ in range(10):
        o, *_ = envs.step(envs.action_space.sample())
    assert np.all(np.isfinite(o))
print(json.dumps({"file": quadenv.__file__, "version": importlib.metadata.version("quadenv"),
                  "aot": _jit.aot_status()}))
"""
VERSIONS = """
import sys
sys.path.insert(0, sys.argv[1])
import gymnasium, numba, numpy, setuptools
print(f"Python {sys.version.split()[0]}, numpy {numpy.__version__}, numba {numba.__version__},"
      f" gymnasium {gymnasium.__version__}, setuptools {setuptools.__version__}")
"""


class StepFailed(Exception):
    pass


def sh(command: list[str], *, cwd: Path | None = None, env: dict | None = None, timeout: float = 900,
       user: int | None = None) -> str:  # fmt: skip
    """Run ``command``; its stdout, or StepFailed with the end of its output."""
    if user is not None:  # as an unprivileged user (we are root on CI)
        command = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups", *command]
    out = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout,
                         check=False)  # fmt: skip
    if out.returncode != 0:
        tail = (out.stdout + out.stderr).strip().splitlines()[-6:]
        raise StepFailed(f"`{' '.join(command[-3:])}` exited {out.returncode}: " + " | ".join(tail))
    return out.stdout


class Venv:
    def __init__(self, folder: Path, python: str, deps: Path, work: Path):
        self.folder = folder
        sh([python, "-m", "venv", str(folder)])
        self.python = str(folder / "bin" / "python")
        self.site = Path(
            sh([self.python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).strip()
        )
        (self.site / "_quadenv_matrix_deps.pth").write_text(f"{deps}\n")
        if list(self.site.glob("setuptools-*")):  # Python < 3.12 bundles an older one: the deps' builds
            sh([self.python, "-m", "pip", "uninstall", "--quiet", "--yes", "setuptools"])
        self.work = work

    def env(self, **extra: str) -> dict:
        dropped = ("NUMBA_", "QUADENV_", "PYTHON", "VIRTUAL_ENV", "PIP_REQUIRE")
        env = {k: v for k, v in os.environ.items() if not k.startswith(dropped)}
        env.update(PATH=f"{self.folder / 'bin'}{os.pathsep}{env.get('PATH', '')}",
                   XDG_CACHE_HOME=str(self.work / "cache"), VIRTUAL_ENV=str(self.folder))  # fmt: skip
        env.update(extra)
        return env

    def pip(self, *args: str) -> None:
        sh([self.python, "-m", "pip", "--quiet", *args], env=self.env(), cwd=self.work)

    def install(self, tree: Path, editable: bool = False) -> None:
        # the builds share numba's cache (setup.py's own default is its build folder) and
        # quadenv's build cache (quadenv._aot.BuildCache), both in the run's folder: the first
        # build of each kind compiles (2-4 minutes), the others copy its files
        target = ["-e", str(tree)] if editable else [str(tree)]
        command = [self.python, "-m", "pip", "--quiet", "install", "--no-deps", "--no-build-isolation"]
        caches = {
            "NUMBA_CACHE_DIR": str(self.work.parent / "build-numba-cache"),
            "QUADENV_BUILD_CACHE": str(self.work.parent / "build-cache"),
        }
        sh([*command, *target], env=self.env(**caches), cwd=self.work)

    def package_files(self) -> set[str]:
        folder = self.site / "quadenv"
        return {p.relative_to(self.site).as_posix() for p in folder.rglob("*") if p.is_file()}

    def recorded_files(self) -> set[str]:
        records = list(self.site.glob("quadenv-*.dist-info/RECORD"))
        return {line.split(",")[0] for record in records for line in record.read_text().splitlines()}

    def leftovers(self) -> list[str]:
        """What of quadenv is in site-packages (after an uninstall: nothing)."""
        return sorted(p.name for p in self.site.iterdir() if "quadenv" in p.name.lower()
                      and p.name != "_quadenv_matrix_deps.pth")  # fmt: skip


def check(venv: Venv, outside: Path, expect_in: Path, *, user: int | None = None,
          vector: bool = False, **env: str) -> str:  # fmt: skip
    """The check of the module docstring from ``outside``; what it found, in words."""
    before = venv.package_files() if (venv.site / "quadenv").is_dir() else set()
    cache = Path(venv.env(**env)["XDG_CACHE_HOME"])
    cached_before = len(list(cache.rglob("*.nbi"))) if cache.is_dir() else 0
    args = [venv.python, "-c", CHILD, *(["--vector"] if vector else [])]
    result = json.loads(sh(args, cwd=outside, env=venv.env(**env), user=user).strip().splitlines()[-1])
    sh([str(venv.folder / "bin" / "quadenv"), "section3", "--every", "1"], cwd=outside,
       env=venv.env(**env), user=user)  # fmt: skip
    where = Path(result["file"]).resolve()
    if not where.is_relative_to(expect_in.resolve()):
        raise StepFailed(f"quadenv imported from {where}, not from {expect_in}")
    if (venv.site / "quadenv").is_dir():
        written = venv.package_files() - before
        stray = venv.package_files() - venv.recorded_files()
        if written or stray:
            raise StepFailed(
                f"files in site-packages/quadenv not installed by pip: {sorted(stray | written)[:4]}"
            )
    cached = len(list(cache.rglob("*.nbi"))) - cached_before if cache.is_dir() else 0
    origin = "site-packages" if where.is_relative_to(venv.site.resolve()) else "the clone"
    if not result["aot"].startswith("in use"):  # a C compiler is here: the install built it
        raise StepFailed(f"the install-built kernel is not used: {result['aot']}")
    steps = "single env (install-built kernel)" + (" and vector env" if vector else "")
    return f"{origin}, {result['version']}, {steps}, section3, user-cache entries +{cached}"


def uninstalled(venv: Venv) -> str:
    venv.pip("uninstall", "--yes", "quadenv")
    left = venv.leftovers()
    if left:
        raise StepFailed(f"left in site-packages after uninstall: {left}")
    out = subprocess.run([venv.python, "-c", "import quadenv; print(quadenv.__path__)"],
                         cwd=venv.work / "outside", env=venv.env(), capture_output=True, text=True,
                         check=False)  # fmt: skip
    if out.returncode == 0:
        raise StepFailed(f"`import quadenv` still works after the uninstall: {out.stdout.strip()}")
    return "nothing left in site-packages, `import quadenv` fails"


def newer_tree(clone: Path, work: Path) -> Path:
    """A copy of the clone with a newer version: a new distribution of the same sources."""
    newer = work / "clone-newer"
    outputs = shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "*.so")
    shutil.copytree(clone, newer, ignore=outputs)
    pyproject = newer / "pyproject.toml"
    text, count = re.subn(r'^version = "([^"]+)"$', r'version = "\1.post1"', pyproject.read_text(),
                          flags=re.MULTILINE)  # fmt: skip
    assert count == 1, "pyproject.toml has no version line: update newer_tree"
    pyproject.write_text(text)
    return newer


def copy_tree(source: Path, target: Path) -> None:
    """The files git tracks or would track (no build outputs, caches or venvs) of ``source``."""
    names = sh(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=source)
    for name in filter(None, names.split("\0")):
        if (source / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source / name, target / name)


def run_order(order: str, python: str, clone: Path, deps: Path, work: Path) -> list[tuple]:
    """Each step of ``order``: (step, result, detail, seconds)."""
    folder = work / order
    folder.mkdir()
    (folder / "outside").mkdir()
    rows: list[tuple] = []

    def step(name: str, action) -> None:
        t0 = time.perf_counter()
        try:
            detail = action()
            rows.append((name, "ok", detail, time.perf_counter() - t0))
        except (StepFailed, subprocess.TimeoutExpired, AssertionError, json.JSONDecodeError) as error:
            rows.append((name, "FAIL", str(error)[:300], time.perf_counter() - t0))
            raise StepFailed from error

    outside = folder / "outside"
    try:
        venv = Venv(folder / "venv", python, deps, folder)
    except StepFailed as error:
        return [("venv", "FAIL", str(error)[:300], 0.0)]
    site = venv.site / "quadenv"

    def install(tree: Path, editable: bool):
        def action() -> str:
            venv.install(tree, editable)
            return f"pip install --no-deps --no-build-isolation {'-e ' if editable else ''}{tree.name}"

        return action

    try:
        if order == "wheel-editable":
            step("install .", install(clone, False))
            step("check", lambda: check(venv, outside, site))
            step("install -e .", install(clone, True))
            step("check", lambda: check(venv, outside, clone))
            step("uninstall", lambda: uninstalled(venv))
        elif order == "editable-wheel":
            step("install -e .", install(clone, True))
            step("check", lambda: check(venv, outside, clone))
            step("install .", install(clone, False))
            step("check", lambda: check(venv, outside, site))
            step("uninstall", lambda: uninstalled(venv))
        elif order == "upgrade":
            step("install .", install(clone, False))
            step("check", lambda: check(venv, outside, site))
            newer = newer_tree(clone, work)
            step("install newer .", install(newer, False))
            step("check", lambda: check(venv, outside, site))
        elif order == "read-only":
            step("install .", install(clone, False))
            home = folder / "home-nobody"
            home.mkdir()
            os.chown(home, NOBODY, NOBODY)
            os.chown(outside, NOBODY, NOBODY)
            sh(["chmod", "-R", "a-w", str(venv.site), str(deps)])

            def as_nobody(home_dir: str):
                def action() -> str:
                    found = check(venv, outside, site, user=NOBODY, vector=True, HOME=home_dir,
                                  XDG_CACHE_HOME=f"{home_dir}/.cache")  # fmt: skip
                    return f"{found} (as nobody, HOME={home_dir})"

                return action

            step("check, read-only", as_nobody(str(home)))
            step("check, read-only, no home", as_nobody("/nonexistent"))
    except (StepFailed, AssertionError) as error:
        if not rows or rows[-1][1] != "FAIL":  # failed between steps
            rows.append(("set-up", "FAIL", str(error)[:300], 0.0))
    finally:
        if (folder / "venv").is_dir():
            sh(["chmod", "-R", "u+w", str(folder / "venv"), str(deps)])
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--python", default=sys.executable, help="the interpreter of the venvs")
    parser.add_argument("--order", action="append", choices=ORDERS, help="only this order (repeatable)")
    parser.add_argument("--work", help="a folder for the venvs (default: a new temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the folder afterwards")
    args = parser.parse_args(argv)
    if "read-only" in (args.order or ORDERS) and (os.geteuid() != 0 or not shutil.which("setpriv")):
        parser.error("the read-only order runs its checks as nobody: it needs root and setpriv")

    work = Path(args.work or tempfile.mkdtemp(prefix="quadenv-install-matrix-")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    work.chmod(0o755)  # nobody reads the venvs of the read-only order
    t0 = time.perf_counter()
    try:
        clone = work / "clone"
        copy_tree(REPOSITORY, clone)
        deps = work / "deps"
        sh([args.python, "-m", "pip", "install", "--quiet", "--target", str(deps), *DEPENDENCIES])
        versions = sh([args.python, "-c", VERSIONS, str(deps)]).strip()
        pip_version = sh([args.python, "-m", "pip", "--version"]).split()[1]
        results = {
            order: run_order(order, args.python, clone, deps, work) for order in (args.order or ORDERS)
        }
    finally:
        if not args.keep:
            subprocess.run(["chmod", "-R", "u+w", str(work)], check=False)
            shutil.rmtree(work, ignore_errors=True)

    print(f"quadenv install matrix: {platform.platform()}, {cpu_name()}, {os.cpu_count()} cores")
    print(f"{versions}, pip {pip_version}; {len(results)} orders in {time.perf_counter() - t0:.0f} s"
          + (f"; kept in {work}" if args.keep else ""))  # fmt: skip
    print()
    print("| order | step | result | detail | s |")
    print("|---|---|---|---|---|")
    failed = False
    for order, rows in results.items():
        for name, result, detail, seconds in rows:
            failed |= result != "ok"
            print(f"| {order} | {name} | {result} | {detail} | {seconds:.0f} |")
    return 1 if failed else 0


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


if __name__ == "__main__":
    sys.exit(main())
