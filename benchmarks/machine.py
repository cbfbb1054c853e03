"""What the benchmark scripts print about the machine they ran on (:mod:`quadenv.train.machine`)."""

from quadenv.train.machine import MachineLoad, cpu_name

__all__ = ["MachineLoad", "cpu_name"]
