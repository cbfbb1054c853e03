"""A task's mistakes in its compiled functions are caught when its step is built, before numba
compiles anything, in compiled and interpreted runs alike (quadenv.tasks.checks): each message
names the function, its file and line, and the sizes. Each case is the land-on-pad example's
task with one function replaced by one that makes the mistake (tests/data/mistaken_tasks.py)."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))

import mistaken_tasks as mt  # noqa: E402


def line_of(function, text: str) -> int:
    """The line of ``text`` in ``function``'s source."""
    lines, first = inspect.getsourcelines(getattr(function, "py_func", function))
    return first + next(k for k, line in enumerate(lines) if text in line)


FILE = mt.__file__
EXPECTED = {  # what each message names: the function, where, and the sizes or the global
    "observe_one_more": ["observe_one_more", f"{FILE}:", "writes 19 entries", "returns 19",
                         "declares 18 (pad_error 3 + velocity 3 + rotation 9 + rates 3)"],
    "observe_one_less": ["observe_one_less", f"{FILE}:", "17 of its entries (1 left unwritten)",
                         "returns 18", "declares 18"],
    "evaluate_six_terms": ["evaluate_six_terms", f"{FILE}:", "returns 6 terms", "declares 7",
                           "touchdown_speed"],
    "evaluate_with_a_helper": ["evaluate_with_a_helper", "calls doubled",
                               f"{FILE}:{line_of(mt.doubled, 'def doubled')}",
                               f"{FILE}:{line_of(mt.evaluate_with_a_helper, 'doubled(')}",
                               "not compiled"],
    "evaluate_with_a_dict": ["evaluate_with_a_dict", "global LIMITS, a dict",
                             f"{FILE}:{line_of(mt.evaluate_with_a_dict, 'LIMITS[')}",
                             "numba cannot type it"],
    "begin_uncompiled": ["begin function begin_uncompiled", f"{FILE}:", "not compiled"],
}  # fmt: skip


@pytest.mark.parametrize("case", list(mt.CASES))
def test_the_mistake_is_named_where_it_is_made(case):
    message = mt.batch_error(case)
    for part in EXPECTED[case]:
        assert part in message, (part, message)


def test_interpreted_runs_name_the_same_mistakes():
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    out = subprocess.run(
        [sys.executable, str(DATA / "mistaken_tasks.py")],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    messages = json.loads(out.stdout)
    for case, parts in EXPECTED.items():
        for part in parts:
            assert part in messages[case], (case, part, messages[case])


def test_the_example_and_the_shipped_tasks_pass():
    from quadenv.envs import QuadBatch
    from quadenv.tasks import CheckpointTask, HoverTask, TrackTask

    for task in (
        mt.land.LandTask(),
        HoverTask(),
        CheckpointTask(layout="random"),
        TrackTask(),
        TrackTask(trajectory="random"),
    ):
        QuadBatch(2, task)  # no TaskError
