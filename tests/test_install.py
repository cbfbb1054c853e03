"""The install checks of benchmarks/ that CI runs: every README command from outside the clone
(readme_commands.py), the install orders in fresh venvs (install_matrix.py), and a fresh install's
first vector step of every shipped task (cold_start.py)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"_benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_commands_script_runs_every_command_the_readme_documents():
    assert load("readme_commands").check_coverage() == []


@pytest.mark.slow
def test_every_install_order_leaves_quadenv_working_from_anywhere():  # ~12 minutes
    orders = load("install_matrix").ORDERS
    if os.geteuid() != 0 or shutil.which("setpriv") is None:  # its checks run as nobody
        orders = tuple(order for order in orders if order != "read-only")
    args = [arg for order in orders for arg in ("--order", order)]
    out = subprocess.run([sys.executable, str(BENCHMARKS / "install_matrix.py"), *args],
                         capture_output=True, text=True, timeout=1800, check=False)  # fmt: skip
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr[-3000:]


@pytest.mark.slow
def test_a_fresh_install_steps_every_shipped_task_s_vector_env_with_an_empty_cache():  # ~8 minutes
    command = [sys.executable, str(BENCHMARKS / "cold_start.py"), "--sizes", "16", "--runs", "1"]
    out = subprocess.run(command, capture_output=True, text=True, timeout=1800, check=False)
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr[-3000:]
    rows = [line for line in out.stdout.splitlines() if line.startswith("| quadenv/_kernels |")]
    assert [row.split(" | ")[1] for row in rows] == list(load("cold_start").TASKS)
