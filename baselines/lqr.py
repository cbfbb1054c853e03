"""LQR at hover: the paper's model linearised about hover, a discrete Riccati gain, the rotor box as
saturation.

The model is the env's own control step, linearised exactly: at the hover equilibrium every stage
of an RK4 step sits at the equilibrium, so the Jacobian of the step is the RK4 step of the
linearised continuous model, ``A_h = I + M + M^2/2 + M^3/6 + M^4/24`` with ``M = h A_c`` and
``B_h = h (I + M/2 + M^2/6 + M^3/24) B_c`` for the physics step ``h = dt / substeps`` (explicit
Euler: ``I + M`` and ``h B_c``), composed over the substeps (``tests/test_lqr_mpc.py`` holds it to
finite differences of the env's step). Its state is the 12-state relative to the goal,
``x = [xi - xi_goal, eta, xi_dot, nu]``; its input ``u`` is the wrench minus the hover wrench in
the units of the ``thrust_torque`` action (thrust over half its range, torques over their spans),
so that the weights of the inputs compare.

Where the vehicle has a motor lag (``params.motor_tau`` > 0: the Crazyflie preset's 72 ms) the
rotors do not follow the command at once, and the model carries their speeds as four more states
(:func:`discretise_lagged`): the env's step with the exact first-order lag that its integrator
evaluates at each stage, linearised at hover, the input the commanded wrench through the mixer.
No observation gives the rotor speeds; the policy estimates them from its own commands
(:class:`LinearPolicy`).

:class:`LQRPolicy` closes the loop on the observation as the other baselines do
(:mod:`quadenv.baselines.policies`), in every action mode: ``wrench = hover - K x`` (plus the
reference's feed-forward on Track), saturated to the rotor-speed box by the env's own mixer
(:func:`quadenv.sim.rotors.mix`, roll and pitch kept first), then encoded for the env's action mode.
docs/baselines.md says how the weights were chosen and what the policy flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from quadenv.baselines.inversion import attitude_and_thrust, drag_compensated
from quadenv.baselines.policies import Estimate, ScriptedPolicy
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import lag_factors, rotor_lag

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r")
INTEGRATORS = ("rk4", "euler")


def _scipy_linalg():
    try:
        from scipy import linalg
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            'the LQR and MPC baselines need scipy: pip install "quadenv[optimal]"'
        ) from None
    return linalg


@dataclass(frozen=True)
class LinearModel:
    """The env's control step linearised at hover: ``x' = A x + B u`` (module docstring).

    ``A`` (n, n), ``B`` (n, 4): n = 12, or 16 where the vehicle has a motor lag (``motor_tau`` [s]
    > 0; the last four states are the rotor speeds minus the hover speed [rad/s]);
    ``input_scale`` (4,): the wrench [N, N m] of a unit of each input; ``hover_wrench`` (4,): the
    wrench at the equilibrium [N, N m]; ``hover_omega``: the rotor speed there [rad/s]."""

    A: np.ndarray
    B: np.ndarray
    input_scale: np.ndarray
    hover_wrench: np.ndarray
    dt: float
    motor_tau: float = 0.0
    hover_omega: float = 0.0

    @property
    def num_states(self) -> int:
        return self.A.shape[0]

    @property
    def lagged(self) -> bool:
        """Whether the rotor speeds are states (a motor lag)."""
        return self.motor_tau > 0.0

    def wrench(self, u) -> np.ndarray:
        """The wrench [N, N m] of inputs u (..., 4)."""
        return self.hover_wrench + np.asarray(u) * self.input_scale

    def input(self, wrench) -> np.ndarray:
        """The inputs of a wrench (..., 4)."""
        return (np.asarray(wrench) - self.hover_wrench) / self.input_scale


def continuous_jacobians(params: QuadParams, drag: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(A_c, B_c)`` of the Newton-Euler model at hover (level, yaw 0, at rest, T = m g), for the
    state of :mod:`quadenv.sim.conventions` and the wrench [N, N m] as input.

    At hover ``W_eta = I``, ``R e_3 = e_3`` with ``d(R e_3) / d theta = e_x``, ``d(R e_3) / d phi =
    -e_y``; the gyroscopic torque ``I_M (q, -p, 0) omega_Gamma`` and Euler's ``nu x I nu`` vanish
    to first order (``omega_Gamma = 0`` and ``nu = 0`` there)."""
    A = np.zeros((12, 12))
    A[0:3, 6:9] = np.eye(3)  # xi' = xi_dot
    A[3:6, 9:12] = np.eye(3)  # eta' = W_eta^-1 nu, Eq. 4
    A[6, 4] = params.g  # Eq. 10: (T / m) R e_3 with T / m = g
    A[7, 3] = -params.g
    if drag:
        A[6:9, 6:9] = -np.diag(params.drag) / params.m  # Eq. 21
    B = np.zeros((12, 4))
    B[8, 0] = 1.0 / params.m
    B[9:12, 1:4] = np.diag(1.0 / params.inertia)  # Eq. 11
    return A, B


def discretise(A_c, B_c, dt: float, substeps: int = 1, integrator: str = "rk4"):
    """The step of ``x' = A_c x + B_c u`` with u held over dt: ``substeps`` steps of the
    integrator (the exact Jacobian of the env's step at an equilibrium, module docstring)."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    h = dt / substeps
    n = A_c.shape[0]
    M = h * A_c
    eye = np.eye(n)
    if integrator == "rk4":
        M2 = M @ M
        M3 = M2 @ M
        A_h = eye + M + M2 / 2.0 + M3 / 6.0 + M3 @ M / 24.0
        B_h = h * (eye + M / 2.0 + M2 / 6.0 + M3 / 24.0) @ B_c
    else:
        A_h, B_h = eye + M, h * B_c
    A, B = eye, np.zeros_like(B_h)
    for _ in range(substeps):
        A, B = A_h @ A, A_h @ B + B_h
    return A, B


def input_scale(params: QuadParams) -> np.ndarray:
    """The wrench of a unit of each ``thrust_torque`` action entry: ``(T_max - T_min) / 2`` and
    the torque spans (:mod:`quadenv.sim.actions`)."""
    from quadenv.sim.actions import thrust_range, torque_max

    t_min, t_max = thrust_range(params)
    return np.concatenate([[0.5 * (t_max - t_min)], torque_max(params)])


def _python(function):
    """The Python source of a compiled per-env function, to run it on numpy arrays or floats."""
    return getattr(function, "py_func", function)


def rotor_jacobian(params: QuadParams) -> np.ndarray:
    """``d wrench / d omega`` (4, 4) at hover, every rotor at ``hover_omega``: Eqs. 7-8 with E2
    (the thrust, roll, pitch and yaw torque per rotor speed [N s, N m s])."""
    k, l, b = params.k, params.l, params.b
    per_rotor = np.array([[k, k, k, k], [0.0, -l * k, 0.0, l * k], [-l * k, 0.0, l * k, 0.0],
                          [-b, b, -b, b]])  # fmt: skip
    return 2.0 * params.hover_omega * per_rotor


def lagged_jacobians(params: QuadParams, drag: bool = True):
    """``(A_c, B_w, B_wdot)``: the Newton-Euler model at hover (:func:`continuous_jacobians`) with
    the rotor speeds [rad/s] and their accelerations [rad/s^2] as inputs, (12, 12), (12, 4),
    (12, 4). The accelerations enter through the rotors' yaw reaction ``I_M w_dot`` of Eq. 6 (E2's
    spins); the gyroscopic torque stays second order (``omega_Gamma = 0`` at hover)."""
    A_c, B_c = continuous_jacobians(params, drag)
    B_w = B_c @ rotor_jacobian(params)
    B_wdot = np.outer(B_c[:, 3], params.I_M * np.array([-1.0, 1.0, -1.0, 1.0]))
    return A_c, B_w, B_wdot


def discretise_lagged(A_c, B_w, B_wdot, motor_tau: float, dt: float, substeps: int = 1,
                      integrator: str = "rk4"):  # fmt: skip
    """The env's step with a motor lag of ``motor_tau`` [s] > 0, linearised at hover: ``(A, B)``
    of ``[x; dw]' = A [x; dw] + B dw_cmd``, (16, 16) and (16, 4): the 12 rigid-body states x, the
    rotor speeds dw, the rotor command dw_cmd held over dt (both relative to hover [rad/s]).

    As the env's step (:func:`quadenv.sim.dynamics.advance_work`): in each physics step of ``h = dt /
    substeps`` the rotors follow the exact lag ``w(t) = w_cmd + (w_0 - w_cmd) e_t``, ``w_dot(t) =
    (w_cmd - w(t)) / motor_tau``, ``e_t = exp(-t / motor_tau)`` at each stage's own time
    (:func:`quadenv.sim.rotors.lag_factors`: 0, h/2, h for RK4, 0 for Euler), and the rigid body takes
    the integrator's stages ``k = A_c x + B_w dw(t) + B_wdot dw_dot(t)`` (:func:`lagged_jacobians`).
    Each stage is linear in ``(x, dw_0, dw_cmd)`` at hover, so composing the stages gives the
    step's exact Jacobian; the rotors end the step at ``e_h dw_0 + (1 - e_h) dw_cmd``."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    h = dt / substeps
    _, e_half, e_end, inv_tau = _python(lag_factors)(motor_tau, h)

    def stage(X, e):  # the derivative k = A_c x + B_w w(t) + B_wdot w_dot(t) on z = (x, dw_0, dw_cmd)
        rotors = np.hstack([np.zeros((12, 12)), e * B_w - e * inv_tau * B_wdot,
                            (1.0 - e) * B_w + e * inv_tau * B_wdot])  # fmt: skip
        return A_c @ X + rotors

    X = np.hstack([np.eye(12), np.zeros((12, 8))])
    if integrator == "rk4":
        k1 = stage(X, 1.0)
        k2 = stage(X + 0.5 * h * k1, e_half)
        k3 = stage(X + 0.5 * h * k2, e_half)
        k4 = stage(X + h * k3, e_end)
        X_next = X + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    else:
        X_next = X + h * stage(X, 1.0)
    A_h = np.zeros((16, 16))
    A_h[:12] = X_next[:, :16]
    A_h[12:, 12:] = e_end * np.eye(4)
    B_h = np.zeros((16, 4))
    B_h[:12] = X_next[:, 16:]
    B_h[12:] = (1.0 - e_end) * np.eye(4)
    A, B = np.eye(16), np.zeros((16, 4))
    for _ in range(substeps):
        A, B = A_h @ A, A_h @ B + B_h
    return A, B


def hover_model(params: QuadParams | None = None, dt: float = 0.01, substeps: int = 1,
                integrator: str = "rk4", drag: bool = True,
                motor_tau: float | None = None) -> LinearModel:  # fmt: skip
    """The env's control step linearised at hover (:class:`LinearModel`). ``motor_tau`` [s]: the
    motor lag the model assumes (default ``params.motor_tau``); where it is positive the rotor
    speeds are four more states (:func:`discretise_lagged`) and the input, the commanded wrench,
    reaches their command through the mixer linearised at hover (``rotor_jacobian^-1``, exact:
    Eq. 24 inverts Eqs. 7-8). ``ValueError`` naming ``motor_tau`` unless it is a finite number
    >= 0."""
    params = params or QuadParams()
    tau = params.motor_tau if motor_tau is None else motor_tau
    real = isinstance(tau, (int, float, np.integer, np.floating)) and not isinstance(tau, bool)
    if not (real and math.isfinite(tau) and tau >= 0.0):
        raise ValueError(f"motor_tau must be a non-negative number of seconds, got {motor_tau!r}")
    tau = float(tau)
    scale = input_scale(params)
    hover = np.array([params.m * params.g, 0.0, 0.0, 0.0])
    if tau == 0.0:
        A_c, B_c = continuous_jacobians(params, drag)
        A, B = discretise(A_c, B_c * scale, dt, substeps, integrator)
    else:
        A, B_cmd = discretise_lagged(*lagged_jacobians(params, drag), tau, dt, substeps, integrator)
        B = B_cmd @ (np.linalg.inv(rotor_jacobian(params)) * scale)
    return LinearModel(A=A, B=B, input_scale=scale, hover_wrench=hover, dt=float(dt), motor_tau=tau,
                       hover_omega=params.hover_omega)  # fmt: skip


@dataclass(frozen=True)
class LQRWeights:
    """Diagonal weights of the LQR cost ``sum_k x_k^T Q x_k + u_k^T R u_k`` per control step.

    Q per state group, in SI units: ``position`` [1/m^2], ``angle`` (roll and pitch) and ``yaw``
    [1/rad^2], ``velocity`` [s^2/m^2], ``rate`` [s^2/rad^2] and, where the model has a motor lag,
    ``rotor`` on the rotor speeds [s^2/rad^2]; R per input in action units: ``thrust`` and
    ``torque``."""

    position: float = 30.0
    angle: float = 0.01
    yaw: float = 1.0
    velocity: float = 1.0
    rate: float = 0.1
    thrust: float = 0.1
    torque: float = 10.0
    rotor: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low_open = f.name in ("thrust", "torque")
            real = isinstance(value, (int, float, np.integer, np.floating))
            ok = real and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value < 0.0 or (low_open and value == 0.0):
                bound = "positive" if low_open else "non-negative"
                raise ValueError(f"LQRWeights.{f.name} must be a {bound} number, got {value!r}")
            object.__setattr__(self, f.name, float(value))

    @property
    def Q(self) -> np.ndarray:
        """Q of the 12 rigid-body states (12, 12)."""
        q = np.repeat([self.position, self.angle, self.velocity, self.rate], 3)
        q[5] = self.yaw
        return np.diag(q)

    def state_cost(self, num_states: int = 12) -> np.ndarray:
        """Q of a model's states: the 12 of :attr:`Q`, or 16 with the rotor speeds (a lag)."""
        if num_states == 12:
            return self.Q
        if num_states != 16:
            raise ValueError(f"num_states must be 12 or 16 (a hover model's), got {num_states!r}")
        return np.diag(np.concatenate([np.diag(self.Q), np.full(4, self.rotor)]))

    @property
    def R(self) -> np.ndarray:
        return np.diag([self.thrust, self.torque, self.torque, self.torque])


CHECKPOINT_POSITION_ERROR = 1.0  # [m]: the default saturation of the position error on Checkpoint
# [1/s]: the integral action's gain where the observation has the goal error's integral
# (error_integral): the position error is taken as p - k_I integral(goal - position) dt, which
# moves the goal against a steady force until the position holds it (docs/baselines.md)
DEFAULT_INTEGRAL_GAIN = 0.5
DEFAULT_WEIGHTS = LQRWeights()
"""The shipped weights of Table 1's vehicle (docs/baselines.md: a sweep on training seeds 0-99)."""

CRAZYFLIE21_WEIGHTS = LQRWeights(position=14.0, velocity=0.6, rate=0.126, thrust=0.015, rotor=1e-7)
"""The shipped weights of the Crazyflie preset (``QuadParams.preset("crazyflie21")``), for the
model with its 72 ms motor lag (docs/baselines.md: a sweep on training seeds 0-99 of the hover suite
on that vehicle, ``benchmarks/lqr_crazyflie21.py``)."""

VEHICLE_WEIGHTS = {"luukkonen2011": DEFAULT_WEIGHTS, "crazyflie21": CRAZYFLIE21_WEIGHTS}
"""The shipped weights of each vehicle preset (:data:`quadenv.sim.params.PRESETS`)."""


def vehicle_weights(params: QuadParams | None = None) -> LQRWeights:
    """The shipped weights of the vehicle ``params``: its preset's, else Table 1's
    (:data:`DEFAULT_WEIGHTS`), as :func:`~quadenv.baselines.controllers.integrated_pd_gains`."""
    from quadenv.baselines.controllers import preset_name

    return VEHICLE_WEIGHTS.get(preset_name(params), DEFAULT_WEIGHTS)


def lqr_gain(model: LinearModel, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """``(K, P)``: the discrete LQR gain (u = -K x) and the Riccati solution of ``model``."""
    linalg = _scipy_linalg()
    A, B = model.A, model.B
    P = linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


def saturate(wrench, params: QuadParams) -> np.ndarray:
    """The wrench the rotor-speed box realises for ``wrench`` (..., 4): the env's mixer and its
    saturation policy (roll and pitch first, then yaw, then thrust), then Eqs. 7-8."""
    from quadenv.sim.rotors import mix, rotor_wrench

    wrench = np.asarray(wrench, dtype=np.float64)
    flat = wrench.reshape(-1, 4)
    return rotor_wrench(mix(flat, params), params).reshape(wrench.shape)


def design_settings(env, substeps=None, integrator=None, drag=None) -> dict:
    """The env's integration settings for the design model: given ones, else the env's
    ``spec.kwargs`` (what ``gymnasium.make`` was given), else the envs' defaults."""
    kwargs = {}
    for candidate in (env, getattr(env, "unwrapped", None)):
        spec = getattr(candidate, "spec", None)
        if spec is not None and getattr(spec, "kwargs", None):
            kwargs = dict(spec.kwargs)
            break
    given = {"substeps": substeps, "integrator": integrator, "drag": drag}
    defaults = {"substeps": 1, "integrator": "rk4", "drag": True}
    return {k: (v if v is not None else kwargs.get(k, defaults[k])) for k, v in given.items()}


def commanded_rotor_speeds(action, action_mode: str, params: QuadParams, rate_loop, nu) -> np.ndarray:
    """The rotor command (N, 4) [rad/s] that the env derives from ``action`` (N, 4): the action
    clipped to [-1, 1] as the env clips it, its mode's mapping on the nominal ``params``
    (:mod:`quadenv.sim.actions`), then the mixer (:func:`quadenv.sim.rotors.mix`); in ``thrust_rates``
    mode the rate loop (:class:`quadenv.sim.actions.RateLoop`) at the body rates ``nu`` (N, 3), which
    the env evaluates at each physics step (one per control step at ``substeps = 1``)."""
    from quadenv.sim.actions import thrust_range, torque_max
    from quadenv.sim.rotors import mix

    a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1, 4), -1.0, 1.0)
    if action_mode == "rotor_speeds":
        return params.omega_min + 0.5 * (a + 1.0) * (params.omega_max - params.omega_min)
    t_min, t_max = thrust_range(params)
    wrench = np.empty_like(a)
    wrench[:, 0] = t_min + 0.5 * (a[:, 0] + 1.0) * (t_max - t_min)
    if action_mode == "thrust_torque":
        wrench[:, 1:] = a[:, 1:] * torque_max(params)
    else:  # the inner loop of quadenv.sim.actions.RateLoop
        nu = np.asarray(nu, dtype=np.float64).reshape(-1, 3)
        inertia = params.inertia
        set_point = a[:, 1:] * np.asarray(rate_loop.rate_max)
        wrench[:, 1:] = inertia * np.asarray(rate_loop.gain) * (set_point - nu)
        wrench[:, 1:] += np.cross(nu, inertia * nu)
    return mix(wrench, params)


class LinearPolicy(ScriptedPolicy):
    """What the LQR and the MPC share: the design model, the error state from the observation,
    the rotor-speed estimate where the vehicle has a motor lag, the feed-forward on Track,
    saturation.

    With a motor lag (the nominal vehicle's ``params.motor_tau``, which a flight controller knows
    as it knows the rest of the nominal vehicle; ``motor_tau`` [s] overrides it, 0 designs without
    one) the model's last four states are the rotor speeds, which no observation gives
    (``last_action`` is the last command, not the speeds it has spun the rotors to). The lag is
    a known filter of the commands, and the policy sent them: it keeps, per env, the rotor speeds
    that its own commands give (:func:`commanded_rotor_speeds` of each action it returns, through
    the lag of :func:`quadenv.sim.rotors.rotor_lag` over each physics step of the control step),
    starting at the hover speed at which the envs start every episode. The estimate is the env's
    rotor speeds (to rounding) while the policy alone commands the vehicle, the simulated lag is
    the nominal one and, in ``thrust_rates`` mode, ``substeps = 1``; pass ``episode_start`` so
    that it restarts with each episode (``rotor_estimate`` holds it, (N, 4) [rad/s]).

    Integral action, where the env was made with ``error_integral`` (the observation's entry
    ``error_integral``, the integral I of the goal minus the position): the position error in the
    error state is ``p - integral_gain I`` (default :data:`DEFAULT_INTEGRAL_GAIN` where the entry
    is observed, else 0: none), so that a steady force the model does not know (a wind, a mass
    off the nominal) is cancelled with no offset; the env clips I, which bounds the windup."""

    def __init__(self, env=None, *, weights: LQRWeights | None = None,
                 max_position_error: float | None = None, substeps: int | None = None,
                 integrator: str | None = None, drag: bool | None = None,
                 motor_tau: float | None = None, integral_gain: float | None = None,
                 **spec) -> None:  # fmt: skip
        super().__init__(env, **spec)
        observed = "error_integral" in self.observation_layout
        if integral_gain is None:
            integral_gain = DEFAULT_INTEGRAL_GAIN if observed else 0.0
        if isinstance(integral_gain, bool) or not (
            isinstance(integral_gain, (int, float)) and 0.0 <= integral_gain < math.inf
        ):
            raise ValueError(f"integral_gain must be a number >= 0 [1/s], got {integral_gain!r}")
        if integral_gain > 0.0 and not observed:
            raise ValueError(
                "integral_gain needs the goal error's integral in the observation: make the env"
                " with error_integral (its bound, m s)"
            )
        self.integral_gain = float(integral_gain)
        weights = vehicle_weights(self.params) if weights is None else weights
        if not isinstance(weights, LQRWeights):
            raise ValueError(f"weights must be an LQRWeights, got {weights!r}")
        if max_position_error is not None and not (
            isinstance(max_position_error, (int, float)) and max_position_error > 0
        ):
            raise ValueError(f"max_position_error must be a positive number, got {max_position_error!r}")
        self.weights = weights
        if max_position_error is None and self.evaluation.goal_switch is not None:  # a course
            max_position_error = CHECKPOINT_POSITION_ERROR
        self.max_position_error = None if max_position_error is None else float(max_position_error)
        self.design = design_settings(env, substeps, integrator, drag)
        self.model = hover_model(self.params, self.dt, **self.design, motor_tau=motor_tau)
        self.Q, self.R = weights.state_cost(self.model.num_states), weights.R
        self.K, self.P = lqr_gain(self.model, self.Q, self.R)
        self.track = self.evaluation.moving_goal
        # the lag over one physics step (quadenv.sim.rotors.lag_factors): e_h and 1 / motor_tau
        h = self.dt / self.design["substeps"]
        self._lag = _python(lag_factors)(self.model.motor_tau, h)[2:]
        self.rotor_estimate = np.zeros((0, 4))

    def _allocate(self, n: int) -> None:
        self.rotor_estimate = np.full((n, 4), self.model.hover_omega)

    def _restart(self, mask: np.ndarray) -> None:
        self.rotor_estimate[mask] = self.model.hover_omega

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        action, state = super().predict(observation, state, episode_start, deterministic)
        if self.model.lagged:  # the rotor speeds at the next call: the lag of this command
            obs = np.asarray(observation, dtype=np.float64).reshape(-1, self.obs_dim)
            nu = obs[:, self.observation_layout["rates"]]
            command = commanded_rotor_speeds(action, self.action_mode, self.params, self.rate_loop, nu)
            w, command = tuple(self.rotor_estimate.T), tuple(command.T)
            for _ in range(self.design["substeps"]):  # the command held over the control step
                w = _python(rotor_lag)(w, command, *self._lag)[0]
            self.rotor_estimate = np.stack(w, axis=-1)
        return action, state

    def error_state(self, est: Estimate) -> tuple[np.ndarray, np.ndarray]:
        """``(x, wrench_ff)``: the error state (N, 12, or 16 with a motor lag) and the
        feed-forward wrench (N, 4).

        Hover and Checkpoint: relative to the goal at rest (the position error saturated to
        ``max_position_error`` where set), the hover wrench. Track: relative to the reference's
        present point, velocity and the attitude and thrust that fly its acceleration (Eqs. 26-27;
        the reference's body rates and torques are taken as zero, which the observation does not
        give). With a motor lag, then the estimated rotor speeds (``rotor_estimate``) relative
        to those of the feed-forward wrench (the hover speed but on Track)."""
        n = est.position.shape[0]
        position = est.position
        if self.integral_gain > 0.0:
            position = position - self.integral_gain * est.error_integral
        if self.max_position_error is not None:
            norm = np.linalg.norm(position, axis=1, keepdims=True)
            position = position * np.minimum(1.0, self.max_position_error / np.maximum(norm, 1e-12))
        eta = est.eta.copy()
        velocity = est.velocity
        ff = np.broadcast_to(self.model.hover_wrench, (n, 4)).copy()
        if self.track:
            v_ref = est.reference_velocity
            d = drag_compensated(est.reference_acceleration, v_ref, self.params)  # Eq. 27
            phi, theta, thrust = attitude_and_thrust(d, 0.0, self.params)  # Eq. 26
            eta[:, 0] -= phi
            eta[:, 1] -= theta
            velocity = velocity - v_ref
            ff[:, 0] = thrust
        eta[:, 2] = np.remainder(eta[:, 2] + np.pi, 2.0 * np.pi) - np.pi
        parts = [position, eta, velocity, est.rates]
        if self.model.lagged:
            if self.rotor_estimate.shape[0] != n:  # error_state called before any predict
                self._allocate(n)
            reference = self.model.hover_omega
            if self.track:
                from quadenv.sim.rotors import mixer_inverse

                reference = np.sqrt(np.maximum(mixer_inverse(ff, self.params), 0.0))
            parts.append(self.rotor_estimate - reference)
        return np.concatenate(parts, axis=1), ff


class LQRPolicy(LinearPolicy):
    """LQR on the env's control step linearised at hover (module docstring).

    ``wrench = wrench_ff - K x`` (``K`` of :func:`lqr_gain` for ``weights``, by default the
    vehicle's: :func:`vehicle_weights`), saturated to the rotor-speed box by the env's mixer.
    ``x`` is the error state of :meth:`error_state`: on Hover relative to the target, on
    Checkpoint to the current checkpoint with the position error saturated at
    ``max_position_error`` [m] (default :data:`CHECKPOINT_POSITION_ERROR`; elsewhere none), on
    Track relative to the reference with its feed-forward; with a motor lag, the rotor speeds
    too. ``substeps``, ``integrator`` and ``drag`` of the design model default to the env's (its
    ``spec.kwargs``), ``motor_tau`` to the nominal vehicle's (``params.motor_tau``). Memoryless
    without a motor lag; with one it keeps its estimate of the rotor speeds (:class:`LinearPolicy`)."""

    def _wrench(self, est: Estimate) -> np.ndarray:
        x, ff = self.error_state(est)
        u = -x @ self.K.T
        return saturate(ff + u * self.model.input_scale, self.params)
