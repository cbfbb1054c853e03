"""Hover: hold a target position, level and at yaw 0, from a perturbed start (the paper's Section 4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping
from quadenv.sim.blocks import distance_to, fixed_course, goal_point, observe_body
from quadenv.sim.conventions import POS_START
from quadenv.sim.layout import Layout
from quadenv.sim.rows import CONF_LAYOUT, POSITION_LIMIT, ROW, ROW_LAYOUT
from quadenv.tasks.base import (
    BODY_ENTRIES,
    GOAL_CONFIG,
    Evaluation,
    ObservationEntry,
    RewardWeights,
    StartDistribution,
    Task,
    TaskKernel,
    at_rest,
    check_position,
    check_tilt_limit,
    entry_layout,
    goal_config,
    goal_step,
    njit,
    option_array,
)
from quadenv.tasks.terms import REWARD_TERMS

OBSERVATION = (
    ObservationEntry(
        "target_error",
        3,
        "m",
        "target position minus position, inertial",
        labels=("x_target - x", "y_target - y", "z_target - z"),
    ),
    *BODY_ENTRIES,
)
OBS_AT = entry_layout(OBSERVATION).at
FLOATS = Layout(
    "fbuf",
    (("prev_dist", 1, "distance to the target after the last step [m]"),),
    start=ROW_LAYOUT.size,
)
CONFIG = Layout("fconf", GOAL_CONFIG, start=CONF_LAYOUT.size)
FLOAT_AT, CONFIG_AT = FLOATS.at, CONFIG.at

# The benchmark's wind: a steady 1.1 m/s (0.28 N, 6 % of the weight) with gusts.
WIND = {"wind_velocity": [1.0, 0.5, 0.0], "gust_std": 0.5, "gust_timescale": 1.0}
# The Crazyflie's gap to the real vehicle (docs/model.md): a command latency of 1-2 control steps
# (10-20 ms, drawn per episode), its motor lag between 60 and 85 ms around the identified 72 ms,
# thrust and torque coefficients within 5 %, light gusts and sensor noise.
CRAZYFLIE_GAP = {
    "action_delay": [1, 2],
    "motor_tau_range": [0.06, 0.085],
    "k_range": 0.05,
    "b_range": 0.05,
    "gust_std": 0.2,
    "gust_timescale": 1.0,
    "observation_noise_std": 0.005,
}


def _hover_weights() -> RewardWeights:
    # what PPO trains past the PD cascade with (docs/training.md): every step of flight pays (alive
    # outweighs the position term within 1 m), the linear term pulls from anywhere, proximity
    # ranks the approach by its squared error and rewards holding the target exactly
    return RewardWeights(
        alive=0.5,
        position=0.5,
        proximity=1.0,
        proximity_scale=0.5,
        attitude=0.2,
        rates=0.01,
        effort=0.02,
        crash=10.0,
    )


@njit(inline="always")
def _begin(i, fbuf, ibuf, goals, fconf):
    s = (fbuf[i, ROW.state], fbuf[i, ROW.state + 1], fbuf[i, ROW.state + 2])
    fbuf[i, FLOAT_AT.prev_dist] = distance_to(goal_point(goals, i, 0), s)


@njit(inline="always")
def _evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf):
    prev_dist, inv_scale2 = fbuf[i, FLOAT_AT.prev_dist], fconf[CONFIG_AT.inv_scale2]
    code, _, dist, terms = goal_step(
        s, R, a, code, goals, i, 0, 1, prev_dist, 0.0, fconf, CONFIG_AT.weights, inv_scale2
    )
    fbuf[i, FLOAT_AT.prev_dist] = dist
    return code, terms


@njit(inline="always")
def _observe(obs, i, s, R, elapsed, fbuf, ibuf, goals, fconf):
    for j in range(3):
        obs[i, OBS_AT.target_error + j] = goals[i, 0, j] - s[POS_START + j]
    return observe_body(obs, i, OBS_AT.velocity, s, R)


CARD = """
    ## Description

    The quadcopter of Luukkonen, "Modelling and control of quadcopter" (Aalto University, 2011),
    starts near a target with the kind of perturbation of the paper's Section 4 and must hold the
    target position, level and at yaw 0. The physics is the paper's model with its errata fixed
    (Newton-Euler, Eqs. 9-12 with the drag of Eq. 21 and the rotor gyroscopic term; yaw torque
    sign of erratum E2), Table 1 parameters, integrated with RK4 at the physics step
    ``dt / substeps``; rotor commands are held over each control period of ``dt`` = 10 ms
    (100 Hz, the rate of a small flight controller's outer loop, at which one RK4 step is far more
    accurate than the paper's Euler at 0.1 ms: docs/integration.md).

    ## Action Space

    {action_space}

    ## Observation Space

    {observation_space} The attitude is
    the rotation matrix, which has no discontinuity; Euler angles follow from it exactly.
    Names and slices: ``env.unwrapped.observation_layout``.

    {observation_table}

    R_IB maps body to inertial vectors (Eq. 3). ``info`` holds ``state`` (the full 12-state,
    float64), ``reward_terms`` and, where the episode ended, ``termination_reason``.

    ## Rewards

    The weighted sum of named terms, each logged weighted in ``info["reward_terms"]`` (they sum to
    the reward); weights by ``reward={...}``:

    | Term | Per step | Weight |
    |------|----------|--------|
    | alive | 1 | 0.5 |
    | position | -distance d to the target [m] | 0.5 |
    | proximity | 1 / (1 + (d / proximity_scale)^2), proximity_scale = 0.5 m | 1.0 |
    | attitude | -(1 - cos of the rotation angle from level, yaw 0) | 0.2 |
    | rates | -norm of the body rates [rad/s] | 0.01 |
    | effort | -squared distance of the action from the hover action | 0.02 |
    | crash | -1 on a crash termination | 10.0 |
    | velocity | -speed [m/s] | 0 |
    | approach | increase of proximity over the step (potential-based shaping) | 0 |
    | progress, reach | (checkpoint terms) | 0 |

    An episode that holds the target exactly earns 1.5 per step, 1500 over 10 s. The alive term
    outweighs the position term within 1 m and the three together stay positive within 1.3 m, so
    flying on pays; proximity, ``1 - d^2 / proximity_scale^2`` near the target, ranks flights by
    the squared error that the RMS position error measures, and keeps paying for the last
    centimetres (docs/training.md).

    ## Starting State

    Position uniform within 1 m of the target per axis, each Euler angle uniform within +-10
    degrees, each velocity component within +-0.1 m/s, each body rate within +-0.1 rad/s, all from
    ``np_random``; rotors spinning at hover speed. ``reset(options={"state": s})`` starts from a
    given 12-state, ``options={"target": (x, y, z)}`` sets the target. A given state must lie in
    the flight volume, within the tilt limit, with Euler angles within +-pi, speeds within 100 m/s
    and body rates within 100 rad/s per axis; a bad seed or option raises ``ValueError`` and
    changes nothing (the generator included).

    ## Episode End

    ### Termination
    1. ``out_of_bounds``: the vehicle leaves the box of +-4 m around the target;
    2. ``tilt``: the tilt (angle between body z and inertial z) exceeds ``tilt_limit_deg`` = 75
       degrees, well before theta = 90 degrees, where W_eta is singular (erratum E1);
    3. ``non_finite``: the integration produced a non-finite state, or one whose magnitudes sum
       past 1e7 (diverging); the last state is kept, so the observation is never NaN or inf.

    ### Truncation
    The time limit: 1000 steps (10 s), the length of the paper's Section 4 simulation. The single
    env gets it from ``gymnasium.make``'s ``TimeLimit``; the vector env counts it inside and, as
    ``TimeLimit``, reports ``truncated`` on the last allowed step also where it terminated.

    ## Arguments

    ``gymnasium.make("quadenv/Hover-v0", action_mode="thrust_torque", params=None, dt=0.01,
    substeps=1, integrator="rk4", include_last_action=False, action_history=0,
    error_integral=0.0, error_integral_radius=None, observation_mode="state", disturbances=None,
    rate_loop=None, drag=True, gyroscopic=True, render_mode=None, **task)``

    * ``action_mode``: ``"rotor_speeds"``, ``"thrust_torque"`` or ``"thrust_rates"``.
    * ``params``: :class:`quadenv.QuadParams`, a mapping of its fields, or a preset's name:
      ``"luukkonen2011"`` (the default, the paper's Table 1) or ``"crazyflie21"`` (Bitcraze's
      Crazyflie 2.1, from published system identification; docs/model.md). The figures of the
      action mappings above are the default vehicle's; they follow ``params``.
    * ``dt``: control period [s]; ``substeps``: physics steps per control period;
      ``integrator``: ``"rk4"`` or ``"euler"``.
    * ``observation_mode``: ``"state"`` (the entries below) or ``"imu"``: what an IMU and its
      attitude filter give, in place of the velocity, R_IB and rates: the attitude as a unit
      quaternion (``attitude``, 4, q_w >= 0) and the body rates (``gyro``, 3); no velocity.
    * ``disturbances``: :class:`quadenv.sim.disturbances.Disturbances` or a mapping: wind and gusts,
      the ground effect, observation noise, gyro bias, motor lag, domain randomisation, action
      latency and observation delay (all off by default; docs/model.md).
    * ``rate_loop``: :class:`quadenv.sim.actions.RateLoop` of the ``thrust_rates`` mode.
    * ``drag``, ``gyroscopic``: switch Eq. 21's drag and Eq. 11's rotor term (bools; so is
      ``include_last_action``).
    * ``action_history``: the observation ends with the last K actions (0 to 64; 0: as
      ``include_last_action`` says, which is K = 1): ``last_action``, then ``action_history``, the
      K - 1 actions before it, the latest first; a new episode's are the hover action. What a
      policy needs to estimate the lagging rotors and the latency it flies through.
    * ``error_integral``: L > 0 (up to 100) ends the observation, after the actions, with the
      integral of ``target_error`` over the episode (``error_integral``, 3, m s; on Checkpoint and
      Track of their goal error, ``checkpoint_error`` and ``position_error``): each
      observation adds the control period times the ``target_error`` it holds (as observed:
      after the observation delay and noise) and clips each axis to +-L; a new episode starts it
      at 0 before its first observation. With it a policy can cancel a steady force it does not
      observe (a wind, a vehicle heavier than nominal), as a PID's integral does; 0 (the
      default): none. ``error_integral_radius`` r [m] (None: everywhere) adds only the
      observations whose goal error is within r of the goal, so that the approach from a far
      start does not wind the integral up.
    * task keywords (:class:`quadenv.tasks.HoverTask`): ``target``, ``start``,
      ``arena_half_extent``, ``tilt_limit_deg``, ``reward``; or ``task=HoverTask(...)``.
    * ``render_mode``: ``"rgb_array"``, or ``"human"``: a pygame window (``pip install
      "quadenv[human]"``; refused at make without pygame).

    ## Version History

    * v0: initial release.
    """


@dataclass(frozen=True)
class HoverTask(Task):
    """Configuration of the hover task.

    target: target position [m]. start: the perturbation of the start around the target.
    arena_half_extent: the flight volume is the box target +- this [m] per axis.
    tilt_limit_deg: tilt (angle between body z and inertial z) that ends the episode [deg].
    reward: the weights of the reward terms.
    """

    target: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start: StartDistribution = field(default_factory=StartDistribution)
    arena_half_extent: float = 4.0
    tilt_limit_deg: float = 75.0
    reward: RewardWeights = field(default_factory=_hover_weights)

    observation = OBSERVATION
    reward_terms = REWARD_TERMS
    float_fields = FLOATS
    config_fields = CONFIG
    kernel = TaskKernel(fixed_course, _begin, _evaluate, _observe)
    reset_options: ClassVar[dict[str, int]] = {"target": 1}
    evaluation = Evaluation(
        goal_error="target_error",
        suites={
            "hover": {},  # hold the target from the perturbed start
            # the wind, gusts and sensor noise
            "hover_wind": {"kwargs": {"disturbances": {**WIND, "observation_noise_std": 0.005}}},
            # the simulated vehicle 20 % heavier (lighter) than the nominal one the controllers assume
            "hover_heavy": {"vehicle": {"m": 1.2}},
            "hover_light": {"vehicle": {"m": 0.8}},
            # the Crazyflie 2.1 preset, nominal and with the gap to the real vehicle
            "hover_crazyflie": {"kwargs": {"params": "crazyflie21"}},
            "hover_crazyflie_gap": {"kwargs": {"params": "crazyflie21", "disturbances": CRAZYFLIE_GAP}},
        },
        reference_policy="cascade",
    )
    card = CARD

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", check_vector("target", self.target))
        half = check_number("arena_half_extent", self.arena_half_extent, low=0.0, low_open=True)
        object.__setattr__(self, "arena_half_extent", half)
        object.__setattr__(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))
        if self.start.position >= self.arena_half_extent:
            raise ValueError(
                f"start.position ({self.start.position}) must be below arena_half_extent "
                f"({self.arena_half_extent})"
            )

    @classmethod
    def from_dict(cls, values) -> HoverTask:
        return from_mapping(cls, values, "hover task")

    def check_limits(self) -> None:
        super().check_limits()
        check_position("target", self.target)
        check_number("arena_half_extent", self.arena_half_extent, high=POSITION_LIMIT)

    def config_values(self, dt: float) -> np.ndarray:
        return np.array(goal_config(self))

    def fixed_episode(self):
        goals = self.goals()
        return (goals, *self.bounds(goals))

    def start_center(self, course: np.ndarray | None = None) -> np.ndarray:
        return at_rest(self.target if course is None else course[0])

    def plan(self, rng: np.random.Generator, options: dict):
        target = options.pop("target", None)
        if target is not None:
            target = option_array("target", target)
            check_position("options['target']", target)
        goals = self.goals(target)
        return (goals, *self.bounds(goals))

    def render_targets(self, course: np.ndarray, ints: np.ndarray, t: float) -> dict:
        return {"target": course[0]}

    def goals(self, target=None) -> np.ndarray:
        """The goal array (1, 3) for a target (default: the configured one)."""
        target = self.target if target is None else check_vector("options['target']", target)
        return np.asarray(target, dtype=np.float64)[None, :]

    def bounds(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return goals[0] - self.arena_half_extent, goals[0] + self.arena_half_extent
