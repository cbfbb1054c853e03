"""Rotor forces and torques (Eqs. 6-8) and the mixer (Eq. 24) with its saturation policy.

This is the only module that knows how rotor speeds become a thrust and body torques. Controllers
produce a *wrench* ``[T, tau_phi, tau_theta, tau_psi]`` (``conventions.WRENCH_NAMES``) and call
:func:`mix`.

Yaw sign (erratum E2): ``tau_psi = b (-w1^2 + w2^2 - w3^2 + w4^2)``, not the plain sum of Eq. 8.
This is the sign that Eq. 24 inverts; see :mod:`quadenv.sim.conventions`.

Saturation policy ``"attitude_first"``
    A wrench whose exact inverse (Eq. 24) needs rotor speeds outside ``[omega_min, omega_max]``
    is changed as little as possible, in this order of priority, following the paper's conclusion
    ("the best feasible torques"):

    1. roll and pitch torque: if they need more spread between opposite rotors than the speed
       range allows, both are scaled by the *same* factor, so the direction of the tilt command
       (their ratio) is kept;
    2. yaw torque: clipped to what is left once roll and pitch are served;
    3. thrust: clipped into the interval that serves the torques above.

    Whenever the exact inverse is feasible it is used unchanged, so ``mix(rotor_wrench(w)) == w``
    for every ``w`` inside the limits.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv._jit import njit
from quadenv.sim import params as _params
from quadenv.sim.params import I_M, MODEL_SIZE, OMEGA_MAX, OMEGA_MIN, B, K, L, QuadParams

SATURATION_POLICY = "attitude_first"


# The parameters of one env as a tuple in MODEL_FIELDS order: the per-env functions take their
# parameters as a tuple, since passing values rather than an array keeps reference counting out of
# the compiled hot loop. These two are the only places that spell the 15 entries out (written out:
# a loop over a tuple's index would stop the vectoriser); quadenv.sim.dynamics re-exports them.
@njit(inline="always")
def model_strided(a, p, n):
    """The parameters held in a 1-D array at ``a[p], a[p + n], ..., a[p + 14 n]``."""
    return (
        a[p], a[p + n], a[p + 2 * n], a[p + 3 * n], a[p + 4 * n], a[p + 5 * n], a[p + 6 * n],
        a[p + 7 * n], a[p + 8 * n], a[p + 9 * n], a[p + 10 * n], a[p + 11 * n], a[p + 12 * n],
        a[p + 13 * n], a[p + 14 * n],
    )  # fmt: skip


@njit(inline="always")
def model_tuple(a, p):
    """The parameters held contiguously in a 1-D array, ``a[p : p + MODEL_SIZE]``."""
    return model_strided(a, p, 1)


@njit(inline="always")
def model_row(model, row, p):
    """The parameters held in row ``row`` of a 2-D array, ``model[row, p : p + MODEL_SIZE]``."""
    return (
        model[row, p], model[row, p + 1], model[row, p + 2], model[row, p + 3], model[row, p + 4],
        model[row, p + 5], model[row, p + 6], model[row, p + 7], model[row, p + 8],
        model[row, p + 9], model[row, p + 10], model[row, p + 11], model[row, p + 12],
        model[row, p + 13], model[row, p + 14],
    )  # fmt: skip


@njit(inline="always")
def load_params(model, row):
    """Row ``row`` of packed parameters (rows, MODEL_SIZE) as a tuple, in ``MODEL_FIELDS`` order."""
    return model_row(model, row, 0)


# The actuator limits of quadenv.sim.params (their one home), compiled for the per-env code.
squared_speed_span = njit(inline="always")(_params.squared_speed_span)
thrust_range = njit(inline="always")(_params.thrust_range)
_torque_spans_of = njit(inline="always")(_params.torque_spans_of)


@njit(inline="always")
def torque_spans(nominal):
    """Largest (|tau_phi|, |tau_theta|, |tau_psi|) [N m] of the parameters ``nominal``
    (:func:`quadenv.sim.params.torque_spans`, compiled)."""
    return _torque_spans_of(nominal, squared_speed_span(nominal))


@njit(inline="always")
def thrust_from_unit(a0, nominal):
    """Collective thrust [N] of a normalised action entry a0 in [-1, 1] (quadenv.sim.actions)."""
    t_min, t_max = thrust_range(nominal)
    return t_min + 0.5 * (a0 + 1.0) * (t_max - t_min)


@njit(inline="always")
def torques_from_unit(a1, a2, a3, nominal):
    """Body torques [N m] of normalised action entries in [-1, 1] (``"thrust_torque"``).

    ``a_i * tau_max_i`` with tau_max of :func:`torque_spans`, multiplied left to right as the env
    kernel has always done (``a l k span``, not ``a (l k span)``), which rounds differently.
    """
    k, l, b = nominal[K], nominal[L], nominal[B]
    span = squared_speed_span(nominal)
    return a1 * l * k * span, a2 * l * k * span, a3 * 2.0 * b * span


@njit(inline="always")
def wrench_from_omega(w, vehicle):
    """Thrust and body torques of one env's rotor speeds w (4-tuple) [rad/s]: Eqs. 7, 8 with E2.

    vehicle: the env's parameters as a tuple in ``MODEL_FIELDS`` order (:func:`load_params`).
    Returns ``(T, tau_phi, tau_theta, tau_psi)``.
    """
    u = (w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3])
    return wrench_from_squares(u, u, vehicle)


@njit(inline="always")
def wrench_from_squares(lift, u, vehicle):
    """Eqs. 7, 8 with E2 from the rotors' squared speeds u (4-tuple) and the squared speeds that
    lift (4-tuple: u, or u times each rotor's ground-effect factor, :func:`ground_factors`): the
    thrusts ``k lift_i`` give the thrust and the roll and pitch torques, the drag torques
    ``b u_i`` the yaw torque. The one home of Eqs. 7 and 8."""
    k, l, b = vehicle[K], vehicle[L], vehicle[B]
    u1, u2, u3, u4 = lift
    thrust = k * (u1 + u2 + u3 + u4)  # Eq. 7
    tau_phi = l * k * (u4 - u2)  # Eq. 8
    tau_theta = l * k * (u3 - u1)
    tau_psi = b * (-u[0] + u[1] - u[2] + u[3])  # Eq. 8 with erratum E2
    return thrust, tau_phi, tau_theta, tau_psi


@njit(inline="always")
def ground_factors(z, r20, r21, arm, floor, radius):
    """Cheeseman and Bennett's ground effect, ``T_IGE / T_OGE = 1 / (1 - (R / 4h)^2)``, of each
    rotor at its height h above the floor (4-tuple): the vehicle's height z plus the vertical part
    of its arm, where Eq. 8's torques place the rotors (rotor 1 on body +x, 3 on -x, 4 on +y, 2
    on -y: ``l k (w4^2 - w2^2)`` is the roll torque of thrusts at +-l on y); r20, r21: R_IB's
    third row's x and y entries. Below h = R / 2, the lowest height the law was derived for
    (docs/model.md), each factor holds its value there, 4/3."""
    lowest = 0.5 * radius
    q = 0.0625 * radius * radius  # (R / 4)^2
    x, y = arm * r20, arm * r21
    h1 = max(z + x - floor, lowest)
    h2 = max(z - y - floor, lowest)
    h3 = max(z - x - floor, lowest)
    h4 = max(z + y - floor, lowest)
    return (
        1.0 / (1.0 - q / (h1 * h1)),
        1.0 / (1.0 - q / (h2 * h2)),
        1.0 / (1.0 - q / (h3 * h3)),
        1.0 / (1.0 - q / (h4 * h4)),
    )


@njit(inline="always")
def mixer_coefficients(thrust, tau_phi, tau_theta, tau_psi, vehicle):
    """Eq. 24's collective, pitch, roll and yaw parts (c, a, r, y) of a wrench, in squared speeds:
    ``c = T / 4k``, ``a = tau_theta / 2kl``, ``r = tau_phi / 2kl``, ``y = tau_psi / 4b``."""
    k, l, b = vehicle[K], vehicle[L], vehicle[B]
    c = thrust / (4.0 * k)
    a = tau_theta / (2.0 * k * l)
    r = tau_phi / (2.0 * k * l)
    y = tau_psi / (4.0 * b)
    return c, a, r, y


@njit(inline="always")
def squared_speeds(c, a, r, y):
    """Eq. 24: the squared rotor speeds ``(u1, u2, u3, u4)`` of the parts (c, a, r, y)."""
    return c - a - y, c - r + y, c + a - y, c + r + y


@njit(inline="always")
def mix_one(thrust, tau_phi, tau_theta, tau_psi, vehicle):
    """Rotor speeds (4-tuple) for one wrench, and whether saturation acted.

    Eq. 24 writes each squared speed as collective +- tilt +- yaw:
    ``u1 = c - a - y, u3 = c + a - y, u2 = c - r + y, u4 = c + r + y`` with ``c = T / 4k``,
    ``a = tau_theta / 2kl``, ``r = tau_phi / 2kl``, ``y = tau_psi / 4b``. The policy of the module
    docstring acts on (a, r), then y, then c.

    Every case is computed and the right one selected (conditional expressions, no branches), so
    that a loop over a batch compiles to vector instructions.
    """
    u_min = vehicle[OMEGA_MIN] * vehicle[OMEGA_MIN]
    u_max = vehicle[OMEGA_MAX] * vehicle[OMEGA_MAX]
    span = u_max - u_min
    c, a, r, y = mixer_coefficients(thrust, tau_phi, tau_theta, tau_psi, vehicle)
    # 1. roll and pitch: each opposite pair needs a spread of 2|a| (resp. 2|r|) within the span.
    tilt = max(abs(a), abs(r))
    tilted = 2.0 * tilt > span
    # where tau / (2 k l) overflowed (|tau| > ~1e302 N m) the torques themselves are scaled, as
    # inf * 0 would give NaN speeds
    overflow = math.isinf(tilt)
    tau_max = max(abs(tau_theta), abs(tau_phi))
    scale = 0.5 * span / tilt
    a = (0.5 * span * (tau_theta / tau_max) if overflow else a * scale) if tilted else a
    r = (0.5 * span * (tau_phi / tau_max) if overflow else r * scale) if tilted else r
    # 2. yaw: pair (1, 3) sits at c - y with half spread |a|, pair (2, 4) at c + y with |r|;
    #    a common c exists iff |y| <= (span - |a| - |r|) / 2.
    y_max = 0.5 * (span - abs(a) - abs(r))
    yaw_high, yaw_low = y > y_max, y < -y_max
    y = y_max if yaw_high else (-y_max if yaw_low else y)
    # 3. thrust: the collective level that keeps all four inside [u_min, u_max].
    c_lo = max(u_min + abs(a) + y, u_min + abs(r) - y)
    c_hi = min(u_max - abs(a) + y, u_max - abs(r) - y)
    low, high = c < c_lo, c > c_hi
    c = c_lo if low else (c_hi if high else c)
    saturated = tilted or yaw_high or yaw_low or low or high
    # Eq. 24; the clip only removes rounding at the limits.
    u1, u2, u3, u4 = squared_speeds(c, a, r, y)
    w = (
        math.sqrt(min(max(u1, u_min), u_max)),
        math.sqrt(min(max(u2, u_min), u_max)),
        math.sqrt(min(max(u3, u_min), u_max)),
        math.sqrt(min(max(u4, u_min), u_max)),
    )
    return w, saturated


@njit(inline="always")
def lag_factors(tau, h):
    """The decay of a motor lag of time constant tau over a physics step h:
    ``(e_0, e_h/2, e_h, 1 / tau)``.

    ``e_t = exp(-t / tau)`` at the times an RK4 step evaluates the rotors (0, h/2, h). With
    tau = 0 all four are 0, which :func:`rotor_lag` reads as "the rotors follow the command at
    once" (the paper's model). Computed once per env and step, so that :func:`rotor_lag` itself is
    branch-free arithmetic that the compiler vectorises over a batch.
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return 1.0, math.exp(-0.5 * h / tau), math.exp(-h / tau), 1.0 / tau


@njit(inline="always")
def rotor_lag(w0, w_cmd, e, inv_tau):
    """Rotor speeds and accelerations (two 4-tuples) a time t into a held command w_cmd.

    The first-order motor lag ``dw/dt = (w_cmd - w) / motor_tau`` solved exactly from the speeds
    w0 at t = 0: ``w(t) = w_cmd + (w0 - w_cmd) e`` with ``e = exp(-t / motor_tau)`` and
    ``inv_tau = 1 / motor_tau`` from :func:`lag_factors` (both 0 without a lag: ``w = w_cmd``).
    """
    w = (
        w_cmd[0] + (w0[0] - w_cmd[0]) * e,
        w_cmd[1] + (w0[1] - w_cmd[1]) * e,
        w_cmd[2] + (w0[2] - w_cmd[2]) * e,
        w_cmd[3] + (w0[3] - w_cmd[3]) * e,
    )
    w_dot = (
        (w_cmd[0] - w[0]) * inv_tau,
        (w_cmd[1] - w[1]) * inv_tau,
        (w_cmd[2] - w[2]) * inv_tau,
        (w_cmd[3] - w[3]) * inv_tau,
    )
    return w, w_dot


@njit(inline="always")
def rotor_inertia_yaw_torque(w_dot, vehicle):
    """Yaw reaction of accelerating rotors, the ``I_M w_dot_i`` term of Eq. 6, with E2's spins."""
    return vehicle[I_M] * (-w_dot[0] + w_dot[1] - w_dot[2] + w_dot[3])


def _wrench_batch_py(omega, model, out):
    for i in range(omega.shape[0]):
        w = (omega[i, 0], omega[i, 1], omega[i, 2], omega[i, 3])
        vehicle = load_params(model, i if model.shape[0] > 1 else 0)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = wrench_from_omega(w, vehicle)


def _mix_batch_py(wrench, model, out, saturated):
    for i in range(wrench.shape[0]):
        vehicle = load_params(model, i if model.shape[0] > 1 else 0)
        w, saturated[i] = mix_one(wrench[i, 0], wrench[i, 1], wrench[i, 2], wrench[i, 3], vehicle)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w


def _mixer_inverse_batch_py(wrench, model, out):
    for i in range(wrench.shape[0]):
        vehicle = load_params(model, i if model.shape[0] > 1 else 0)
        c, a, r, y = mixer_coefficients(wrench[i, 0], wrench[i, 1], wrench[i, 2], wrench[i, 3], vehicle)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = squared_speeds(c, a, r, y)


_wrench_batch = njit(_wrench_batch_py)
_mixer_inverse_batch = njit(_mixer_inverse_batch_py)
_mix_batch = njit(_mix_batch_py)


# Public, batched API ----------------------------------------------------------------------------
def as_model(params, batch: int | None = None) -> np.ndarray:
    """Packed parameter rows, shape (1, MODEL_SIZE) for one QuadParams or (N, MODEL_SIZE) given."""
    if params is None:
        params = QuadParams()
    if isinstance(params, QuadParams):
        return params.as_array()[None, :]
    try:
        model = np.asarray(params, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"params must be a QuadParams or an array of shape (N, {MODEL_SIZE}), got {params!r}"
        ) from error
    if model.ndim == 1:
        model = model[None, :]
    if model.ndim != 2 or model.shape[1] != MODEL_SIZE:
        raise ValueError(
            f"params must be a QuadParams or an array of shape (N, {MODEL_SIZE}),"
            f" got shape {model.shape}"
        )
    if batch is not None and model.shape[0] not in (1, batch):
        raise ValueError(f"params has {model.shape[0]} rows for a batch of {batch}")
    if not np.all(np.isfinite(model)):
        raise ValueError("params contains NaN or inf")
    return np.ascontiguousarray(model)


def as_batch(name: str, value, width: int) -> tuple[np.ndarray, bool]:
    """``value`` as a contiguous float64 (N, width) array, and whether it came without a batch axis.

    Raises ``ValueError`` naming ``name`` for a wrong shape or a non-finite entry.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from error
    single = array.ndim == 1
    if single:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name} must have shape ({width},) or (N, {width}), got {np.shape(value)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf: {value!r}")
    return np.ascontiguousarray(array), single


def check_omega(omega: np.ndarray) -> None:
    if np.any(omega < 0.0):
        raise ValueError(f"omega (rotor speeds) must be non-negative, got {omega!r}")


def rotor_wrench(omega, params: QuadParams | None = None) -> np.ndarray:
    """Thrust [N] and body torques [N m] of rotor speeds ``omega`` [rad/s]: Eqs. 6-8 with E2.

    omega: shape (4,) or (N, 4). Returns ``[T, tau_phi, tau_theta, tau_psi]`` of the same leading
    shape.
    """
    omega, single = as_batch("omega", omega, 4)
    check_omega(omega)
    model = as_model(params, omega.shape[0])
    out = np.empty((omega.shape[0], 4))
    _wrench_batch(omega, model, out)
    return out[0] if single else out


def mixer_inverse(wrench, params: QuadParams | None = None) -> np.ndarray:
    """Squared rotor speeds of Eq. 24, the exact inverse of :func:`rotor_wrench`, unsaturated.

    A negative or too large entry means that no rotor speeds realise the wrench.
    Shape (4,) or (N, 4).
    """
    wrench, single = as_batch("wrench", wrench, 4)
    model = as_model(params, wrench.shape[0])
    u = np.empty((wrench.shape[0], 4))
    _mixer_inverse_batch(wrench, model, u)  # Eq. 24
    return u[0] if single else u


def mix(wrench, params: QuadParams | None = None, *, return_saturated: bool = False):
    """Rotor speeds [rad/s] that realise ``wrench = [T, tau_phi, tau_theta, tau_psi]``.

    Eq. 24 where feasible, otherwise the ``"attitude_first"`` saturation policy of the module
    docstring. wrench: shape (4,) or (N, 4). With ``return_saturated``, also a bool per row telling
    where saturation changed the wrench.
    """
    wrench, single = as_batch("wrench", wrench, 4)
    model = as_model(params, wrench.shape[0])
    out = np.empty((wrench.shape[0], 4))
    saturated = np.empty(wrench.shape[0], dtype=np.bool_)
    _mix_batch(wrench, model, out, saturated)
    if single:
        out, saturated = out[0], saturated[0]
    return (out, saturated) if return_saturated else out
