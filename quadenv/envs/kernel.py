"""The fused env step: action decoding, mixer, rate loop, motor lag, integration, observation,
reward terms and termination in one compiled pass over the batch.

Both the single env and the vector env call :func:`step_batch` (the single env with N = 1); the
physics it integrates is :func:`quadenv.dynamics.integrate`, the same code the public model API
runs. The layouts of the packed arguments are named below and built by :mod:`quadenv.envs.batch`;
nothing outside those two modules indexes them.
"""

from __future__ import annotations

import math

from quadenv._jit import njit, prange
from quadenv.actions import ROTOR_SPEEDS, THRUST_RATES
from quadenv.dynamics import integrate, load_state, store_state
from quadenv.params import IXX, IYY, IZZ, OMEGA_MAX, OMEGA_MIN, B, K, L
from quadenv.rotors import mix_one
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

NUM_TERMS = len(REWARD_TERMS)
T_ALIVE, T_POSITION, T_PROGRESS, T_REACH, T_ATTITUDE, T_RATES, T_EFFORT, T_CRASH = range(NUM_TERMS)
RUNNING, SUCCESS, OUT_OF_BOUNDS, TILT, NON_FINITE = range(len(TERMINATION_REASONS))

# Float configuration vector `fconf`.
F_RATE_GAIN = 0  # 3
F_RATE_MAX = 3  # 3
F_ACTION_HOVER = 6  # 4: the action that holds hover, reference of the effort term
F_WEIGHTS = 10  # NUM_TERMS
F_H = F_WEIGHTS + NUM_TERMS  # physics step [s]
F_COS_TILT = F_H + 1  # cosine of the tilt limit
F_REACH = F_COS_TILT + 1  # reach radius [m]; 0: the goal never advances (hover)
F_SIZE = F_REACH + 1

# Integer configuration vector `iconf`.
I_MODE, I_SUBSTEPS, I_METHOD, I_TASK, I_DRAG, I_GYRO, I_LAST_ACTION = range(7)
I_SIZE = 7
TASK_HOVER, TASK_CHECKPOINT = 0, 1

# Per-env float row `fbuf` (N, FBUF_SIZE): everything an env carries from step to step.
B_STATE = 0  # 12, the physical state (layout of quadenv.conventions)
B_ROTOR = 12  # 4, actual rotor speeds [rad/s] (differ from the command under motor lag)
B_PREV_DIST = 16  # distance to the current goal after the last step [m]
B_LO = 17  # 3, flight volume, lower corner [m]
B_HI = 20  # 3, flight volume, upper corner [m]
B_REWARD = 23
B_TERMS = 24  # NUM_TERMS, weighted reward terms of the last step
FBUF_SIZE = B_TERMS + NUM_TERMS

# Per-env integer row `ibuf` (N, IBUF_SIZE).
J_GOAL = 0  # index of the current goal
J_GOALS = 1  # number of goals
J_CODE = 2  # termination code of the last step (TERMINATION_REASONS; INVALID_ACTION)
J_ACTIVE = 3  # 1: step this env; 0: leave it alone (it is being reset)
IBUF_SIZE = 4
INVALID_ACTION = -1  # a non-finite action: the env was left unchanged


@njit
def _thrust(a0, nominal):
    """Collective thrust of a normalised action a_0 (quadenv.actions)."""
    t_min = 4.0 * nominal[0, K] * nominal[0, OMEGA_MIN] ** 2
    t_max = 4.0 * nominal[0, K] * nominal[0, OMEGA_MAX] ** 2
    return t_min + 0.5 * (a0 + 1.0) * (t_max - t_min)


@njit
def _rate_loop_command(a, s, nominal, fconf):
    """Rotor command of the inner rate loop: tau = I K (nu_c - nu) + nu x I nu (RateLoop)."""
    p, q, r = s[9], s[10], s[11]
    ixx, iyy, izz = nominal[0, IXX], nominal[0, IYY], nominal[0, IZZ]
    tx = ixx * fconf[F_RATE_GAIN] * (a[1] * fconf[F_RATE_MAX] - p) + (izz - iyy) * q * r
    ty = iyy * fconf[F_RATE_GAIN + 1] * (a[2] * fconf[F_RATE_MAX + 1] - q) + (ixx - izz) * p * r
    tz = izz * fconf[F_RATE_GAIN + 2] * (a[3] * fconf[F_RATE_MAX + 2] - r) + (iyy - ixx) * p * q
    w, _ = mix_one(_thrust(a[0], nominal), tx, ty, tz, nominal, 0)
    return w


@njit
def _command(a, nominal, mode):
    """Rotor command of the ``rotor_speeds`` or ``thrust_torque`` mapping (quadenv.actions)."""
    lo, hi = nominal[0, OMEGA_MIN], nominal[0, OMEGA_MAX]
    if mode == ROTOR_SPEEDS:
        return (
            lo + 0.5 * (a[0] + 1.0) * (hi - lo),
            lo + 0.5 * (a[1] + 1.0) * (hi - lo),
            lo + 0.5 * (a[2] + 1.0) * (hi - lo),
            lo + 0.5 * (a[3] + 1.0) * (hi - lo),
        )
    k, l, b = nominal[0, K], nominal[0, L], nominal[0, B]
    span = hi * hi - lo * lo
    w, _ = mix_one(
        _thrust(a[0], nominal), a[1] * l * k * span, a[2] * l * k * span, a[3] * 2.0 * b * span,
        nominal, 0,
    )  # fmt: skip
    return w


@njit
def observe_into(s, goals, ibuf, i, iconf, a, obs):
    """Write env i's observation into obs[i] (float32); returns trace(R_IB) for the attitude term.

    Layout (names in quadenv.envs.batch.observation_layout): goal error(s), [next goal error,
    progress], velocity, R_IB row-major, body rates, [last action].
    """
    s_phi, c_phi = math.sin(s[3]), math.cos(s[3])
    s_the, c_the = math.sin(s[4]), math.cos(s[4])
    s_psi, c_psi = math.sin(s[5]), math.cos(s[5])
    g = ibuf[i, J_GOAL]
    for j in range(3):
        obs[i, j] = goals[i, g, j] - s[j]
    n = 3
    if iconf[I_TASK] == TASK_CHECKPOINT:
        nxt = min(g + 1, ibuf[i, J_GOALS] - 1)
        for j in range(3):
            obs[i, 3 + j] = goals[i, nxt, j] - s[j]
        obs[i, 6] = g / ibuf[i, J_GOALS]
        n = 7
    obs[i, n] = s[6]
    obs[i, n + 1] = s[7]
    obs[i, n + 2] = s[8]
    # R_IB of Eq. 3, row-major
    r00 = c_psi * c_the
    r11 = s_psi * s_the * s_phi + c_psi * c_phi
    r22 = c_the * c_phi
    obs[i, n + 3] = r00
    obs[i, n + 4] = c_psi * s_the * s_phi - s_psi * c_phi
    obs[i, n + 5] = c_psi * s_the * c_phi + s_psi * s_phi
    obs[i, n + 6] = s_psi * c_the
    obs[i, n + 7] = r11
    obs[i, n + 8] = s_psi * s_the * c_phi - c_psi * s_phi
    obs[i, n + 9] = -s_the
    obs[i, n + 10] = c_the * s_phi
    obs[i, n + 11] = r22
    obs[i, n + 12] = s[9]
    obs[i, n + 13] = s[10]
    obs[i, n + 14] = s[11]
    if iconf[I_LAST_ACTION] != 0:
        for j in range(4):
            obs[i, n + 15 + j] = a[j]
    return r00 + r11 + r22


@njit
def _step_one(i, fbuf, ibuf, action, model, nominal, fconf, iconf, force, goals, obs):
    for j in range(4):
        if not math.isfinite(action[i, j]):
            ibuf[i, J_CODE] = INVALID_ACTION
            return
    # out-of-range actions are clipped
    a = (
        min(max(action[i, 0], -1.0), 1.0),
        min(max(action[i, 1], -1.0), 1.0),
        min(max(action[i, 2], -1.0), 1.0),
        min(max(action[i, 3], -1.0), 1.0),
    )
    for j in range(4):
        action[i, j] = a[j]
    s0 = load_state(fbuf, i)
    w0 = (fbuf[i, B_ROTOR], fbuf[i, B_ROTOR + 1], fbuf[i, B_ROTOR + 2], fbuf[i, B_ROTOR + 3])
    pi = i if model.shape[0] > 1 else 0
    fi = i if force.shape[0] > 1 else 0
    f = (force[fi, 0], force[fi, 1], force[fi, 2])
    zero3 = (0.0, 0.0, 0.0)
    mode = iconf[I_MODE]
    h = fconf[F_H]
    drag = iconf[I_DRAG] != 0
    gyro = iconf[I_GYRO] != 0
    method = iconf[I_METHOD]
    s, w = s0, w0
    # the inner rate loop acts at every physics step; the other modes hold one command
    rates = mode == THRUST_RATES
    outer = iconf[I_SUBSTEPS] if rates else 1
    inner = 1 if rates else iconf[I_SUBSTEPS]
    cmd = w0 if rates else _command(a, nominal, mode)
    for _ in range(outer):
        if rates:
            cmd = _rate_loop_command(a, s, nominal, fconf)
        s, w = integrate(s, w, cmd, model, pi, f, zero3, drag, gyro, h, inner, method)

    # Termination ---------------------------------------------------------------------------
    c = RUNNING
    for j in range(12):
        if not math.isfinite(s[j]):
            c = NON_FINITE
    if c == NON_FINITE:  # keep the last finite state, so the observation is never NaN
        s, w = s0, w0
    store_state(fbuf, i, s)
    for j in range(4):
        fbuf[i, B_ROTOR + j] = w[j]
    if c == RUNNING:
        for j in range(3):
            if s[j] < fbuf[i, B_LO + j] or s[j] > fbuf[i, B_HI + j]:
                c = OUT_OF_BOUNDS
    if c == RUNNING and math.cos(s[3]) * math.cos(s[4]) < fconf[F_COS_TILT]:  # R_IB[2, 2]
        c = TILT

    # Goal -------------------------------------------------------------------------------------
    g = ibuf[i, J_GOAL]  # the current goal
    ex, ey, ez = goals[i, g, 0] - s[0], goals[i, g, 1] - s[1], goals[i, g, 2] - s[2]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    progress = fbuf[i, B_PREV_DIST] - dist
    reached = 0.0
    if c == RUNNING and fconf[F_REACH] > 0.0 and dist <= fconf[F_REACH]:
        reached = 1.0
        if g + 1 >= ibuf[i, J_GOALS]:
            c = SUCCESS
        else:
            g += 1
            ibuf[i, J_GOAL] = g
            ex, ey, ez = goals[i, g, 0] - s[0], goals[i, g, 1] - s[1], goals[i, g, 2] - s[2]
            dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    fbuf[i, B_PREV_DIST] = dist
    ibuf[i, J_CODE] = c

    # Observation --------------------------------------------------------------------------------
    trace = observe_into(s, goals, ibuf, i, iconf, a, obs)

    # Reward terms (weighted) -------------------------------------------------------------------
    crashed = c == OUT_OF_BOUNDS or c == TILT or c == NON_FINITE
    effort = 0.0
    for j in range(4):
        d = a[j] - fconf[F_ACTION_HOVER + j]
        effort += d * d
    wt = F_WEIGHTS
    t = B_TERMS
    fbuf[i, t + T_ALIVE] = fconf[wt + T_ALIVE]
    fbuf[i, t + T_POSITION] = -fconf[wt + T_POSITION] * dist
    fbuf[i, t + T_PROGRESS] = fconf[wt + T_PROGRESS] * progress
    fbuf[i, t + T_REACH] = fconf[wt + T_REACH] * reached
    fbuf[i, t + T_ATTITUDE] = -fconf[wt + T_ATTITUDE] * 0.5 * (3.0 - trace)  # 1 - cos(angle)
    fbuf[i, t + T_RATES] = -fconf[wt + T_RATES] * math.sqrt(s[9] * s[9] + s[10] * s[10] + s[11] * s[11])
    fbuf[i, t + T_EFFORT] = -fconf[wt + T_EFFORT] * effort
    fbuf[i, t + T_CRASH] = -fconf[wt + T_CRASH] if crashed else 0.0
    total = 0.0
    for j in range(NUM_TERMS):
        total += fbuf[i, t + j]
    fbuf[i, B_REWARD] = total


def _step_batch_py(fbuf, ibuf, action, model, nominal, fconf, iconf, force, goals, obs):
    for i in prange(fbuf.shape[0]):
        if ibuf[i, J_ACTIVE] != 0:
            _step_one(i, fbuf, ibuf, action, model, nominal, fconf, iconf, force, goals, obs)


step_batch = njit(_step_batch_py)
step_batch_parallel = njit(parallel=True)(_step_batch_py)


@njit
def observe_batch(index, fbuf, ibuf, goals, iconf, action, obs):
    """Observations of the envs in ``index`` (after a reset), without stepping."""
    for i in index:
        a = (action[i, 0], action[i, 1], action[i, 2], action[i, 3])
        observe_into(load_state(fbuf, i), goals, ibuf, i, iconf, a, obs)
