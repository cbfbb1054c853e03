"""Tasks that each make one mistake in their compiled functions (tests/test_task_checks.py):
the land-on-pad example's task with one function replaced."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "docs" / "examples"))

import land_on_pad as land

from quadenv.sim.blocks import fixed_course, observe_body
from quadenv.tasks.base import TaskKernel, njit

LIMITS = {"pad_radius": 0.1}  # a dict: numba cannot type it


def doubled(x):  # a helper left without @njit
    return 2.0 * x


@njit(inline="always")
def observe_one_more(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, j] = goals[i, 0, j] - s[j]
    obs[i, 3] = 0.0  # one entry the task does not declare
    return observe_body(obs, i, 4, s, R)


@njit(inline="always")
def observe_one_less(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(2):  # the pad error's z left out
        obs[i, j] = goals[i, 0, j] - s[j]
    return observe_body(obs, i, 3, s, R)


@njit(inline="always")
def evaluate_six_terms(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    code, terms = land._evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf)
    return code, terms[:6]  # the task declares 7


@njit(inline="always")
def evaluate_with_a_helper(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    code, terms = land._evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf)
    return code, (doubled(terms[0]), *terms[1:])


@njit(inline="always")
def evaluate_with_a_dict(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    code, terms = land._evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf)
    near = math.sqrt(s[0] * s[0] + s[1] * s[1]) < LIMITS["pad_radius"]
    return (land.SUCCESS if near else code), terms


def begin_uncompiled(i, fbuf, ibuf, goals, fconf):
    pass


def mistaken(
    name: str, course=fixed_course, begin=land._begin, evaluate=land._evaluate, observe=land._observe
) -> type:
    """The land task with the given functions, as a class of its own named ``name``."""
    kernel = TaskKernel(course, begin, evaluate, observe)
    cls = dataclass(frozen=True)(type(name, (land.LandTask,), {"kernel": kernel}))
    cls.__module__ = __name__
    return cls


CASES = {
    "observe_one_more": dict(observe=observe_one_more),
    "observe_one_less": dict(observe=observe_one_less),
    "evaluate_six_terms": dict(evaluate=evaluate_six_terms),
    "evaluate_with_a_helper": dict(evaluate=evaluate_with_a_helper),
    "evaluate_with_a_dict": dict(evaluate=evaluate_with_a_dict),
    "begin_uncompiled": dict(begin=begin_uncompiled),
}


def batch_error(case: str) -> str:
    """The message of building a batch of the case's task (``TaskError``), or ''."""
    from quadenv.envs import QuadBatch
    from quadenv.tasks.checks import TaskError

    cls = mistaken(f"Mistaken_{case}", **CASES[case])
    try:
        QuadBatch(1, cls())
    except TaskError as error:
        return str(error)
    return ""


if __name__ == "__main__":  # the messages, interpreted or compiled, one JSON object
    import json

    print(json.dumps({case: batch_error(case) for case in CASES}))
