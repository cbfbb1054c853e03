"""The packed layouts: declared once, fields that cannot overlap, a task's fields after the
kernel's, and every per-env field written by an episode start."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the envs)
from quadenv.sim import rows as sim_rows
from quadenv.sim.dynamics import WORK_ROWS
from quadenv.sim.layout import Layout
from quadenv.tasks import checkpoint, hover, track

KERNEL_LAYOUTS = (
    sim_rows.ROW_LAYOUT,
    sim_rows.IROW_LAYOUT,
    sim_rows.CONF_LAYOUT,
    sim_rows.ICONF_LAYOUT,
    sim_rows.OUT_LAYOUT,
    sim_rows.INFO_LAYOUT,
    sim_rows.WORK_LAYOUT,
    WORK_ROWS,
)
# (layout, the kernel layout it follows)
TASK_LAYOUTS = (
    (hover.FLOATS, sim_rows.ROW_LAYOUT), (hover.CONFIG, sim_rows.CONF_LAYOUT),
    (checkpoint.FLOATS, sim_rows.ROW_LAYOUT), (checkpoint.INTS, sim_rows.IROW_LAYOUT),
    (checkpoint.CONFIG, sim_rows.CONF_LAYOUT), (track.CONFIG, sim_rows.CONF_LAYOUT),
)  # fmt: skip
ALL_DISTURBANCES = {
    "wind_velocity": (1.0, 0.5, 0.0), "gust_std": 0.5, "observation_noise_std": 0.01,
    "motor_tau": 0.02, "mass_range": 0.2, "inertia_range": 0.2, "k_range": 0.1, "b_range": 0.1,
    "gyro_bias_std": 0.01,
}  # fmt: skip


def covers_without_overlap(layout: Layout) -> bool:
    """Every index from the layout's start to its end in exactly one field."""
    owner = np.zeros(layout.size, dtype=int)
    for _, first, end in layout.spans():
        owner[first:end] += 1
    return bool(np.all(owner[layout.start :] == 1) and np.all(owner[: layout.start] == 0))


@pytest.mark.parametrize("layout", [*KERNEL_LAYOUTS, *(t for t, _ in TASK_LAYOUTS)], ids=repr)
def test_fields_cover_the_array_without_overlap(layout):
    assert covers_without_overlap(layout)
    for name in layout.names():
        at = getattr(layout.at, name)
        first = layout.slice(name).start
        assert at == first or tuple(at) == tuple(range(first, layout.slice(name).stop)), name


@pytest.mark.parametrize(("layout", "base"), TASK_LAYOUTS, ids=lambda x: repr(x)[:40])
def test_a_task_s_fields_follow_the_kernel_s(layout, base):
    assert layout.start == base.size


def test_work_rows_follow_the_integrator_s():
    assert sim_rows.WORK_LAYOUT.start == WORK_ROWS.size
    assert sim_rows.WORK_SIZE == sim_rows.WORK_LAYOUT.size


def test_layout_refuses_a_field_twice_and_bad_sizes():
    with pytest.raises(ValueError, match="twice"):
        Layout("x", (("a", 1, ""), ("a", 2, "")))
    with pytest.raises(ValueError, match="size"):
        Layout("x", (("a", -1, ""),))
    layout = Layout("x", (("a", 2, ""), ("b", 3, "")), start=4)
    assert (layout.at.a, layout.at.b, layout.size, layout.slice("b")) == (4, 6, 9, slice(6, 9))
    with pytest.raises(ValueError, match="components"):
        Layout("x", (("a", ("ok", "not ok"), ""),))


def test_a_field_s_components_have_offsets_by_name():
    layout = Layout("x", (("a", 2, ""), ("weight", ("alive", "crash"), "")), start=1)
    assert (layout.at.weight.alive, layout.at.weight.crash, layout.offsets["weight"]) == (3, 4, 3)
    assert (layout.slice("weight"), layout.size) == (slice(3, 5), 5)
    assert hover.CONFIG.at.weights.crash == hover.CONFIG.offsets["weights"] + 7


@pytest.mark.parametrize(("env_id", "kwargs"), [
    ("quadenv/Hover-v0", {}),
    ("quadenv/Checkpoint-v0", {"layout": "random"}),
    ("quadenv/Track-v0", {}),
    ("quadenv/Track-v0", {"trajectory": "random"}),
])  # fmt: skip
@pytest.mark.parametrize("num_envs", [1, 5])
@pytest.mark.parametrize("delays", [False, True])
def test_an_episode_start_writes_every_per_env_field(env_id, kwargs, num_envs, delays):
    """Every field of the per-env rows, filled with a sentinel, is written by the episode starts
    (every disturbance on, so that each one has something to write), the single env's and the
    vector env's; the info rows and the observations too. With delays the rows end with the
    delays' queues, whose slots past an episode's delay are never read."""
    disturbances = dict(ALL_DISTURBANCES)
    if delays:
        disturbances.update(action_delay=(1, 3), observation_delay=(0, 2))
    if num_envs == 1:
        env = gym.make(env_id, disturbances=disturbances, **kwargs).unwrapped
    else:
        env = gym.make_vec(env_id, num_envs=num_envs, disturbances=disturbances,
                           **kwargs).unwrapped  # fmt: skip
    b = env._batch
    b.fbuf[:] = np.nan
    b.ibuf[:] = -7
    b.info_rows[:] = np.nan
    b.obs[:] = np.nan
    env.reset(seed=3)
    rows = {"fbuf": (b.fbuf, type(b.task).float_fields, sim_rows.ROW_LAYOUT),
            "ibuf": (b.ibuf, type(b.task).int_fields, sim_rows.IROW_LAYOUT)}  # fmt: skip
    queues = sim_rows.QUEUE_LAYOUT.size if delays else 0
    assert b.fbuf.shape[1] == type(b.task).float_fields.size + queues
    for array_name, (array, task_layout, kernel_layout) in rows.items():
        array = array[:, : task_layout.size]
        for layout in (kernel_layout, task_layout):
            for name, first, end in layout.spans():
                values = array[:, first:end]
                unwritten = np.isnan(values) if array.dtype.kind == "f" else values == -7
                assert not unwritten.any(), f"{array_name} field {name!r} not written"
    assert not np.isnan(b.info_rows).any() and not np.isnan(b.obs).any()
