"""What the benchmark scripts print about the machine they ran on (:mod:`quadenv.train.machine`)."""

from quadenv.train.machine import cpu_name

__all__ = ["cpu_name"]
