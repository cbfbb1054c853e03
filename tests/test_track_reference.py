"""The Track task's reference trajectories, its configuration and its baseline.

* The reference (quadenv.sim.trajectory): velocity and acceleration are the difference quotients of
  position and velocity (second-order convergence); jounce legs start and end at rest at their
  waypoints and join continuously; the periodic shapes repeat after their ramp; compiled and
  interpreted runs agree to rounding.
* TrackTask: validation errors name the field; points() and bounds() cover the reference.
* TrackPolicy on the model, fed the Track observation built from the true state and the
  reference: the RMS position error over the default course is 2.9 mm (bound 10 mm), over the
  default figure eight 10 mm (bound 30 mm); without the feed-forward, 35 mm on the course.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from quadenv import _jit
from quadenv.baselines import POLICIES, TrackPolicy
from quadenv.baselines.policies import estimate
from quadenv.sim import trajectory as tr
from quadenv.sim.actions import torque_max
from quadenv.sim.dynamics import rotation_matrix, step
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix
from quadenv.tasks.checkpoint import L_COURSE, CheckpointTask
from quadenv.tasks.hover import HoverTask
from quadenv.tasks.track import TrackTask

P = QuadParams()
DT = 0.01
KINDS = ("course", "figure_eight", "helix", "random")


def reference(task, t, points=None):
    points = task.points(np.random.default_rng(3)) if points is None else points
    return tr.reference_states(t, points, task.kind, task.parameters())


def jounce_task(**kw):
    return TrackTask(**{"checkpoints": ((1.0, 0.5, 1.2), (1.0, 0.5, 1.2), (-0.5, 1.5, 0.8)), **kw})


# The reference --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "task",
    [TrackTask(), jounce_task(max_speed=0.3, jounce_b=0.3), TrackTask(trajectory="figure_eight"),
     TrackTask(trajectory="helix", helix_climb=-0.4, ramp=1.5), TrackTask(trajectory="random")],
    ids=["course", "course_max_speed", "figure_eight", "helix", "random"],
)  # fmt: skip
def test_derivatives_are_the_difference_quotients(task):
    points = task.points(np.random.default_rng(3))
    t = np.linspace(-0.5, task.episode_duration(points) + 1.0, 397)
    errors = []
    for h in (2e-3, 1e-3):
        ahead, behind = reference(task, t + h, points), reference(task, t - h, points)
        quotient = (ahead - behind) / (2.0 * h)  # (T, 9): d/dt of position, velocity, acceleration
        here = reference(task, t, points)
        errors.append(np.abs(quotient[:, 0:6] - here[:, 3:9]).max())
    assert errors[1] < 1e-5
    assert errors[1] < 0.3 * errors[0]  # second order: a quarter for half the step


def test_jounce_legs_start_and_end_at_rest_at_their_waypoints_and_join_continuously():
    task = jounce_task(max_speed=0.4)
    points = task.points()
    b, c = task.jounce_b, task.jounce_c
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    coasts = np.maximum(c, lengths / task.max_speed - 4.0 * b)
    boundaries = np.concatenate([[0.0], np.cumsum(8.0 * b + coasts)])
    assert task.trajectory_duration(points) == pytest.approx(boundaries[-1], rel=1e-12)
    at = reference(task, boundaries, points)
    np.testing.assert_allclose(at[:, 0:3], points, atol=1e-12)
    np.testing.assert_allclose(at[:, 3:9], 0.0, atol=1e-12)
    eps = 1e-7
    jump = reference(task, boundaries + eps, points) - reference(task, boundaries - eps, points)
    assert np.abs(jump).max() < 1e-6
    # before the start at the start, after the end at the last waypoint, exactly and at rest
    hold = reference(task, np.array([-5.0, boundaries[-1] + 1e-9, boundaries[-1] + 50.0]), points)
    np.testing.assert_array_equal(hold[0], [*points[0], 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(hold[1:, 0:3], points[[-1, -1]])
    np.testing.assert_array_equal(hold[1:, 3:], 0.0)
    # the plateau speed of a leg stays within max_speed
    assert np.linalg.norm(reference(task, np.linspace(0, boundaries[-1], 2001), points)[:, 3:6],
                          axis=1).max() <= task.max_speed * (1 + 1e-9)  # fmt: skip


def test_a_course_leg_is_the_baselines_jounce_leg():
    from quadenv.baselines.trajectory import JounceLeg

    task = TrackTask()
    points = task.points()
    t = np.linspace(0.0, 6.0, 301)
    leg = JounceLeg(tuple(points[0]), tuple(points[1]), b=task.jounce_b, c=task.jounce_c).sample(t)
    ours = reference(task, t, points)
    for k, field in enumerate(("position", "velocity", "acceleration")):
        np.testing.assert_allclose(ours[:, 3 * k : 3 * k + 3], getattr(leg, field), atol=1e-12)


@pytest.mark.parametrize("kind", ["figure_eight", "helix"])
def test_periodic_shapes_repeat_after_the_ramp_and_start_at_rest(kind):
    task = TrackTask(trajectory=kind)
    t = np.linspace(task.ramp, task.ramp + 3.0 * task.period, 503)
    now, later = reference(task, t), reference(task, t + task.period)
    climb = task.helix_climb if kind == "helix" else 0.0
    np.testing.assert_allclose(later[:, 0:3] - now[:, 0:3], np.tile([0.0, 0.0, climb], (len(t), 1)),
                               atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(later[:, 3:9], now[:, 3:9], atol=1e-9)
    start = reference(task, np.array([-1.0, 0.0]))
    np.testing.assert_allclose(start[:, 0:3], np.tile(task.start_position, (2, 1)), atol=1e-15)
    np.testing.assert_allclose(start[:, 3:9], 0.0, atol=1e-15)
    # after the ramp the phase runs at 2 pi / period: the speed of the shape at full rate
    speed = np.linalg.norm(now[:, 3:6], axis=1)
    w = 2.0 * np.pi / task.period
    if kind == "helix":
        expected = w * np.hypot(task.helix_radius, task.helix_climb / (2.0 * np.pi))
        np.testing.assert_allclose(speed, expected, rtol=1e-12)
    else:
        ax, ay = task.figure_eight_size
        assert speed.max() == pytest.approx(w * np.hypot(ax, 2.0 * ay), rel=1e-3)


def test_duration_and_packed_parameters():
    task = TrackTask(trajectory="helix", period=7.0, duration=12.5, figure_eight_size=(2.0, 1.0))
    tconf = np.concatenate([np.full(5, np.nan), task.parameters(), np.full(2, np.nan)])
    points = task.points()
    assert tr.duration(points, 1, task.kind, tconf, 5) == 12.5
    assert tconf[5 + tr.T_PERIOD] == 7.0
    assert tuple(tconf[5 + tr.T_EIGHT : 5 + tr.T_EIGHT + 2]) == (2.0, 1.0)
    shifted = tr.reference_states(np.array([3.0]), points, task.kind, tconf, base=5)
    np.testing.assert_array_equal(shifted, reference(task, np.array([3.0])))
    assert tr.TCONF_SIZE == sum(size for _, size in tr.TCONF_FIELDS) == task.parameters().size
    course = TrackTask()
    pts = course.points()
    assert tr.duration(pts, len(pts), course.kind, course.parameters(), 0) == pytest.approx(4 * 6.0)
    assert course.episode_duration(pts) == pytest.approx(4 * 6.0 + course.final_hold)
    # count limits the rows: a course cut after its first leg holds its first waypoint
    held = tr.reference_states(np.array([100.0]), pts, course.kind, course.parameters(), count=2)
    np.testing.assert_array_equal(held[0, 0:3], pts[1])


COMPARE = textwrap.dedent(
    """
    import sys
    import numpy as np
    from quadenv import _jit
    from quadenv.sim import trajectory as tr
    from quadenv.tasks.track import TrackTask

    def compute():
        out = {}
        for kind in ("course", "figure_eight", "helix"):
            task = TrackTask(trajectory=kind, max_speed=0.5 if kind == "course" else 0.0)
            t = np.linspace(-1.0, task.episode_duration(task.points()) + 1.0, 1001)
            out[kind] = tr.reference_states(t, task.points(), task.kind, task.parameters())
        out["unit"] = tr.unit_profile(np.linspace(-1.0, 8.0, 901), 0.7, 1.3)
        return out
    """
)


@pytest.mark.skipif(not _jit.ENABLED, reason="numba is disabled in this process")
def test_compiled_equals_interpreted(tmp_path):
    assert hasattr(tr._reference_batch, "py_func")  # really compiled here
    script = COMPARE + "\nassert not _jit.ENABLED\nnp.savez(sys.argv[1], **compute())\n"
    env = {**os.environ, "QUADENV_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", script, str(tmp_path / "out.npz")], env=env, check=True,
                   timeout=120)  # fmt: skip
    namespace: dict = {}
    exec(COMPARE, namespace)
    compiled = namespace["compute"]()
    interpreted = np.load(tmp_path / "out.npz")
    for name, value in compiled.items():
        np.testing.assert_allclose(interpreted[name], value, rtol=1e-12, atol=1e-12, err_msg=name)


# The configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("values", "field"),
    [({"trajectory": "square"}, "trajectory"), ({"jounce_b": 0.0}, "jounce_b"),
     ({"jounce_c": -1.0}, "jounce_c"), ({"max_speed": -0.1}, "max_speed"),
     ({"period": float("nan")}, "period"), ({"duration": 0}, "duration"), ({"ramp": -1}, "ramp"),
     ({"helix_radius": -1.0}, "helix_radius"), ({"helix_climb": "up"}, "helix_climb"),
     ({"figure_eight_size": (1.0, 0.0)}, "figure_eight_size"),
     ({"figure_eight_size": (1.0,)}, "figure_eight_size"), ({"lookahead": 0.5}, "lookahead"),
     ({"lookahead": (0.5, -0.1)}, "lookahead[1]"), ({"lookahead": (11.0,)}, "lookahead[0]"),
     ({"start_position": (0, 0)}, "start_position"), ({"checkpoints": ((1, 2),)}, "checkpoints"),
     ({"num_checkpoints": 0}, "num_checkpoints"), ({"leg_length": (2.0, 1.0)}, "leg_length"),
     ({"max_climb": -1.0}, "max_climb"), ({"arena_margin": 0.0}, "arena_margin"),
     ({"tilt_limit_deg": 95.0}, "tilt_limit_deg"), ({"final_hold": -1}, "final_hold"),
     ({"reward": {"tracking": -1.0}}, "tracking"),
     ({"reward": {"proximity_scale": 0.0}}, "proximity_scale"),
     ({"start": {"angle_deg": 50}}, "angle_deg"),
     ({"wobble": 1}, "wobble")],
)  # fmt: skip
def test_validation_names_the_field(values, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        TrackTask.from_dict(values)


def test_from_dict_and_points():
    task = TrackTask.from_dict({"trajectory": "course", "checkpoints": [[1, 0, 1], [1, 1, 1]],
                                "lookahead": [0.1, 0.2], "reward": {"tracking": 2.0}})  # fmt: skip
    assert task.lookahead == (0.1, 0.2) and task.reward.tracking == 2.0 and task.reward.alive == 0.5
    np.testing.assert_array_equal(task.points(), [[0, 0, 1], [1, 0, 1], [1, 1, 1]])
    np.testing.assert_array_equal(TrackTask().points(), [(0.0, 0.0, 1.0), *L_COURSE])
    assert TrackTask().max_points == 5 and TrackTask(trajectory="helix").max_points == 1
    # the random course is CheckpointTask.random_course's, drawn from the rng
    random = TrackTask(trajectory="random", num_checkpoints=6, start_position=(1.0, 2.0, 1.5))
    drawn = random.points(np.random.default_rng(7))
    expected = CheckpointTask(start_position=(1.0, 2.0, 1.5), layout="random",
                              num_checkpoints=6).random_course(np.random.default_rng(7))  # fmt: skip
    np.testing.assert_array_equal(drawn, np.vstack([[1.0, 2.0, 1.5], expected]))
    assert drawn.shape == (random.max_points, 3)
    with pytest.raises(ValueError, match="rng"):
        random.points()


@pytest.mark.parametrize("kind", KINDS)
def test_bounds_cover_the_reference_with_the_margin(kind):
    task = TrackTask(trajectory=kind, helix_climb=0.6, arena_margin=0.5)
    points = task.points(np.random.default_rng(11))
    lo, hi = task.bounds(points)
    horizon = task.episode_duration(points) + max(task.lookahead)
    ref = reference(task, np.linspace(0.0, horizon, 20001), points)[:, 0:3]
    assert np.all(ref >= lo + task.arena_margin - 1e-9) and np.all(ref <= hi - task.arena_margin + 1e-9)
    # and the box is tight: the reference reaches within 1 cm of every face
    assert np.all(ref.min(axis=0) - (lo + task.arena_margin) < 1e-2)
    assert np.all((hi - task.arena_margin) - ref.max(axis=0) < 1e-2)


def test_observation_layout_order():
    layout = TrackTask(lookahead=(0.2, 0.4)).observation_layout(1)
    assert list(layout) == [
        "position_error", "velocity_error", "reference_acceleration", "lookahead_error",
        "velocity", "rotation", "rates", "last_action",
    ]  # fmt: skip
    sizes = [s.stop - s.start for s in layout.values()]
    assert sizes == [3, 3, 3, 6, 3, 9, 3, 4]
    assert layout["position_error"].start == 0 and layout["last_action"].stop == 34


# The baseline ---------------------------------------------------------------------------------
def observe(task, layout, state, t, points):
    """The Track observation of the env's contract, from the true state and the reference."""
    times = np.concatenate([[t], t + np.asarray(task.lookahead)])
    ref = reference(task, times, points)
    obs = np.zeros(max(s.stop for s in layout.values()))
    obs[layout["position_error"]] = ref[0, 0:3] - state[0:3]
    obs[layout["velocity_error"]] = ref[0, 3:6] - state[6:9]
    obs[layout["reference_acceleration"]] = ref[0, 6:9]
    obs[layout["lookahead_error"]] = (ref[1:, 0:3] - state[0:3]).reshape(-1)
    obs[layout["velocity"]] = state[6:9]
    obs[layout["rotation"]] = rotation_matrix(state[3:6]).reshape(9)
    obs[layout["rates"]] = state[9:12]
    return obs.astype(np.float32), ref[0, 0:3]


def fly(task, feedforward=True):
    """RMS and largest position error [m] of TrackPolicy over an episode, on the model at 100 Hz,
    acting in thrust_torque mode as the env applies it (quadenv.sim.actions, then the Eq. 24 mixer)."""
    layout = task.observation_layout(0)
    policy = TrackPolicy(params=P, action_mode="thrust_torque", dt=DT, observation_layout=layout,
                         evaluation=TrackTask.evaluation, feedforward=feedforward)  # fmt: skip
    points = task.points(np.random.default_rng(0))
    state = np.zeros(12)
    state[0:3] = points[0]
    errors = []
    for k in range(round(task.episode_duration(points) / DT)):
        obs, r_ref = observe(task, layout, state, k * DT, points)
        errors.append(np.linalg.norm(r_ref - state[0:3]))
        action = policy.predict(obs)[0].astype(np.float64)
        thrust = P.min_thrust + (action[0] + 1.0) / 2.0 * (P.max_thrust - P.min_thrust)
        omega = mix(np.concatenate([[thrust], action[1:] * torque_max(P)]), P)
        state = step(state, omega, DT, P)
    errors = np.array(errors)
    return float(np.sqrt(np.mean(errors**2))), float(errors.max())


def test_track_policy_follows_the_default_course():
    rms, worst = fly(TrackTask())
    assert rms < 0.01 and worst < 0.02  # measured: 2.9 mm RMS, 5.8 mm at worst
    rms_without, _ = fly(TrackTask(), feedforward=False)
    assert rms_without > 5.0 * rms  # measured 35 mm: the feed-forward does the tracking


def test_track_policy_follows_the_figure_eight():
    rms, _ = fly(TrackTask(trajectory="figure_eight"))
    assert rms < 0.03  # measured: 10 mm RMS


def test_track_policy_batches_like_single_envs_and_reads_the_track_entries():
    task = TrackTask()
    layout = task.observation_layout(1)
    track = TrackTask.evaluation
    assert POLICIES["track_pd"] is TrackPolicy
    rng = np.random.default_rng(5)
    states = np.zeros((3, 12))
    states[:, 0:3] = rng.normal(0.0, 0.1, (3, 3)) + task.start_position
    states[:, 6:9] = rng.normal(0.0, 0.2, (3, 3))
    obs = np.stack([observe(task, layout, s, 1.3, task.points())[0] for s in states])
    batch = TrackPolicy(params=P, dt=DT, observation_layout=layout, evaluation=track)
    actions, _ = batch.predict(obs)
    for i in range(3):
        single = TrackPolicy(params=P, dt=DT, observation_layout=layout, evaluation=track)
        np.testing.assert_allclose(single.predict(obs[i])[0], actions[i], atol=1e-6)
    est = estimate(obs.astype(np.float64), layout, track)
    ref = reference(task, np.array([1.3]))[0]
    np.testing.assert_allclose(est.position, states[:, 0:3] - ref[0:3], atol=1e-5)
    np.testing.assert_allclose(est.reference_velocity, np.tile(ref[3:6], (3, 1)), atol=1e-5)
    np.testing.assert_allclose(est.reference_acceleration, np.tile(ref[6:9], (3, 1)), atol=1e-5)
    hover = {"target_error": slice(0, 3), "velocity": slice(3, 6), "rotation": slice(6, 15),
             "rates": slice(15, 18)}  # fmt: skip
    assert estimate(np.zeros((1, 18)), hover, HoverTask.evaluation).reference_velocity is None
    with pytest.raises(ValueError, match="moving reference"):
        TrackPolicy(params=P, dt=DT, observation_layout=hover, evaluation=HoverTask.evaluation)
    with pytest.raises(ValueError, match="no 'position_error' entry"):
        TrackPolicy(params=P, dt=DT, observation_layout=hover, evaluation=track)
