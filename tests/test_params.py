"""QuadParams: Table 1 verbatim, derived values by hand, validation, immutability."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from quadenv.sim.params import MODEL_FIELDS, MODEL_SIZE, QuadParams
from quadenv.sim.rotors import rotor_wrench

# Table 1 of the paper, typed in from the table (not from the code).
TABLE_1 = {
    "g": 9.81,
    "m": 0.468,
    "l": 0.225,
    "k": 2.980e-6,
    "b": 1.140e-7,
    "I_M": 3.357e-5,
    "Ixx": 4.856e-3,
    "Iyy": 4.856e-3,
    "Izz": 8.801e-3,
    "Ax": 0.25,
    "Ay": 0.25,
    "Az": 0.25,
}
# The environment's additions, documented in QuadParams.
EXTRAS = {"omega_min": 0.0, "omega_max": 880.0, "motor_tau": 0.0}
ALL_FIELDS = [f.name for f in dataclasses.fields(QuadParams)]


def names(field: str) -> str:
    """A regex that matches the field's name as a word in an error message."""
    return rf"\b{re.escape(field)}\b"


@pytest.mark.parametrize("field", sorted(TABLE_1))
def test_defaults_are_table_1_verbatim(field):
    assert getattr(QuadParams(), field) == TABLE_1[field]


@pytest.mark.parametrize("field", sorted(EXTRAS))
def test_extra_defaults(field):
    assert getattr(QuadParams(), field) == EXTRAS[field]


def test_no_other_fields():
    assert set(ALL_FIELDS) == set(TABLE_1) | set(EXTRAS)


def test_hover_speed():
    p = QuadParams()
    # sqrt(0.468 * 9.81 / (4 * 2.98e-6)) = sqrt(385157.7) = 620.61 rad/s
    assert abs(p.hover_omega - 620.61) < 0.01
    assert p.hover_omega == pytest.approx(math.sqrt(0.468 * 9.81 / (4 * 2.980e-6)), rel=1e-15)
    # Four rotors at hover speed carry the weight, each a quarter of it.
    assert 2.980e-6 * p.hover_omega**2 == pytest.approx(0.468 * 9.81 / 4, rel=1e-14)
    assert p.hover_thrust == pytest.approx(4.59108, rel=1e-14)


def test_thrust_limits_and_thrust_to_weight():
    p = QuadParams()
    # 4 * 2.98e-6 * 880^2 = 9.2308480 N; weight 4.59108 N.
    assert p.max_thrust == pytest.approx(9.230848, rel=1e-14)
    assert p.min_thrust == 0.0
    assert p.thrust_to_weight == pytest.approx(9.230848 / 4.59108, rel=1e-14)
    assert 1.95 < p.thrust_to_weight < 2.05
    assert p.omega_max / p.hover_omega == pytest.approx(1.418, abs=1e-3)


def test_max_torques_by_hand_and_from_the_rotors():
    p = QuadParams()
    # l k omega_max^2 = 0.225 * 2.98e-6 * 774400; 2 b omega_max^2 = 2 * 1.14e-7 * 774400.
    assert p.max_roll_torque == pytest.approx(0.5192352, rel=1e-14)
    assert p.max_pitch_torque == p.max_roll_torque
    assert p.max_yaw_torque == pytest.approx(0.1765632, rel=1e-14)
    top, low = p.omega_max, p.omega_min
    assert rotor_wrench([low, low, low, top], p)[1] == pytest.approx(p.max_roll_torque, rel=1e-14)
    assert rotor_wrench([low, low, top, low], p)[2] == pytest.approx(p.max_pitch_torque, rel=1e-14)
    assert rotor_wrench([low, top, low, top], p)[3] == pytest.approx(p.max_yaw_torque, rel=1e-14)


def test_max_torques_with_an_idle_floor():
    p = QuadParams(omega_min=200.0, omega_max=800.0)
    assert p.max_roll_torque == pytest.approx(0.225 * 2.98e-6 * (800.0**2 - 200.0**2), rel=1e-14)
    assert p.max_yaw_torque == pytest.approx(2 * 1.14e-7 * (800.0**2 - 200.0**2), rel=1e-14)
    assert p.min_thrust == pytest.approx(4 * 2.98e-6 * 200.0**2, rel=1e-14)


def test_vectors_and_packed_array():
    p = QuadParams(Ixx=5e-3, Iyy=6e-3, Ax=0.1, Ay=0.2, Az=0.3)
    np.testing.assert_array_equal(p.inertia, [5e-3, 6e-3, 8.801e-3])
    np.testing.assert_array_equal(p.drag, [0.1, 0.2, 0.3])
    packed = p.as_array()
    assert packed.shape == (MODEL_SIZE,) and packed.dtype == np.float64
    for i, name in enumerate(MODEL_FIELDS):
        assert packed[i] == getattr(p, name)
    assert set(MODEL_FIELDS) == set(ALL_FIELDS)


def test_integers_become_floats():
    p = QuadParams(m=1, omega_max=np.int64(900))
    assert p.m == 1.0 and type(p.m) is float
    assert p.omega_max == 900.0 and type(p.omega_max) is float


@pytest.mark.parametrize("field", ["m", "Ixx", "Iyy", "Izz", "k", "b", "l", "g"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_values_raise(field, value):
    with pytest.raises(ValueError, match=names(field)):
        QuadParams(**{field: value})


@pytest.mark.parametrize("field", ["I_M", "Ax", "Ay", "Az", "omega_min", "motor_tau"])
def test_negative_values_raise(field):
    with pytest.raises(ValueError, match=names(field)):
        QuadParams(**{field: -1e-3})


@pytest.mark.parametrize("field", ["I_M", "Ax", "Ay", "Az", "omega_min", "motor_tau"])
def test_zero_is_allowed_where_it_switches_a_term_off(field):
    assert getattr(QuadParams(**{field: 0.0}), field) == 0.0


@pytest.mark.parametrize("field", ALL_FIELDS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_raise(field, value):
    with pytest.raises(ValueError, match=names(field)):
        QuadParams(**{field: value})


@pytest.mark.parametrize("field", ["m", "k", "omega_max", "motor_tau"])
@pytest.mark.parametrize("value", ["0.5", None, True, [0.5], 1j, np.array([0.5, 0.6])])
def test_non_numbers_raise(field, value):
    with pytest.raises(ValueError, match=names(field)):
        QuadParams(**{field: value})


@pytest.mark.parametrize(("omega_min", "omega_max"), [(100.0, 100.0), (900.0, 880.0), (0.0, 0.0)])
def test_omega_max_must_exceed_omega_min(omega_min, omega_max):
    with pytest.raises(ValueError, match="omega_max"):
        QuadParams(omega_min=omega_min, omega_max=omega_max)


def test_inertia_must_be_a_rigid_body():
    with pytest.raises(ValueError, match="Izz"):
        QuadParams(Izz=2.0 * 4.856e-3 + 1e-6)
    QuadParams(Izz=2.0 * 4.856e-3)  # a flat plate is the limit


def test_from_dict():
    p = QuadParams.from_dict({"m": 0.5, "Ax": 0.0})
    assert p.m == 0.5 and p.Ax == 0.0 and p.Ixx == TABLE_1["Ixx"]
    assert QuadParams.from_dict({}) == QuadParams()


def test_from_dict_unknown_key_raises_naming_it():
    with pytest.raises(ValueError, match="mass"):
        QuadParams.from_dict({"m": 0.5, "mass": 0.5})


def test_from_dict_validates():
    with pytest.raises(ValueError, match=names("k")):
        QuadParams.from_dict({"k": -1.0})


def test_replace():
    p = QuadParams().replace(m=0.5)
    assert p.m == 0.5 and p.hover_omega == pytest.approx(math.sqrt(0.5 * 9.81 / (4 * 2.98e-6)))
    with pytest.raises(ValueError, match="mass"):
        QuadParams().replace(mass=0.5)
    with pytest.raises(ValueError, match=names("m")):
        QuadParams().replace(m=-0.5)


def test_frozen_and_hashable():
    p = QuadParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 1.0
    assert p == QuadParams() and hash(p) == hash(QuadParams())
    assert p != p.replace(m=0.5)
