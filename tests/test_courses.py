"""The compiled course draw (quadenv.tasks.courses) gives CheckpointTask's random courses.

Facts from the task itself: ``CheckpointTask(layout="random").random_course`` from the same PCG64
generator gives the same course, bit for bit, and leaves the generator where ``draw_course`` does.
The interpreted run happens in a subprocess with ``QUADENV_DISABLE_JIT=1``.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from quadenv import _jit
from quadenv.tasks import CheckpointTask
from quadenv.tasks.courses import draw_course

SEEDS = [0, 1, 2, 3, 17, 2**32 - 1, 987654321, 2**63 + 5]
KS = (1, 4, 7)
# start, leg_length, max_climb: the default, and climbs as long as the shortest legs
SETTINGS = [((0.0, 0.0, 1.0), (1.0, 2.0), 0.5), ((-1.5, 2.25, 0.3), (0.5, 3.0), 0.5)]


def task(k, start, leg_length, max_climb):
    return CheckpointTask(
        layout="random", num_checkpoints=k, start_position=start, leg_length=leg_length,
        max_climb=max_climb,
    )  # fmt: skip


def courses(seeds, ks, settings):
    """Each draw_course of ``seeds`` x ``ks`` x ``settings``, then the generator's next double."""
    out = []
    for seed in seeds:
        for k in ks:
            for start, leg_length, max_climb in settings:
                rng = np.random.Generator(np.random.PCG64(seed))
                points = draw_course(rng, k, start, leg_length, max_climb)
                out.append(np.append(points.ravel(), rng.random()))
    return np.concatenate(out)


@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("k", KS)
@pytest.mark.parametrize("seed", SEEDS)
def test_draw_course_is_the_tasks_random_course(seed, k, setting):
    start, leg_length, max_climb = setting
    rng, expected_rng = (np.random.Generator(np.random.PCG64(seed)) for _ in range(2))
    points = draw_course(rng, k, start, leg_length, max_climb)
    expected = task(k, *setting).random_course(expected_rng)
    assert points.shape == (k, 3) and points.dtype == np.float64
    np.testing.assert_array_equal(points.view(np.uint64), expected.view(np.uint64))
    assert rng.bit_generator.state == expected_rng.bit_generator.state
    assert rng.random() == expected_rng.random()


def test_many_courses_are_the_tasks_random_courses():
    # enough legs that Python's v ** 2 (libm's pow) and v * v differ on some (seed 0 to 199 hold
    # one such course with glibc 2.36): the course squares as Python does
    for seed in range(200):
        rng, expected_rng = (np.random.Generator(np.random.PCG64(seed)) for _ in range(2))
        points = draw_course(rng, 7, (0.0, 0.0, 1.0), (1.0, 2.0), 0.5)
        expected = task(7, (0.0, 0.0, 1.0), (1.0, 2.0), 0.5).random_course(expected_rng)
        np.testing.assert_array_equal(points.view(np.uint64), expected.view(np.uint64))
        assert rng.random() == expected_rng.random()


def test_math_cos_and_sin_are_numpys_on_this_machine():
    # the course turns with math.cos / math.sin (libm, as compiled code does), the task with np's
    headings = np.random.default_rng(1).uniform(-4 * np.pi, 4 * np.pi, 10**5).tolist()
    assert all(math.cos(h) == np.cos(h) and math.sin(h) == np.sin(h) for h in headings)


def test_a_generator_other_than_pcg64_is_refused():
    with pytest.raises(ValueError, match="PCG64"):
        draw_course(np.random.Generator(np.random.MT19937(0)), 3, (0.0, 0.0, 1.0), (1.0, 2.0), 0.5)


INTERPRETED = textwrap.dedent(
    """
    import sys
    import numpy as np
    from quadenv import _jit
    from tests.test_courses import KS, SEEDS, SETTINGS, courses

    assert not _jit.ENABLED, "QUADENV_DISABLE_JIT=1 did not disable numba"
    np.save(sys.argv[1], courses(SEEDS, KS, SETTINGS))
    """
)


@pytest.mark.skipif(not _jit.ENABLED, reason="numba is disabled in this process")
def test_interpreted_courses_equal_the_compiled_ones(tmp_path):
    from quadenv.tasks import courses as module

    assert hasattr(module.random_course, "py_func")  # really compiled here
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    out = tmp_path / "out.npy"
    subprocess.run(
        [sys.executable, "-c", INTERPRETED, str(out)], env=env, cwd=root, check=True, timeout=120
    )
    compiled = courses(SEEDS, KS, SETTINGS)
    np.testing.assert_array_equal(np.load(out).view(np.uint64), compiled.view(np.uint64))
