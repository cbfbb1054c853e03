"""Physical parameters of the quadcopter: the defaults are the paper's Table 1, verbatim.

Beside Table 1, an environment needs a few things the paper leaves open; each is documented where it
is declared. Derived values are properties, never stored, so they cannot disagree with their inputs.
:meth:`QuadParams.preset` gives the named vehicles of :data:`PRESETS` (docs/model.md cites the
source of each number).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from quadenv.config import check_config_value

# Order of the parameters in the packed array that the compiled kernels take (one row per env, so
# that domain randomisation can give each env its own mass, inertia and rotor constants).
MODEL_FIELDS = (
    "g", "m", "l", "k", "b", "I_M", "Ixx", "Iyy", "Izz", "Ax", "Ay", "Az",
    "omega_min", "omega_max", "motor_tau",
)  # fmt: skip
G, M, L, K, B, I_M, IXX, IYY, IZZ, AX, AY, AZ, OMEGA_MIN, OMEGA_MAX, MOTOR_TAU = range(len(MODEL_FIELDS))
MODEL_SIZE = len(MODEL_FIELDS)

# The named vehicles of QuadParams.preset: the paper's (the defaults) and Bitcraze's Crazyflie 2.1.
PRESETS = ("luukkonen2011", "crazyflie21")

_RAD_S_PER_RPM = 2.0 * math.pi / 60.0


# The limits of the actuators, on parameters ``nominal`` indexable in MODEL_FIELDS order (a tuple in the
# compiled kernels, :meth:`QuadParams.as_tuple` here). Their one home: QuadParams' properties, the
# action encoders and (compiled, as quadenv.sim.rotors.thrust_range and torque_spans) the env kernel
# call these. Plain Python, so that importing params imports no numba; squares as products, which
# numba vectorises and which are correctly rounded (``x**2`` goes through the C library's pow).
def squared_speed_span(nominal):
    """``omega_max^2 - omega_min^2`` [rad^2/s^2], the range of a rotor's squared speed."""
    return nominal[OMEGA_MAX] * nominal[OMEGA_MAX] - nominal[OMEGA_MIN] * nominal[OMEGA_MIN]


def thrust_range(nominal):
    """(T_min, T_max) [N]: collective thrust with all four rotors at omega_min, at omega_max."""
    t_min = 4.0 * nominal[K] * (nominal[OMEGA_MIN] * nominal[OMEGA_MIN])
    t_max = 4.0 * nominal[K] * (nominal[OMEGA_MAX] * nominal[OMEGA_MAX])
    return t_min, t_max


def torque_spans_of(nominal, span):
    """Largest (|tau_phi|, |tau_theta|, |tau_psi|) [N m] for ``span = squared_speed_span(nominal)``:
    one rotor (roll, pitch) or one spin pair (yaw) at omega_max, the opposite at omega_min.
    (These functions call none of each other, so that numba can compile each one alone.)"""
    return nominal[L] * nominal[K] * span, nominal[L] * nominal[K] * span, 2.0 * nominal[B] * span


def torque_spans(nominal):
    """:func:`torque_spans_of` the parameters ``nominal``."""
    return torque_spans_of(nominal, squared_speed_span(nominal))


@dataclass(frozen=True)
class QuadParams:
    """The quadcopter's physical parameters.

    Table 1 of the paper (SI units):

    ======  =============  ========  ======  =============  ========
    g       9.81           m/s^2     Ixx     4.856e-3       kg m^2
    m       0.468          kg        Iyy     4.856e-3       kg m^2
    l       0.225          m         Izz     8.801e-3       kg m^2
    k       2.980e-6       N s^2     Ax      0.25           kg/s
    b       1.140e-7       N m s^2   Ay      0.25           kg/s
    I_M     3.357e-5       kg m^2    Az      0.25           kg/s
    ======  =============  ========  ======  =============  ========

    ``k`` is the lift constant (f_i = k w_i^2), ``b`` the rotor drag constant (tau_Mi = b w_i^2),
    ``I_M`` the rotor inertia (the paper's I_r of Eq. 11 is the same quantity, erratum E10), ``A*``
    the linear drag coefficients of Eq. 21 in the inertial frame.

    Not in the paper, needed by an environment:

    omega_min
        Lowest rotor speed [rad/s]. 0: the paper's model has no idle floor, and ``f = k w^2`` only
        holds for rotors that do not reverse, so speeds are never negative.
    omega_max
        Highest rotor speed [rad/s]. 880 rad/s gives a thrust-to-weight ratio of 2.01
        (``4 k omega_max^2 / (m g)``), the usual margin of a small quadcopter, and is 1.42 times the
        hover speed, room for the paper's manoeuvres (they stay within 10 % of hover).
    motor_tau
        Time constant [s] of a first-order lag from commanded to actual rotor speed. 0 turns it
        off, as in the paper, where rotor speeds are set directly. The paper's conclusion names
        unmodelled motors as a limit of its model; a few tens of milliseconds is typical.

    Other vehicles on the same equations: :meth:`preset` (``QuadParams.preset("crazyflie21")``).
    """

    g: float = 9.81
    m: float = 0.468
    l: float = 0.225
    k: float = 2.980e-6
    b: float = 1.140e-7
    I_M: float = 3.357e-5
    Ixx: float = 4.856e-3
    Iyy: float = 4.856e-3
    Izz: float = 8.801e-3
    Ax: float = 0.25
    Ay: float = 0.25
    Az: float = 0.25
    omega_min: float = 0.0
    omega_max: float = 880.0
    motor_tau: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"QuadParams.{f.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"QuadParams.{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        for name in ("g", "m", "l", "k", "b", "Ixx", "Iyy", "Izz"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"QuadParams.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("I_M", "Ax", "Ay", "Az", "omega_min", "motor_tau"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"QuadParams.{name} must be non-negative, got {getattr(self, name)!r}")
        if self.omega_max <= self.omega_min:
            raise ValueError(
                f"QuadParams.omega_max ({self.omega_max}) must exceed omega_min ({self.omega_min})"
            )
        # The derived forces and speeds must be numbers too (else every step would be NaN).
        try:
            derived = (self.hover_omega, self.max_thrust, self.max_roll_torque, self.max_yaw_torque)
        except (OverflowError, ZeroDivisionError):
            derived = (math.inf,)
        if not all(math.isfinite(v) for v in derived):
            raise ValueError(
                "QuadParams give a non-finite hover speed, thrust or torque (k, b, l, m, g or "
                f"omega_max out of physical range): {self!r}"
            )
        # A rigid body's principal moments obey the triangle inequality.
        i = (self.Ixx, self.Iyy, self.Izz)
        if any(i[a] > i[(a + 1) % 3] + i[(a + 2) % 3] for a in range(3)):
            raise ValueError(
                f"QuadParams inertia (Ixx, Iyy, Izz) = {i} violates the triangle inequality"
                " of a rigid body"
            )

    # Derived values
    @property
    def hover_omega(self) -> float:
        """Rotor speed at which four rotors carry the weight, sqrt(m g / 4 k) [rad/s] (620.61)."""
        return math.sqrt(self.m * self.g / (4.0 * self.k))

    @property
    def hover_thrust(self) -> float:
        """Thrust equal to the weight, m g [N]."""
        return self.m * self.g

    @property
    def max_thrust(self) -> float:
        """Collective thrust with every rotor at omega_max [N]."""
        return thrust_range(self.as_tuple())[1]

    @property
    def min_thrust(self) -> float:
        """Collective thrust with every rotor at omega_min [N]."""
        return thrust_range(self.as_tuple())[0]

    @property
    def thrust_to_weight(self) -> float:
        """max_thrust / (m g)."""
        return self.max_thrust / self.hover_thrust

    @property
    def max_roll_torque(self) -> float:
        """Largest |tau_phi| (rotor 4 at omega_max, rotor 2 at omega_min) [N m]; equal for pitch."""
        return torque_spans(self.as_tuple())[0]

    @property
    def max_pitch_torque(self) -> float:
        """Largest |tau_theta| [N m]."""
        return self.max_roll_torque

    @property
    def max_yaw_torque(self) -> float:
        """Largest |tau_psi| (one spin pair at omega_max, the other at omega_min) [N m]."""
        return torque_spans(self.as_tuple())[2]

    @property
    def inertia(self) -> np.ndarray:
        """Body inertia diag(Ixx, Iyy, Izz) of Eq. 5 [kg m^2], shape (3,)."""
        return np.array([self.Ixx, self.Iyy, self.Izz])

    @property
    def drag(self) -> np.ndarray:
        """Drag coefficients (Ax, Ay, Az) of Eq. 21 [kg/s], shape (3,)."""
        return np.array([self.Ax, self.Ay, self.Az])

    def replace(self, **changes: float) -> QuadParams:
        """A copy with some fields changed (validated like a new instance)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"QuadParams has no field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, values: dict) -> QuadParams:
        """Build from a mapping (e.g. YAML); an unknown key raises ``ValueError`` naming it."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"unknown QuadParams key(s) {sorted(unknown)}; known: {sorted(names)}")
        return cls(**values)

    @classmethod
    def preset(cls, name: str) -> QuadParams:
        """The named vehicle ``name`` of :data:`PRESETS`: ``"luukkonen2011"``, the paper's Table 1
        (the defaults), or ``"crazyflie21"``, Bitcraze's Crazyflie 2.1 from published system
        identification (Foerster 2015 and the peers that build on it; docs/model.md gives each
        number's source and how its 'x' frame maps onto this '+' model). ``ValueError`` for
        another name, listing the known ones."""
        if name == "luukkonen2011":
            return cls()
        if name == "crazyflie21":
            return _crazyflie21(cls)
        raise ValueError(f"unknown QuadParams preset {name!r}; known: {list(PRESETS)}")

    @classmethod
    def resolve(cls, params) -> QuadParams:
        """The vehicle an env's ``params`` keyword names: None (Table 1), a QuadParams, a
        preset's name (:data:`PRESETS`) or a mapping of the fields; ``ValueError`` naming
        ``params`` for anything else."""
        if params is None:
            return cls()
        if isinstance(params, cls):
            return params
        if isinstance(params, str):
            if params not in PRESETS:
                raise ValueError(
                    "params must be a QuadParams, a mapping of its fields or a preset's name, one of "
                    f"{list(PRESETS)}; got {params!r}"
                )
            return cls.preset(params)
        check_config_value("params", cls, params)
        return cls.from_dict(params)

    @property
    def preset_name(self) -> str | None:
        """The name of the preset these parameters are, or None for another vehicle."""
        return next((name for name in PRESETS if type(self).preset(name) == self), None)

    def as_tuple(self) -> tuple[float, ...]:
        """The parameters in ``MODEL_FIELDS`` order, as the compiled per-env functions take them."""
        return tuple(getattr(self, name) for name in MODEL_FIELDS)

    def as_array(self) -> np.ndarray:
        """The parameters packed in ``MODEL_FIELDS`` order, shape (MODEL_SIZE,), float64."""
        return np.array([getattr(self, name) for name in MODEL_FIELDS], dtype=np.float64)


def _crazyflie21(cls: type[QuadParams]) -> QuadParams:
    """The Crazyflie 2.1 on the '+' model with its true arm length (docs/model.md: the body x and
    y axes run along its arms, 45 degrees from Bitcraze's frame). Each number as its source states
    it, converted here to the model's units."""
    g, m = 9.81, 0.027  # 27 g with battery (cf2x.urdf, learning-to-fly)
    k = 3.16e-10 / _RAD_S_PER_RPM**2  # Foerster's C_T, 3.16e-10 N/rpm^2 (cf2x.urdf kf) [N s^2]
    hover_omega = math.sqrt(m * g / (4.0 * k))
    # Foerster's aerodynamic drag, F = -K_aero (sum of rotor speeds [rad/s]) v, with
    # K_aero = diag(9.1785, 9.1785, 10.311) 1e-7 kg/rad (cf2x.urdf drag_coeff_xy, drag_coeff_z),
    # taken at hover as the paper's constant linear drag A [kg/s].
    rotor_sum = 4.0 * hover_omega
    return cls(
        g=g,
        m=m,
        l=0.046,  # centre to motor (crazyflie-firmware ARM_LENGTH)
        k=k,
        b=0.005964552 * k,  # Foerster's torque per thrust, 0.005964552 m (firmware THRUST2TORQUE)
        I_M=34.52e-9,  # one propeller about its axis (drone-models cf2x_L250 prop_inertia)
        Ixx=16.571710e-6,  # Foerster's principal moments (crazyflie-firmware controller_lee.c)
        Iyy=16.655602e-6,
        Izz=29.261652e-6,
        Ax=9.1785e-7 * rotor_sum,
        Ay=9.1785e-7 * rotor_sum,
        Az=10.311e-7 * rotor_sum,
        omega_min=0.0,  # the brushed motors stop at zero PWM (no idle thrust by default)
        # Foerster's PWM-to-speed map at full PWM, 0.2685 rpm * 65535 + 4070.3 rpm (cf2x.urdf of
        # safe-control-gym, pwm2rpm_scale and pwm2rpm_const): 21666 rpm
        omega_max=(0.2685 * 65535.0 + 4070.3) * _RAD_S_PER_RPM,
        motor_tau=0.072,  # identified first-order motor lag (Eschmann et al. 2024; rl-tools, RotorPy)
    )
