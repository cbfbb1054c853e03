"""The fused env step: action decoding, mixer, rate loop, motor lag, integration, observation,
reward terms and termination in one compiled pass over the batch.

Both the single env and the vector env call :func:`step_batch` (the single env with N = 1); the
physics it integrates is :func:`quadenv.dynamics.integrate_into`, the same code the public model
API runs. The layouts of the packed arguments are named below and built by
:mod:`quadenv.envs.batch`; nothing outside those two modules indexes them.
"""

from __future__ import annotations

import math

from quadenv._jit import njit, prange
from quadenv.actions import ROTOR_SPEEDS, THRUST_RATES, THRUST_TORQUE
from quadenv.dynamics import integrate_into
from quadenv.params import IXX, IYY, IZZ, MODEL_SIZE, OMEGA_MAX, OMEGA_MIN, B, K, L
from quadenv.rotors import mix_into, motor_lag_into, rotor_inertia_yaw_torque
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

NUM_TERMS = len(REWARD_TERMS)
T_ALIVE, T_POSITION, T_PROGRESS, T_REACH, T_ATTITUDE, T_RATES, T_EFFORT, T_CRASH = range(NUM_TERMS)
RUNNING, SUCCESS, OUT_OF_BOUNDS, TILT, NON_FINITE = range(len(TERMINATION_REASONS))

# Float configuration vector `fconf`.
F_NOMINAL = 0  # nominal parameters, MODEL_SIZE entries (what the flight controller knows)
F_RATE_GAIN = F_NOMINAL + MODEL_SIZE  # 3
F_RATE_MAX = F_RATE_GAIN + 3  # 3
F_ACTION_HOVER = F_RATE_MAX + 3  # 4: the action that holds hover, reference of the effort term
F_WEIGHTS = F_ACTION_HOVER + 4  # NUM_TERMS
F_H = F_WEIGHTS + NUM_TERMS  # physics step [s]
F_COS_TILT = F_H + 1  # cosine of the tilt limit
F_REACH = F_COS_TILT + 1  # reach radius [m]; 0: the goal never advances (hover)
F_SIZE = F_REACH + 1

# Integer configuration vector `iconf`.
I_MODE, I_SUBSTEPS, I_METHOD, I_TASK, I_DRAG, I_GYRO, I_LAST_ACTION = range(7)
I_SIZE = 7
TASK_HOVER, TASK_CHECKPOINT = 0, 1

# Per-env tracking array `track` (N, TRACK_SIZE).
K_PREV_DIST = 0  # distance to the current goal after the last step [m]
K_LO = 1  # flight volume, lower corner (3)
K_HI = 4  # flight volume, upper corner (3)
TRACK_SIZE = 7

# Scratch per env (N, SCRATCH_SIZE).
S_WORK = 0  # 5 x 12, integrator stages
S_PREV = 60  # 12, state before the step (restored on a non-finite result)
S_CMD = 72  # 4, commanded rotor speeds
S_MID = 76  # 4, rotor speeds held during a physics step
S_WDOT = 80  # 4, rotor accelerations
S_TORQUE = 84  # 3, torque input of the integrator
S_PREV_ROTOR = 87  # 4
SCRATCH_SIZE = 91


def observation_size(task: int, last_action: bool) -> int:
    return (3 if task == TASK_HOVER else 7) + 15 + (4 if last_action else 0)


@njit
def _rate_loop_wrench(a, s, nominal, fconf):
    """Thrust and torques of the inner rate loop: tau = I K (nu_c - nu) + nu x I nu (RateLoop)."""
    t_min = 4.0 * nominal[K] * nominal[OMEGA_MIN] ** 2
    t_max = 4.0 * nominal[K] * nominal[OMEGA_MAX] ** 2
    thrust = t_min + 0.5 * (a[0] + 1.0) * (t_max - t_min)
    p, q, r = s[9], s[10], s[11]
    ixx, iyy, izz = nominal[IXX], nominal[IYY], nominal[IZZ]
    tx = ixx * fconf[F_RATE_GAIN] * (a[1] * fconf[F_RATE_MAX] - p) + (izz - iyy) * q * r
    ty = iyy * fconf[F_RATE_GAIN + 1] * (a[2] * fconf[F_RATE_MAX + 1] - q) + (ixx - izz) * p * r
    tz = izz * fconf[F_RATE_GAIN + 2] * (a[3] * fconf[F_RATE_MAX + 2] - r) + (iyy - ixx) * p * q
    return thrust, tx, ty, tz


@njit
def _thrust_torque_wrench(a, nominal):
    """The ``thrust_torque`` mapping of quadenv.actions."""
    k, l, b = nominal[K], nominal[L], nominal[B]
    span = nominal[OMEGA_MAX] ** 2 - nominal[OMEGA_MIN] ** 2
    t_min = 4.0 * k * nominal[OMEGA_MIN] ** 2
    thrust = t_min + 0.5 * (a[0] + 1.0) * 4.0 * k * span
    return thrust, a[1] * l * k * span, a[2] * l * k * span, a[3] * 2.0 * b * span


@njit
def observe_into(s, goals, meta, iconf, a, o):
    """Write one env's observation into o (float32); returns trace(R_IB) for the attitude term.

    Layout (names in quadenv.envs.batch.observation_layout): goal error(s), [next goal error,
    progress], velocity, R_IB row-major, body rates, [last action].
    """
    s_phi, c_phi = math.sin(s[3]), math.cos(s[3])
    s_the, c_the = math.sin(s[4]), math.cos(s[4])
    s_psi, c_psi = math.sin(s[5]), math.cos(s[5])
    g = goals[meta[0]]
    o[0] = g[0] - s[0]
    o[1] = g[1] - s[1]
    o[2] = g[2] - s[2]
    n = 3
    if iconf[I_TASK] == TASK_CHECKPOINT:
        nxt = goals[min(meta[0] + 1, meta[1] - 1)]
        o[3] = nxt[0] - s[0]
        o[4] = nxt[1] - s[1]
        o[5] = nxt[2] - s[2]
        o[6] = meta[0] / meta[1]
        n = 7
    o[n] = s[6]
    o[n + 1] = s[7]
    o[n + 2] = s[8]
    # R_IB of Eq. 3, row-major
    r00 = c_psi * c_the
    r11 = s_psi * s_the * s_phi + c_psi * c_phi
    r22 = c_the * c_phi
    o[n + 3] = r00
    o[n + 4] = c_psi * s_the * s_phi - s_psi * c_phi
    o[n + 5] = c_psi * s_the * c_phi + s_psi * s_phi
    o[n + 6] = s_psi * c_the
    o[n + 7] = r11
    o[n + 8] = s_psi * s_the * c_phi - c_psi * s_phi
    o[n + 9] = -s_the
    o[n + 10] = c_the * s_phi
    o[n + 11] = r22
    o[n + 12] = s[9]
    o[n + 13] = s[10]
    o[n + 14] = s[11]
    if iconf[I_LAST_ACTION] != 0:
        for j in range(4):
            o[n + 15 + j] = a[j]
    return r00 + r11 + r22


@njit
def _step_one(i, state, rotor, action, model, fconf, iconf, force, goals, goal_meta, track, obs,
              reward, terms, code, scratch):  # fmt: skip
    s = state[i]
    w = rotor[i]
    P = model[i if model.shape[0] > 1 else 0]
    F = force[i if force.shape[0] > 1 else 0]
    nominal = fconf[F_NOMINAL : F_NOMINAL + MODEL_SIZE]
    buf = scratch[i]
    work = buf[S_WORK : S_WORK + 60].reshape((5, 12))
    prev = buf[S_PREV : S_PREV + 12]
    w_cmd = buf[S_CMD : S_CMD + 4]
    w_mid = buf[S_MID : S_MID + 4]
    w_dot = buf[S_WDOT : S_WDOT + 4]
    torque = buf[S_TORQUE : S_TORQUE + 3]
    prev_rotor = buf[S_PREV_ROTOR : S_PREV_ROTOR + 4]
    a = action[i]
    for j in range(4):  # out-of-range actions are clipped
        a[j] = min(max(a[j], -1.0), 1.0)
    for j in range(12):
        prev[j] = s[j]
    for j in range(4):
        prev_rotor[j] = w[j]

    mode = iconf[I_MODE]
    if mode == ROTOR_SPEEDS:
        lo, hi = nominal[OMEGA_MIN], nominal[OMEGA_MAX]
        for j in range(4):
            w_cmd[j] = lo + 0.5 * (a[j] + 1.0) * (hi - lo)
    elif mode == THRUST_TORQUE:
        t, tx, ty, tz = _thrust_torque_wrench(a, nominal)
        mix_into(t, tx, ty, tz, nominal, w_cmd)

    h = fconf[F_H]
    drag = iconf[I_DRAG] != 0
    gyro = iconf[I_GYRO] != 0
    for _ in range(iconf[I_SUBSTEPS]):
        if mode == THRUST_RATES:
            t, tx, ty, tz = _rate_loop_wrench(a, s, nominal, fconf)
            mix_into(t, tx, ty, tz, nominal, w_cmd)
        motor_lag_into(w, w_cmd, h, P, w_mid, w_dot)
        torque[0] = 0.0
        torque[1] = 0.0
        torque[2] = rotor_inertia_yaw_torque(w_dot, P)
        integrate_into(s, w_mid, P, F, torque, drag, gyro, h, 1, iconf[I_METHOD], work)

    # Termination ---------------------------------------------------------------------------
    c = RUNNING
    finite = True
    for j in range(12):
        if not math.isfinite(s[j]):
            finite = False
    if not finite:
        for j in range(12):
            s[j] = prev[j]
        for j in range(4):
            w[j] = prev_rotor[j]
        c = NON_FINITE
    tr = track[i]
    if c == RUNNING:
        for j in range(3):
            if s[j] < tr[K_LO + j] or s[j] > tr[K_HI + j]:
                c = OUT_OF_BOUNDS
    if c == RUNNING and math.cos(s[3]) * math.cos(s[4]) < fconf[F_COS_TILT]:  # R_IB[2, 2]
        c = TILT

    # Goal -------------------------------------------------------------------------------------
    meta = goal_meta[i]
    g = goals[i, meta[0]]  # the current goal
    ex, ey, ez = g[0] - s[0], g[1] - s[1], g[2] - s[2]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    progress = tr[K_PREV_DIST] - dist
    reached = 0.0
    if c == RUNNING and fconf[F_REACH] > 0.0 and dist <= fconf[F_REACH]:
        reached = 1.0
        if meta[0] + 1 >= meta[1]:
            c = SUCCESS
        else:
            meta[0] += 1
            g = goals[i, meta[0]]
            ex, ey, ez = g[0] - s[0], g[1] - s[1], g[2] - s[2]
            dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    tr[K_PREV_DIST] = dist
    code[i] = c

    # Observation --------------------------------------------------------------------------------
    trace = observe_into(s, goals[i], meta, iconf, a, obs[i])

    # Reward terms (weighted) -------------------------------------------------------------------
    wts = fconf[F_WEIGHTS : F_WEIGHTS + NUM_TERMS]
    tm = terms[i]
    crashed = c == OUT_OF_BOUNDS or c == TILT or c == NON_FINITE
    effort = 0.0
    for j in range(4):
        d = a[j] - fconf[F_ACTION_HOVER + j]
        effort += d * d
    tm[T_ALIVE] = wts[T_ALIVE]
    tm[T_POSITION] = -wts[T_POSITION] * dist
    tm[T_PROGRESS] = wts[T_PROGRESS] * progress
    tm[T_REACH] = wts[T_REACH] * reached
    tm[T_ATTITUDE] = -wts[T_ATTITUDE] * 0.5 * (3.0 - trace)  # 1 - cos(rotation angle)
    tm[T_RATES] = -wts[T_RATES] * math.sqrt(s[9] * s[9] + s[10] * s[10] + s[11] * s[11])
    tm[T_EFFORT] = -wts[T_EFFORT] * effort
    tm[T_CRASH] = -wts[T_CRASH] if crashed else 0.0
    total = 0.0
    for j in range(NUM_TERMS):
        total += tm[j]
    reward[i] = total


def _step_batch_py(active, state, rotor, action, model, fconf, iconf, force, goals, goal_meta, track,
                   obs, reward, terms, code, scratch):  # fmt: skip
    for i in prange(state.shape[0]):
        if not active[i]:
            continue
        _step_one(i, state, rotor, action, model, fconf, iconf, force, goals, goal_meta, track,
                  obs, reward, terms, code, scratch)  # fmt: skip


step_batch = njit(_step_batch_py)
step_batch_parallel = njit(parallel=True)(_step_batch_py)


@njit
def observe_batch(index, state, goals, goal_meta, iconf, action, obs):
    """Observations of the envs in ``index`` (after a reset), without stepping."""
    for i in index:
        observe_into(state[i], goals[i], goal_meta[i], iconf, action[i], obs[i])
