"""What a run, an evaluation or a benchmark records about the machine and the packages."""

from __future__ import annotations

import os
import platform

PACKAGES = ("quadenv", "numpy", "numba", "gymnasium", "stable_baselines3", "torch")


def cpu_name() -> str:
    """The CPU model (from /proc/cpuinfo where there is one)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions(packages=PACKAGES) -> dict[str, str | None]:
    """Installed versions of ``packages`` (None where one is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    versions: dict[str, str | None] = {}
    for package in packages:
        try:
            versions[package] = version(package.replace("_", "-"))
        except PackageNotFoundError:
            versions[package] = None
    return versions


def environment_info() -> dict:
    """Package versions, Python and the machine (CPU, cores, platform)."""
    return {
        "versions": package_versions(),
        "python": platform.python_version(),
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count(), "platform": platform.platform()},
    }
