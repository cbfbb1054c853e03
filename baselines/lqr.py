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

    ``A`` (12, 12), ``B`` (12, 4); ``input_scale`` (4,): the wrench [N, N m] of a unit of each input;
    ``hover_wrench`` (4,): the wrench at the equilibrium [N, N m]."""

    A: np.ndarray
    B: np.ndarray
    input_scale: np.ndarray
    hover_wrench: np.ndarray
    dt: float

    @property
    def num_states(self) -> int:
        return self.A.shape[0]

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


def hover_model(params: QuadParams | None = None, dt: float = 0.01, substeps: int = 1,
                integrator: str = "rk4", drag: bool = True) -> LinearModel:  # fmt: skip
    """The env's control step linearised at hover (:class:`LinearModel`)."""
    params = params or QuadParams()
    A_c, B_c = continuous_jacobians(params, drag)
    scale = input_scale(params)
    A, B = discretise(A_c, B_c * scale, dt, substeps, integrator)
    hover = np.array([params.m * params.g, 0.0, 0.0, 0.0])
    return LinearModel(A=A, B=B, input_scale=scale, hover_wrench=hover, dt=float(dt))


@dataclass(frozen=True)
class LQRWeights:
    """Diagonal weights of the LQR cost ``sum_k x_k^T Q x_k + u_k^T R u_k`` per control step.

    Q per state group, in SI units: ``position`` [1/m^2], ``angle`` (roll and pitch) and ``yaw``
    [1/rad^2], ``velocity`` [s^2/m^2], ``rate`` [s^2/rad^2]; R per input in action units:
    ``thrust`` and ``torque``."""

    position: float = 30.0
    angle: float = 0.01
    yaw: float = 1.0
    velocity: float = 1.0
    rate: float = 0.1
    thrust: float = 0.1
    torque: float = 10.0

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
        q = np.repeat([self.position, self.angle, self.velocity, self.rate], 3)
        q[5] = self.yaw
        return np.diag(q)

    @property
    def R(self) -> np.ndarray:
        return np.diag([self.thrust, self.torque, self.torque, self.torque])


CHECKPOINT_POSITION_ERROR = 1.0  # [m]: the default saturation of the position error on Checkpoint
DEFAULT_WEIGHTS = LQRWeights()
"""The shipped weights (docs/baselines.md: a sweep on training seeds 0-99)."""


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


class LinearPolicy(ScriptedPolicy):
    """What the LQR and the MPC share: the design model, the error state from the observation,
    the feed-forward on Track, saturation."""

    def __init__(self, env=None, *, weights: LQRWeights = DEFAULT_WEIGHTS,
                 max_position_error: float | None = None, substeps: int | None = None,
                 integrator: str | None = None, drag: bool | None = None, **spec) -> None:  # fmt: skip
        super().__init__(env, **spec)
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
        self.model = hover_model(self.params, self.dt, **self.design)
        self.K, self.P = lqr_gain(self.model, weights.Q, weights.R)
        self.track = self.evaluation.moving_goal

    def error_state(self, est: Estimate) -> tuple[np.ndarray, np.ndarray]:
        """``(x, wrench_ff)``: the error state (N, 12) and the feed-forward wrench (N, 4).

        Hover and Checkpoint: relative to the goal at rest (the position error saturated to
        ``max_position_error`` where set), the hover wrench. Track: relative to the reference's
        present point, velocity and the attitude and thrust that fly its acceleration (Eqs. 26-27;
        the reference's body rates and torques are taken as zero, which the observation does not
        give)."""
        n = est.position.shape[0]
        position = est.position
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
        return np.concatenate([position, eta, velocity, est.rates], axis=1), ff


class LQRPolicy(LinearPolicy):
    """LQR on the env's control step linearised at hover (module docstring).

    ``wrench = wrench_ff - K x`` (``K`` of :func:`lqr_gain` for ``weights``), saturated to the
    rotor-speed box by the env's mixer. ``x`` is the error state of :meth:`error_state`: on Hover
    relative to the target, on Checkpoint to the current checkpoint with the position error
    saturated at ``max_position_error`` [m] (default :data:`CHECKPOINT_POSITION_ERROR`; elsewhere
    none), on Track relative to the reference with its feed-forward. ``substeps``, ``integrator``
    and ``drag`` of the design model default to the env's (its ``spec.kwargs``). Memoryless."""

    def _wrench(self, est: Estimate) -> np.ndarray:
        x, ff = self.error_state(est)
        u = -x @ self.K.T
        return saturate(ff + u * self.model.input_scale, self.params)
