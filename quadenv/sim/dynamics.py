"""The quadcopter's equations of motion in Newton-Euler form, and the integrators.

State layout, frames and rotor conventions: :mod:`quadenv.sim.conventions`. For one env with state
``s = [xi, eta, xi_dot, nu]`` and rotor speeds ``w`` the derivative is

* ``d xi / dt = xi_dot``;
* ``d eta / dt = W_eta^-1 nu`` (Eq. 4);
* ``d xi_dot / dt = -g e_z + (T / m) R e_z - diag(A) xi_dot / m + F_ext / m`` (Eq. 10 with the
  drag of Eq. 21; ``F_ext`` an external force in the inertial frame, e.g. wind);
* ``d nu / dt = I^-1 (-nu x I nu - Gamma + tau_B + tau_ext)`` (Eq. 11), with the rotor gyroscopic
  torque ``Gamma = I_M (nu x e_z) omega_Gamma``, ``omega_Gamma = w1 - w2 + w3 - w4``, and
  ``tau_ext`` an external torque in the body frame.

T and tau_B come from :func:`quadenv.sim.rotors.wrench_from_omega` (Eqs. 7-8 with the yaw sign of
erratum E2). The Euler-Lagrange form of :mod:`quadenv.sim.lagrange` is an independent derivation of
the same angular motion and the tests hold the two together.

Everything here is written once, for one env, on tuples of floats (which the compiler keeps in
registers: no array views, no allocation), and compiled by numba. The integrator runs it over
blocks of envs held as structure of arrays, so that the compiler evaluates several envs per
instruction (:func:`advance_work`); the public functions run it over a leading batch axis. Rotor
commands are held constant over a step (zero-order hold), as a controller running at the step
rate would hold them.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv._jit import njit, prange
from quadenv.config import check_count, check_number
from quadenv.sim.conventions import (
    ETA_START,
    POS,
    POS_START,
    PSI,
    RATES_START,
    STATE_SIZE,
    VEL_START,
)
from quadenv.sim.layout import Layout
from quadenv.sim.params import AX, AY, AZ, I_M, IXX, IYY, IZZ, MODEL_SIZE, MOTOR_TAU, G, L, M, QuadParams
from quadenv.sim.rotors import (
    as_batch,
    as_model,
    check_omega,
    ground_factors,
    lag_factors,
    model_row,
    model_strided,
    rotor_inertia_yaw_torque,
    rotor_lag,
    wrench_from_omega,
    wrench_from_squares,
)
from quadenv.sim.rotors import load_params as load_params  # re-exported: the kernel's helpers
from quadenv.sim.rotors import model_tuple as model_tuple

INTEGRATORS = ("rk4", "euler")
RK4, EULER = 0, 1


# sin and cos on [-pi/4, pi/4]: fdlibm's minimax polynomials (__kernel_sin, __kernel_cos), after a
# Cody-Waite reduction by pi/2 in three parts (exact products k * _PIO2_1 up to |k| = 2^20).
_TWO_OVER_PI = 0.63661977236758134308
_PIO2_1, _PIO2_2, _PIO2_3 = (
    1.57079632673412561417e00,
    6.07710050630396597660e-11,
    2.02226624871116645580e-21,
)
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(inline="always")
def sincos(x):
    """(sin x, cos x), written as branch-free arithmetic so that the compiler vectorises it.

    The C library's sin and cos are calls that stop a loop over envs from running several envs per
    instruction; this version does (docs/performance.md). It agrees with them to 2.3e-16
    (absolute; tested) for |x| < 1.6e6 rad, where the reduction is exact, and gives NaN for a
    non-finite x, as they do.
    """
    k = np.rint(x * _TWO_OVER_PI)  # x = k pi/2 + r, |r| <= pi/4
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    # the quadrant's swaps and signs as exact multiplications by 0 and +-1, not branches: that
    # keeps the function one basic block (fast to compile, and it vectorises)
    q = k - 4.0 * np.floor(0.25 * k)  # quadrant, 0..3
    half = np.floor(0.5 * q)  # 1 in quadrants 2, 3: sin changes sign
    odd = q - 2.0 * half  # 1 in quadrants 1, 3: sin and cos swap
    sin_r = (1.0 - odd) * s + odd * c
    cos_r = (1.0 - odd) * c + odd * s
    sin_sign = 1.0 - 2.0 * half
    cos_sign = 1.0 - 2.0 * (half + odd - 2.0 * half * odd)  # - in quadrants 1, 2
    return sin_sign * sin_r, cos_sign * cos_r


@njit(inline="always")
def sincos_angles(s):
    """(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi) of a state."""
    s_phi, c_phi = sincos(s[ETA_START])
    s_the, c_the = sincos(s[ETA_START + 1])
    s_psi, c_psi = sincos(s[ETA_START + 2])
    return s_phi, c_phi, s_the, c_the, s_psi, c_psi


@njit(inline="always")
def rotation_from_sincos(sc):
    """R_IB of Eq. 3 (body to inertial, Z-Y-X), row-major as a 9-tuple, from the 6-tuple
    ``(s_phi, c_phi, s_the, c_the, s_psi, c_psi)`` of :func:`sincos_angles`.

    The one home of Eq. 3: :func:`derivative`, :func:`rotation_matrix` (numpy arrays in the tuple)
    and the baselines' inversion evaluate these expressions, in this order.
    """
    s_phi, c_phi, s_the, c_the, s_psi, c_psi = sc
    return (
        c_psi * c_the,
        c_psi * s_the * s_phi - s_psi * c_phi,
        c_psi * s_the * c_phi + s_psi * s_phi,
        s_psi * c_the,
        s_psi * s_the * s_phi + c_psi * c_phi,
        s_psi * s_the * c_phi - c_psi * s_phi,
        -s_the,
        c_the * s_phi,
        c_the * c_phi,
    )


@njit(inline="always")
def quaternion_from_rotation(R):
    """The unit quaternion ``(q_w, q_x, q_y, q_z)`` of the rotation R_IB (row-major 9-tuple), the
    sign chosen so that ``q_w >= 0`` (q and -q are the same rotation).

    Shepperd's method: of ``4 q_w^2 = 1 + r00 + r11 + r22``, ``4 q_x^2 = 1 + r00 - r11 - r22``
    and the like for q_y and q_z, the largest gives its component ``f / 4`` with
    ``f = 2 sqrt(1 + t_max)`` (never small), the others follow from R's antisymmetric part
    (``r21 - r12 = 4 q_w q_x``, ...) and symmetric part (``r01 + r10 = 4 q_x q_y``, ...) divided
    by f. The choice is made with 0/1 weights instead of branches, so that a batch of tumbling
    vehicles has none to mispredict; the weights are exact, so each component is the branch's
    own expression. The one home of the conversion (the IMU observation,
    :mod:`quadenv.sim.blocks`, and :func:`quaternion_from_euler` in numpy)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    t0, t1 = r00 + r11 + r22, r00 - r11 - r22
    t2, t3 = r11 - r00 - r22, r22 - r00 - r11
    top = max(max(t0, t1), max(t2, t3))
    e0 = 1.0 if t0 >= top else 0.0  # the first largest: weights 0 or 1 summing to 1
    e1 = (1.0 - e0) * (1.0 if t1 >= top else 0.0)
    e2 = (1.0 - e0 - e1) * (1.0 if t2 >= top else 0.0)
    e3 = 1.0 - e0 - e1 - e2
    f = 2.0 * math.sqrt(1.0 + top)
    g, q = 1.0 / f, 0.25 * f
    ax, ay, az = r21 - r12, r02 - r20, r10 - r01  # 4 q_w (q_x, q_y, q_z)
    sxy, sxz, syz = r01 + r10, r02 + r20, r12 + r21  # 4 (q_x q_y, q_x q_z, q_y q_z)
    w = e0 * q + (e1 * ax + e2 * ay + e3 * az) * g
    x = e1 * q + (e0 * ax + e2 * sxy + e3 * sxz) * g
    y = e2 * q + (e0 * ay + e1 * sxy + e3 * syz) * g
    z = e3 * q + (e0 * az + e1 * sxz + e2 * syz) * g
    sign = math.copysign(1.0, w)  # q_w >= 0
    return sign * w, sign * x, sign * y, sign * z


@njit(inline="always")
def derivative(s, w, w_dot, vehicle, force, torque, drag, gyroscopic, floor, radius):
    """Newton-Euler derivative of one env's state: a 12-tuple, for the state s (12-tuple).

    w, w_dot: rotor speeds [rad/s] and accelerations [rad/s^2] (4-tuples; the accelerations give
    the ``I_M w_dot`` reaction torque of Eq. 6, zero unless a motor lag is on). vehicle: the
    parameters as a tuple (:func:`quadenv.sim.rotors.load_params`). force (3-tuple) [N, inertial]
    and torque (3-tuple) [N m, body] are external inputs; ``drag`` and ``gyroscopic`` switch
    Eq. 21's drag and Eq. 11's rotor term. ``radius`` > 0: the rotors' ground effect above the
    floor at height ``floor`` [m] (:func:`quadenv.sim.rotors.ground_factors`, rotor radius
    ``radius`` [m]); 0: none.
    """
    m = vehicle[M]
    sc = sincos_angles(s)
    R = rotation_from_sincos(sc)
    if radius > 0.0:
        u = (w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3])
        f = ground_factors(s[POS_START + 2], R[6], R[7], vehicle[L], floor, radius)
        lift = (f[0] * u[0], f[1] * u[1], f[2] * u[2], f[3] * u[3])
        thrust, tau_phi, tau_theta, tau_psi = wrench_from_squares(lift, u, vehicle)
    else:
        thrust, tau_phi, tau_theta, tau_psi = wrench_from_omega(w, vehicle)
    tau_psi += rotor_inertia_yaw_torque(w_dot, vehicle)
    s_phi, c_phi, s_the, c_the, _, _ = sc
    vx, vy, vz = s[VEL_START], s[VEL_START + 1], s[VEL_START + 2]
    p, q, r = s[RATES_START], s[RATES_START + 1], s[RATES_START + 2]
    # Eq. 4: eta_dot = W_eta^-1 nu
    t_the = s_the / c_the
    yaw_part = s_phi * q + c_phi * r
    phi_dot = p + yaw_part * t_the
    theta_dot = c_phi * q - s_phi * r
    psi_dot = yaw_part / c_the
    # Eq. 10 with Eq. 21: thrust along the third column of R (Eq. 3), gravity, drag
    thrust_m = thrust / m
    ax = thrust_m * R[2] + force[0] / m
    ay = thrust_m * R[5] + force[1] / m
    az = thrust_m * R[8] - vehicle[G] + force[2] / m
    # the switches as factors 0 or 1 (exact), not branches: one basic block compiles fast
    on_drag = 1.0 if drag else 0.0
    ax -= on_drag * (vehicle[AX] * vx / m)
    ay -= on_drag * (vehicle[AY] * vy / m)
    az -= on_drag * (vehicle[AZ] * vz / m)
    # Eq. 11: Euler's equations with the rotor gyroscopic torque
    ixx, iyy, izz = vehicle[IXX], vehicle[IYY], vehicle[IZZ]
    # Gamma = I_M (nu x e_z) omega_Gamma = I_M (q, -p, 0) omega_Gamma
    w_gamma = (1.0 if gyroscopic else 0.0) * (w[0] - w[1] + w[2] - w[3])
    gx = vehicle[I_M] * q * w_gamma
    gy = -vehicle[I_M] * p * w_gamma
    p_dot = ((iyy - izz) * q * r - gx + tau_phi + torque[0]) / ixx
    q_dot = ((izz - ixx) * p * r - gy + tau_theta + torque[1]) / iyy
    r_dot = ((ixx - iyy) * p * q + tau_psi + torque[2]) / izz
    return (vx, vy, vz, phi_dot, theta_dot, psi_dot, ax, ay, az, p_dot, q_dot, r_dot)


@njit(inline="always")
def load_state(A, i):
    """Row i of an (N, >=12) array as a 12-tuple."""
    return (
        A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5],
        A[i, 6], A[i, 7], A[i, 8], A[i, 9], A[i, 10], A[i, 11],
    )  # fmt: skip


@njit(inline="always")
def store_state(A, i, s):
    for j in range(12):
        A[i, j] = s[j]


# The integrators run over blocks of up to BLOCK envs laid out as structure of arrays: quantity r
# of the block's env c is ``work[r * BLOCK + c]`` of a flat work array of WORK_ROWS_SIZE * BLOCK
# (flat, with a constant row length, so that the compiler sees that rows never overlap). Each RK4
# stage is one loop over the block's envs that evaluates :func:`derivative` once per env on
# contiguous rows, so the compiler evaluates several envs per instruction (SIMD;
# docs/performance.md). The arithmetic is the textbook scheme, in this order:
# k_i = f(x_i), x_1 = s, x_2 = s + h/2 k_1, x_3 = s + h/2 k_2, x_4 = s + h k_3,
# s' = s + h/6 (((k_1 + 2 k_2) + 2 k_3) + k_4); Euler: s' = s + h k_1.
BLOCK = 64
WORK_ROWS = Layout("work", (
    ("state", STATE_SIZE, "the state at the start of the step"),
    ("rotor", 4, "rotor speeds at the start of the step [rad/s]"),
    ("command", 4, "the held rotor command [rad/s]"),
    ("params", MODEL_SIZE, "the env's parameters (MODEL_FIELDS order)"),
    ("force", 3, "external force [N, inertial]"),
    ("torque", 3, "external torque [N m, body]"),
    ("floor", 1, "the floor's height [m], where the ground effect is on"),
    ("lag", ("start", "half", "end", "inv_tau"),
     "quadenv.sim.rotors.lag_factors: e_0, e_h/2, e_h, 1/motor_tau"),
    ("stage", STATE_SIZE, "the state of the current stage"),
    ("sum", STATE_SIZE, "the weighted sum of the stage derivatives"),
    ("lag_now", 1, "the lag factor of the current stage"),
))  # fmt: skip
W = WORK_ROWS.at  # the rows' offsets by name
WORK_ROWS_SIZE = WORK_ROWS.size  # rows of the integrator's work block
_RK4_STAGES = (
    (W.lag.start, 1.0, 0.5),
    (W.lag.half, 2.0, 0.5),
    (W.lag.half, 2.0, 1.0),
    (W.lag.end, 1.0, 0.0),
)


@njit(inline="always")
def _row12(work, r, c):
    """Rows r .. r + 11 of column c, as a 12-tuple."""
    b, n = r * BLOCK + c, BLOCK
    return (
        work[b], work[b + n], work[b + 2 * n], work[b + 3 * n], work[b + 4 * n], work[b + 5 * n],
        work[b + 6 * n], work[b + 7 * n], work[b + 8 * n], work[b + 9 * n], work[b + 10 * n],
        work[b + 11 * n],
    )  # fmt: skip


@njit(inline="always")
def _store12(work, r, c, x):
    # written out: a loop over a tuple's index would stop the vectoriser
    b, n = r * BLOCK + c, BLOCK
    work[b], work[b + n], work[b + 2 * n], work[b + 3 * n] = x[0], x[1], x[2], x[3]
    work[b + 4 * n], work[b + 5 * n], work[b + 6 * n], work[b + 7 * n] = x[4], x[5], x[6], x[7]
    work[b + 8 * n], work[b + 9 * n], work[b + 10 * n], work[b + 11 * n] = x[8], x[9], x[10], x[11]


@njit(inline="always")
def row4(work, r, c):
    """Rows r .. r + 3 of column c of a work block, as a 4-tuple."""
    b, n = r * BLOCK + c, BLOCK
    return (work[b], work[b + n], work[b + 2 * n], work[b + 3 * n])


@njit(inline="always")
def store4(work, r, c, x):
    """A 4-tuple x into rows r .. r + 3 of column c of a work block."""
    b, n = r * BLOCK + c, BLOCK
    work[b], work[b + n], work[b + 2 * n], work[b + 3 * n] = x[0], x[1], x[2], x[3]


@njit(inline="always")
def work_state(work, c):
    """The state in column c of a work block, as a 12-tuple."""
    return _row12(work, W.state, c)


@njit(inline="always")
def work_rotor(work, c):
    """The rotor speeds in column c of a work block, as a 4-tuple."""
    return row4(work, W.rotor, c)


@njit(inline="always")
def _work_inputs(work, c):
    """Column c's held inputs of a step, as tuples: command, parameters, force, torque."""
    n = BLOCK
    cmd = row4(work, W.command, c)
    vehicle = model_strided(work, W.params * n + c, n)
    b = W.force * n + c
    force = (work[b], work[b + n], work[b + 2 * n])
    b = W.torque * n + c
    torque = (work[b], work[b + n], work[b + 2 * n])
    return cmd, vehicle, force, torque


@njit(inline="always")
def fill_state(work, c, s, w, w_cmd, force, torque):
    """Column c of a work block: state s, rotors w, command w_cmd, the external force and torque
    (tuples)."""
    for j in range(12):
        work[(W.state + j) * BLOCK + c] = s[j]
    for j in range(4):
        work[(W.rotor + j) * BLOCK + c] = w[j]
        work[(W.command + j) * BLOCK + c] = w_cmd[j]
    for j in range(3):
        work[(W.force + j) * BLOCK + c] = force[j]
        work[(W.torque + j) * BLOCK + c] = torque[j]


@njit(inline="always")
def fill_vehicle(work, c, model, row, col, lag):
    """Column c of a work block: the parameters ``model[row, col : col + MODEL_SIZE]`` and their
    motor lag's factors ``lag`` (:func:`~quadenv.sim.rotors.lag_factors` for the physics step)."""
    for j in range(MODEL_SIZE):
        work[(W.params + j) * BLOCK + c] = model[row, col + j]
    for j in range(4):
        work[(W.lag.start + j) * BLOCK + c] = lag[j]


@njit(inline="always")
def fill_work(work, c, s, w, w_cmd, model, row, col, force, torque, h):
    """Column c of a work block: state s, rotors w, command w_cmd (tuples), the parameters
    ``model[row, col : col + MODEL_SIZE]``, the external force and torque (tuples) and the lag
    factors for steps of h."""
    fill_state(work, c, s, w, w_cmd, force, torque)
    fill_vehicle(work, c, model, row, col, lag_factors(model[row, col + MOTOR_TAU], h))


@njit(inline="always")
def _axpy(x, a, k):
    """x + a k for 12-tuples."""
    return (
        x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3],
        x[4] + a * k[4], x[5] + a * k[5], x[6] + a * k[6], x[7] + a * k[7],
        x[8] + a * k[8], x[9] + a * k[9], x[10] + a * k[10], x[11] + a * k[11],
    )  # fmt: skip


@njit(nogil=True)
def _stage(work, n, weight, next_step, drag, gyroscopic):
    """One stage for the first n envs of a block: k = f(x) with x in the stage rows and the
    rotors at the lag factor in row W.lag_now; adds weight k to the sum and sets x <- s + next_step k.
    Every row offset is a constant, so the compiler proves the loop free of overlaps."""
    _stage_loop(work, n, weight, next_step, drag, gyroscopic, 0.0)  # no ground effect: folded away


@njit(nogil=True)
def _stage_ground(work, n, weight, next_step, drag, gyroscopic, radius):
    """:func:`_stage` with the rotors' ground effect above each env's floor (row W.floor), rotor
    radius ``radius`` > 0: a loop of its own, so that the plain one carries none of it."""
    _stage_loop(work, n, weight, next_step, drag, gyroscopic, radius)


@njit(inline="always")
def _stage_loop(work, n, weight, next_step, drag, gyroscopic, radius):
    for c in range(n):
        cmd, vehicle, force, torque = _work_inputs(work, c)
        w, w_dot = rotor_lag(
            work_rotor(work, c), cmd, work[W.lag_now * BLOCK + c], work[W.lag.inv_tau * BLOCK + c]
        )
        floor = work[W.floor * BLOCK + c]
        x = _row12(work, W.stage, c)
        k = derivative(x, w, w_dot, vehicle, force, torque, drag, gyroscopic, floor, radius)
        total = _row12(work, W.sum, c)
        s = work_state(work, c)
        _store12(work, W.sum, c, _axpy(total, weight, k))
        _store12(work, W.stage, c, _axpy(s, next_step, k))


@njit(inline="always")
def _copy_rows(work, dst, src, rows, n):
    for r in range(rows):
        for c in range(n):
            work[(dst + r) * BLOCK + c] = work[(src + r) * BLOCK + c]


@njit(inline="always")
def advance_work(work, n, h, steps, method, drag, gyroscopic, radius):
    """``steps`` steps of length h of the first n envs of a work block, in place: the state and
    rotor rows end at the new state and rotor speeds. ``radius`` > 0: the rotors' ground effect
    above each env's floor (row W.floor), rotor radius ``radius`` [m].

    The rotors start at the rotor rows and follow the held command through the exact first-order
    lag (:func:`quadenv.sim.rotors.rotor_lag`), evaluated at each stage's own time, so the scheme
    keeps its order with the lag on. method: ``RK4`` (classical fourth order) or ``EULER``
    (explicit, the paper's).
    """
    euler = method == EULER
    for _ in range(steps):
        for r in range(12):
            for c in range(n):
                work[(W.sum + r) * BLOCK + c] = 0.0
        _copy_rows(work, W.stage, W.state, 12, n)
        for stage in range(1 if euler else 4):
            lag_row, weight, fraction = _RK4_STAGES[stage]
            _copy_rows(work, W.lag_now, lag_row, 1, n)
            next_step = (1.0 if euler else fraction) * h
            if radius > 0.0:
                _stage_ground(work, n, weight, next_step, drag, gyroscopic, radius)
            else:
                _stage(work, n, weight, next_step, drag, gyroscopic)
        if euler:
            _copy_rows(work, W.state, W.stage, 12, n)
        else:
            sixth = h / 6.0
            for r in range(12):
                for c in range(n):
                    work[(W.state + r) * BLOCK + c] += sixth * work[(W.sum + r) * BLOCK + c]
        for c in range(n):  # the rotors at the end of the step: the lag at e_h
            w, _ = rotor_lag(
                work_rotor(work, c),
                row4(work, W.command, c),
                work[W.lag.end * BLOCK + c],
                work[W.lag.inv_tau * BLOCK + c],
            )
            store4(work, W.rotor, c, w)


def _derivative_batch_py(state, omega, model, force, torque, drag, gyroscopic, floor, radius, out):
    for i in range(state.shape[0]):
        fi = i if force.shape[0] > 1 else 0
        ti = i if torque.shape[0] > 1 else 0
        ds = derivative(
            load_state(state, i),
            (omega[i, 0], omega[i, 1], omega[i, 2], omega[i, 3]),
            (0.0, 0.0, 0.0, 0.0),
            model_row(model, i if model.shape[0] > 1 else 0, 0),
            (force[fi, 0], force[fi, 1], force[fi, 2]),
            (torque[ti, 0], torque[ti, 1], torque[ti, 2]),
            drag,
            gyroscopic,
            floor[i if floor.shape[0] > 1 else 0],
            radius,
        )
        store_state(out, i, ds)


def _integrate_batch_py(
    state, omega, model, force, torque, drag, gyroscopic, h, substeps, method, floor, radius
):
    n = state.shape[0]
    work = np.empty(WORK_ROWS_SIZE * BLOCK)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        for c in range(m):
            i = start + c
            fi = i if force.shape[0] > 1 else 0
            ti = i if torque.shape[0] > 1 else 0
            w = (omega[i, 0], omega[i, 1], omega[i, 2], omega[i, 3])
            fill_work(
                work,
                c,
                load_state(state, i),
                w,
                w,
                model,
                i if model.shape[0] > 1 else 0,
                0,
                (force[fi, 0], force[fi, 1], force[fi, 2]),
                (torque[ti, 0], torque[ti, 1], torque[ti, 2]),
                h,
            )
            work[W.floor * BLOCK + c] = floor[i if floor.shape[0] > 1 else 0]
        advance_work(work, m, h, substeps, method, drag, gyroscopic, radius)
        for c in range(m):
            for j in range(12):
                state[start + c, j] = work[(W.state + j) * BLOCK + c]


derivative_batch = njit(_derivative_batch_py)
integrate_batch = njit(nogil=True)(_integrate_batch_py)


def _integrate_parts_py(
    state, omega, model, force, torque, drag, gyroscopic, h, substeps, method, floor, radius, parts
):
    n = state.shape[0]
    for part in prange(parts):  # one contiguous part of the batch per thread
        lo, hi = part * n // parts, (part + 1) * n // parts
        integrate_batch(
            state[lo:hi],
            omega[lo:hi],
            model[lo:hi] if model.shape[0] > 1 else model,
            force[lo:hi] if force.shape[0] > 1 else force,
            torque[lo:hi] if torque.shape[0] > 1 else torque,
            drag,
            gyroscopic,
            h,
            substeps,
            method,
            floor[lo:hi] if floor.shape[0] > 1 else floor,
            radius,
        )


_integrate_parts = njit(nogil=True, parallel=True)(_integrate_parts_py)


def integrate_batch_parallel(
    state, omega, model, force, torque, drag, gyroscopic, h, substeps, method, floor, radius,
    threads=None,
):  # fmt: skip
    """:func:`integrate_batch` with the batch split over ``threads`` threads (default: the cores;
    quadenv._threads)."""
    from quadenv._threads import may_run_parallel, thread_count

    args = (state, omega, model, force, torque, drag, gyroscopic, h, substeps, method, floor, radius)
    parts = thread_count(state.shape[0], threads)
    if parts > 1 and may_run_parallel():
        _integrate_parts(*args, parts)
    else:
        integrate_batch(*args)


# Public, batched API ----------------------------------------------------------------------------
_ZERO3 = np.zeros((1, 3))


def _external(name, value, batch):
    if value is None:
        return _ZERO3
    array, _ = as_batch(name, value, 3)
    if array.shape[0] not in (1, batch):
        raise ValueError(f"{name} has {array.shape[0]} rows for a batch of {batch}")
    return array


_NO_FLOOR = np.zeros(1)


def _ground(ground_effect) -> tuple[np.ndarray, float]:
    """The floor heights (1,) and the rotor radius of ``ground_effect`` (None: none; or
    ``(floor, rotor_radius)`` [m])."""
    if ground_effect is None:
        return _NO_FLOOR, 0.0
    if not isinstance(ground_effect, (tuple, list)) or len(ground_effect) != 2:
        raise ValueError(f"ground_effect must be (floor, rotor_radius) in m, got {ground_effect!r}")
    floor = check_number("ground_effect's floor", ground_effect[0])
    radius = check_number("ground_effect's rotor_radius", ground_effect[1], low=0.0)
    return np.array([floor]), radius


def _inputs(state, omega, params, force, torque):
    state, single = as_batch("state", state, 12)
    omega, _ = as_batch("omega", omega, 4)
    check_omega(omega)
    if omega.shape[0] != state.shape[0]:
        if omega.shape[0] != 1:
            raise ValueError(f"omega has {omega.shape[0]} rows for a state batch of {state.shape[0]}")
        omega = np.repeat(omega, state.shape[0], axis=0)
    n = state.shape[0]
    model = as_model(params, n)
    return state, single, omega, model, _external("force", force, n), _external("torque", torque, n)


def state_derivative(
    state,
    omega,
    params: QuadParams | None = None,
    *,
    force=None,
    torque=None,
    drag: bool = True,
    gyroscopic: bool = True,
    ground_effect=None,
) -> np.ndarray:
    """Newton-Euler state derivative (Eqs. 4, 7-8, 10-11, 21).

    Args:
        state: shape (12,) or (N, 12), layout of :mod:`quadenv.sim.conventions`.
        omega: rotor speeds [rad/s], shape (4,) or (N, 4), non-negative.
        params: a :class:`QuadParams` (default Table 1) or packed rows (N, MODEL_SIZE).
        force: external force [N] in the inertial frame, (3,) or (N, 3).
        torque: external torque [N m] in the body frame, (3,) or (N, 3).
        drag: include the linear drag of Eq. 21.
        gyroscopic: include the rotor gyroscopic torque of Eq. 11.
        ground_effect: ``(floor, rotor_radius)`` [m]: each rotor's thrust in the ground effect
            above a floor at height ``floor`` (:func:`quadenv.sim.rotors.ground_factors`); None
            (or a radius of 0): none.

    Returns:
        d state / dt, the shape of ``state``.
    """
    floor, radius = _ground(ground_effect)
    state, single, omega, model, force, torque = _inputs(state, omega, params, force, torque)
    out = np.empty_like(state)
    derivative_batch(state, omega, model, force, torque, drag, gyroscopic, floor, radius, out)
    return out[0] if single else out


def step(
    state,
    omega,
    dt: float,
    params: QuadParams | None = None,
    *,
    method: str = "rk4",
    substeps: int = 1,
    force=None,
    torque=None,
    drag: bool = True,
    gyroscopic: bool = True,
    ground_effect=None,
) -> np.ndarray:
    """The state after ``dt`` seconds with rotor speeds ``omega`` held: ``substeps`` fixed steps.

    method: ``"rk4"`` (default; see docs/integration.md for the step study) or ``"euler"``
    (explicit Euler, the paper's integrator, for reproducing its figures). Other arguments as in
    :func:`state_derivative`. Returns a new array; the input is not changed.
    """
    if method not in INTEGRATORS:
        raise ValueError(f"method must be one of {INTEGRATORS}, got {method!r}")
    dt = check_number("dt", dt, low=0.0, low_open=True)
    substeps = check_count("substeps", substeps)
    floor, radius = _ground(ground_effect)
    state, single, omega, model, force, torque = _inputs(state, omega, params, force, torque)
    if np.any(model[:, MOTOR_TAU] > 0.0):
        raise ValueError(
            "params.motor_tau > 0: step() holds the rotor speeds; the motor lag needs the rotor"
            " state that the environments carry (quadenv.sim.disturbances.Disturbances.motor_tau)"
        )
    out = state.copy()
    integrate_batch(
        out,
        omega,
        model,
        force,
        torque,
        drag,
        gyroscopic,
        float(dt) / substeps,
        int(substeps),
        INTEGRATORS.index(method),
        floor,
        radius,
    )
    return out[0] if single else out


def rotation_matrix(eta) -> np.ndarray:
    """R_IB of Eq. 3 (body to inertial, Z-Y-X Euler angles), shape (3, 3) or (N, 3, 3)."""
    eta = np.asarray(eta, dtype=np.float64)
    R = rotation_from_sincos_array(eta[..., 0], eta[..., 1], eta[..., 2])
    return np.stack(R, axis=-1).reshape((*eta.shape[:-1], 3, 3))


def rotation_from_sincos_array(phi, theta, psi) -> tuple[np.ndarray, ...]:
    """The nine entries of R_IB (:func:`rotation_from_sincos`, row-major) for arrays of angles."""
    sc = (np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi))
    return getattr(rotation_from_sincos, "py_func", rotation_from_sincos)(sc)


def quaternion_from_euler(eta) -> np.ndarray:
    """The unit quaternion ``(q_w, q_x, q_y, q_z)`` of R_IB (Eq. 3) for Z-Y-X Euler angles eta,
    ``q_w >= 0``: shape (4,) or (N, 4) (:func:`quaternion_from_rotation` on each)."""
    eta = np.asarray(eta, dtype=np.float64)
    R = rotation_matrix(eta).reshape((-1, 9))
    convert = getattr(quaternion_from_rotation, "py_func", quaternion_from_rotation)
    q = np.array([convert(tuple(row)) for row in R])
    return q.reshape((*eta.shape[:-1], 4))


def hover_state(position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """A state at rest, level, at ``position`` with heading ``yaw``: shape (12,)."""
    s = np.zeros(STATE_SIZE)
    s[POS] = position
    s[PSI] = yaw
    return s
