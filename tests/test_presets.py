"""Vehicle presets: ``QuadParams.preset`` and ``params="name"`` on every env; the Crazyflie 2.1's
numbers against its sources' own figures (docs/model.md); the baselines' gains for it, holding
hover and recovering from the paper's Section 4 start on it.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the environments)
from quadenv.baselines.controllers import (
    CRAZYFLIE21,
    SHIPPED,
    TABLE2,
    integrated_pd_gains,
    preset_name,
    stabiliser_gains,
)
from quadenv.baselines.policies import (
    CheckpointTrackerPolicy,
    HoverCascadePolicy,
    PDStabiliserPolicy,
    TrackPolicy,
)
from quadenv.baselines.tuning import decay_rates, plant_variants, step_test
from quadenv.envs import HoverEnv
from quadenv.sim.actions import ACTION_MODES
from quadenv.sim.params import PRESETS, QuadParams
from quadenv.sim.rotors import rotor_wrench

HOVER = "quadenv/Hover-v0"
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
CF = QuadParams.preset("crazyflie21")


def run_episode(env, policy, seed=0, steps=None):
    obs, first = env.reset(seed=seed)
    for k in range(steps or 10**6):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return first, info, k + 1, terminated


# The presets ------------------------------------------------------------------------------------
def test_the_default_is_table1_unchanged():
    assert PRESETS[0] == "luukkonen2011"
    assert QuadParams.preset("luukkonen2011") == QuadParams()
    assert QuadParams().hover_omega == pytest.approx(620.61, abs=0.01)
    assert gym.make(HOVER).unwrapped.params == QuadParams()
    assert gym.make(HOVER, params="luukkonen2011").unwrapped.params == QuadParams()


def test_an_unknown_preset_raises_naming_the_known_ones():
    for call in (lambda: QuadParams.preset("crazyflie"), lambda: gym.make(HOVER, params="cf2")):
        with pytest.raises(ValueError, match=r"luukkonen2011.*crazyflie21"):
            call()


def test_the_env_card_names_every_preset():
    for name in PRESETS:
        assert f'``"{name}"``' in HoverEnv.__doc__


# The Crazyflie 2.1's numbers against its sources ------------------------------------------------
def test_crazyflie_hover_speed_is_the_sources():
    # rl-tools' Crazyflie: hovering at 14475.809 rpm for 27 g and Foerster's C_T = 3.16e-10 N/rpm^2;
    # gym-pybullet-drones' HOVER_RPM, sqrt(g m / 4 kf) with g = 9.8, 14468 rpm
    assert CF.hover_omega / RPM == pytest.approx(14475.809, abs=0.01)
    assert CF.replace(g=9.8).hover_omega / RPM == pytest.approx(14468.4, abs=0.1)
    # Foerster's PWM-to-speed map (0.2685 rpm per count + 4070.3 rpm) puts hover at 59 % PWM
    assert (CF.hover_omega / RPM - 4070.3) / 0.2685 / 65535 == pytest.approx(0.591, abs=0.001)


def test_crazyflie_thrust_to_weight_is_the_sources():
    # the top of Foerster's PWM map, 21666 rpm; cf2x.urdf states thrust2weight = 2.25, whose top
    # speed (learning-to-fly's limit) is 21702 rpm
    assert CF.omega_max / RPM == pytest.approx(21666.4, abs=0.1)
    assert CF.thrust_to_weight == pytest.approx(2.25, rel=0.005)
    assert CF.thrust_to_weight * (21702.0 * RPM / CF.omega_max) ** 2 == pytest.approx(2.25, rel=2e-3)


def test_crazyflie_yaw_torque_ratio_is_foersters():
    # Foerster's torque per thrust (crazyflie-firmware THRUST2TORQUE, learning-to-fly), within the
    # span of the later identifications: rl-tools 4.665 mm, Bitcraze's 2021 stand 6.99-7.35 mm
    assert CF.b / CF.k == pytest.approx(0.005964552, rel=1e-12)
    assert 4.665e-3 < CF.b / CF.k < 7.35e-3
    # k is Foerster's C_T in N s^2; the drag is his K_aero at the hover rotor speeds
    assert CF.k * RPM**2 == pytest.approx(3.16e-10, rel=1e-12)  # N/rpm^2
    assert CF.Ax == CF.Ay == pytest.approx(9.1785e-7 * 4.0 * CF.hover_omega, rel=1e-12)
    assert CF.Az == pytest.approx(10.311e-7 * 4.0 * CF.hover_omega, rel=1e-12)
    assert (CF.m, CF.l, CF.motor_tau) == (0.027, 0.046, 0.072)
    assert (CF.Ixx, CF.Iyy, CF.Izz) == (16.571710e-6, 16.655602e-6, 29.261652e-6)


def test_the_plus_model_with_the_true_arm_is_an_x_mixer_in_a_frame_turned_45_degrees():
    # The '+' rotor map with the arm length l, its torques seen in a body frame turned 45 degrees
    # about z: every rotor acts on both axes with the arm l / sqrt(2), as in Bitcraze's 'x' mixer
    # (crazyflie-firmware power_distribution_quadrotor.c: arm = 0.707 ARM_LENGTH).
    rng = np.random.default_rng(0)
    omega = rng.uniform(0.5, 1.0, (20, 4)) * CF.omega_max
    wrench = rotor_wrench(omega, CF)
    f = CF.k * omega**2
    arm = CF.l / math.sqrt(2.0)
    c = 1.0 / math.sqrt(2.0)  # x' = (x - y) / sqrt(2), y' = (x + y) / sqrt(2)
    tau_x = c * (wrench[:, 1] - wrench[:, 2])
    tau_y = c * (wrench[:, 1] + wrench[:, 2])
    np.testing.assert_allclose(tau_x, arm * (f[:, 0] - f[:, 1] - f[:, 2] + f[:, 3]), rtol=1e-12)
    np.testing.assert_allclose(tau_y, arm * (-f[:, 0] - f[:, 1] + f[:, 2] + f[:, 3]), rtol=1e-12)
    np.testing.assert_allclose(wrench[:, 3], CF.b * (-f[:, 0] + f[:, 1] - f[:, 2] + f[:, 3]) / CF.k)


# params="crazyflie21" reaches the envs and their physics ----------------------------------------
def test_the_preset_reaches_single_and_vector_envs():
    single = gym.make(HOVER, params="crazyflie21").unwrapped
    vector = gym.make_vec(HOVER, num_envs=2, params="crazyflie21")
    assert single.params == CF and single.vehicle_params == CF
    assert vector.params == CF
    assert single.action_space == gym.make(HOVER).action_space


def fly(params, omega, steps=100, **kwargs):
    """The state after ``steps`` control periods from rest at (0, 0, 1), every rotor commanded to
    ``omega`` [rad/s] (each episode starts with its rotors at the vehicle's hover speed)."""
    env = gym.make(HOVER, params=params, action_mode="rotor_speeds", **kwargs)
    env.reset(seed=0, options={"state": np.r_[0.0, 0.0, 1.0, np.zeros(9)]})
    p = env.unwrapped.params
    action = np.full(4, 2.0 * (omega - p.omega_min) / (p.omega_max - p.omega_min) - 1.0)
    for _ in range(steps):
        _, _, terminated, _, info = env.step(action.astype(np.float32))
        assert not terminated
    return info["state"]


def test_the_envs_physics_flies_the_crazyflie():
    # every rotor at the Crazyflie's hover speed holds it still; at Table 1's, it falls
    np.testing.assert_allclose(fly("crazyflie21", CF.hover_omega)[0:9], np.r_[0, 0, 1, np.zeros(6)],
                               atol=1e-6)  # fmt: skip
    assert fly("crazyflie21", QuadParams().hover_omega)[8] < -1.0  # a sixth of its weight
    np.testing.assert_allclose(fly(None, QuadParams().hover_omega)[0:3], (0.0, 0.0, 1.0), atol=1e-6)
    # the 72 ms motor lag: full throttle from hover climbs slower at first than without it
    lagged = fly("crazyflie21", CF.omega_max, steps=5)[8]
    direct = fly("crazyflie21", CF.omega_max, steps=5, disturbances={"motor_tau": 0.0})[8]
    assert direct == pytest.approx((CF.thrust_to_weight - 1.0) * CF.g * 0.05, rel=0.05)
    assert 0.1 * direct < lagged < 0.5 * direct


def test_an_env_s_params_keyword_resolves_to_one_vehicle():
    assert QuadParams.resolve(None) == QuadParams() and QuadParams.resolve("crazyflie21") == CF
    assert QuadParams.resolve(CF) is CF and QuadParams.resolve({"m": 0.03}) == QuadParams(m=0.03)
    assert CF.preset_name == "crazyflie21" and CF.replace(m=0.03).preset_name is None


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ("crazyflie", r"params must be .* one of \['luukkonen2011', 'crazyflie21'\]"),
        (QuadParams, "params must be a QuadParams instance or a mapping"),
        (3.0, "params must be a QuadParams or a mapping"),
        ({"mass": 1.0}, r"unknown QuadParams key\(s\) \['mass'\]"),
    ],
)
def test_a_bad_params_keyword_raises_naming_it(params, match):
    with pytest.raises(ValueError, match=match):
        QuadParams.resolve(params)


# The baselines' gains for the Crazyflie ---------------------------------------------------------
def test_baselines_take_the_vehicles_gains_from_the_env():
    cf_env, default_env = gym.make(HOVER, params="crazyflie21"), gym.make(HOVER)
    assert preset_name(CF) == "crazyflie21" and preset_name(None) == "luukkonen2011"
    assert preset_name(CF.replace(m=0.03)) is None
    assert integrated_pd_gains(CF) == CRAZYFLIE21 and integrated_pd_gains(None) == SHIPPED
    assert stabiliser_gains(CF) == TABLE2  # Eq. 23 scales Table 2 by the vehicle's m and I
    for cls in (HoverCascadePolicy, CheckpointTrackerPolicy):
        assert cls(cf_env).gains == CRAZYFLIE21 and cls(default_env).gains == SHIPPED
        assert cls(cf_env, gains=SHIPPED).gains == SHIPPED
    track = gym.make("quadenv/Track-v0", params="crazyflie21")
    assert TrackPolicy(track).gains == CRAZYFLIE21
    assert PDStabiliserPolicy(cf_env).gains == TABLE2
    spec = {"dt": 0.01, "observation_layout": cf_env.unwrapped.observation_layout,
            "evaluation": cf_env.unwrapped.evaluation}  # fmt: skip
    assert HoverCascadePolicy(params="crazyflie21", **spec).params == CF


def test_crazyflie_gains_are_stable_on_every_plant_variant():
    variants = plant_variants(CF)
    assert variants["motor lag 102 ms"].motor_tau == pytest.approx(0.102)
    for name, plant in variants.items():
        rates = decay_rates(CRAZYFLIE21, CF, plant)
        assert min(rates.values()) > 1.0, (name, rates)
    assert step_test(CRAZYFLIE21, CF)


def section4(cls, **kwargs):
    """The states of 10 s from the paper's Section 4 start, xi = (0, 0, 1) m and eta = (10, 10, 10)
    degrees at rest, towards z = 0, in the env on the Crazyflie."""
    env = gym.make(HOVER, params="crazyflie21", target=(0.0, 0.0, 0.0), **kwargs)
    policy = cls(env)
    start = np.r_[0.0, 0.0, 1.0, np.radians([10.0, 10.0, 10.0]), np.zeros(6)]
    obs, _ = env.reset(seed=0, options={"state": start})
    states = []
    for _ in range(1000):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        states.append(info["state"])
    return np.array(states)


def test_section4_recovery_on_the_crazyflie():
    # Table 2 as Eq. 23 scales it (by the Crazyflie's m and I): altitude and angles settled by 5 s,
    # as on Table 1 (tests/test_paper_sections_4_5.py: within 7 cm, 0.2 degrees); the 72 ms motor
    # lag, which the paper's model lacks, leaves the angles within 0.3 degrees at 5 s
    after = section4(PDStabiliserPolicy)[500:]
    assert np.abs(after[:, 2]).max() < 0.07
    assert np.degrees(np.abs(after[:, 3:6])).max() < 0.5
    assert np.degrees(np.abs(after[200:, 3:6])).max() < 0.1  # and within 0.1 degrees by 7 s
    direct = section4(PDStabiliserPolicy, disturbances={"motor_tau": 0.0})[500:]
    assert np.degrees(np.abs(direct[:, 3:6])).max() < 0.2  # without the lag, Table 1's figures
    # the cascade with the Crazyflie's gains holds the position too
    after = section4(HoverCascadePolicy)[500:]
    assert np.abs(after[:, 0:3]).max() < 0.05
    assert np.degrees(np.abs(after[:, 3:6])).max() < 0.2


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_cascade_holds_hover_on_the_crazyflie(mode):
    env = gym.make(HOVER, params="crazyflie21", action_mode=mode)
    policy = HoverCascadePolicy(env)
    for seed in (0, 1):
        first, info, steps, terminated = run_episode(env, policy, seed=seed, steps=500)
        assert not terminated and steps == 500
        assert np.linalg.norm(first["state"][0:3] - (0.0, 0.0, 1.0)) > 0.05  # a perturbed start
        state = info["state"]  # after 5 s: within 2 cm of the target, level, still
        assert np.abs(state[0:3] - (0.0, 0.0, 1.0)).max() < 0.02
        assert np.abs(state[3:6]).max() < np.radians(1.0)
        assert np.abs(state[6:9]).max() < 0.05


def test_stabiliser_and_tracker_on_the_crazyflie():
    env = gym.make(HOVER, params="crazyflie21")
    _, info, _, terminated = run_episode(env, PDStabiliserPolicy(env), seed=3, steps=600)
    assert not terminated
    assert abs(info["state"][2] - 1.0) < 0.05 and np.abs(info["state"][3:6]).max() < np.radians(0.5)
    _, info, _, terminated = run_episode(env, CheckpointTrackerPolicy(env), seed=3, steps=600)
    assert not terminated and np.abs(info["state"][0:3] - (0.0, 0.0, 1.0)).max() < 0.02
