"""What the subcommands of the ``quadenv`` command line share: the usage-error report and the
``--config``/``--set`` arguments (:mod:`quadenv.train.cli` and the modules of its subcommands
import them from here)."""

from __future__ import annotations

import sys


def fail(command: str, message: str) -> int:
    """Report a usage error of a subcommand on stderr; the exit status to return."""
    print(f"quadenv {command}: error: {message}", file=sys.stderr)
    return 2


def add_config_arguments(p, shipped: str, examples: str) -> None:
    """``--config`` and ``--set``, which every configurable subcommand takes."""
    p.add_argument(
        "--config",
        metavar="FILE.yaml",
        help=f"a YAML config, or the name of a shipped one ({shipped}); default: the defaults",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a setting (dotted keys, YAML values), e.g. {examples}; repeatable",
    )


BENCHMARK_SET_EXAMPLES = (
    "--set policies=[cascade,tracker] or --set suites.hover_wind.kwargs.disturbances.gust_std=1.0"
)
