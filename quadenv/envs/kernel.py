"""The fused env step: action decoding, mixer, rate loop, motor lag, integration, observation,
reward terms and termination in one compiled call over the batch.

The batch is stepped in blocks of ``quadenv.dynamics.BLOCK`` envs, in four phases per block:
load (per env, by what its ``J_TODO`` entry asks: check and clip the action and fill a column of
the block's structure-of-arrays work array with it, the state, rotor speeds and external force,
and the vehicle's parameters where the vehicles differ, else once per call for all columns; or
start a new episode), commands (the action mappings and the mixer, several envs per instruction),
physics (:func:`quadenv.dynamics.advance_work`, the integrator of the public model API, several
envs per instruction) and finish (per env: store the state, termination, truncation, goal
switching, reward terms; then for stepped envs and new episodes alike the observation, the info
row and the outputs).

Episode starts happen in the kernel too: an env marked ``TODO_RESET`` starts an episode of the
batch's fixed course from 12 uniforms, those its own generator drew in Python or else those the
kernel draws from the generator's state (both in its row of ``draws``; :mod:`quadenv.pcg64`, the
same numbers); one marked ``TODO_BEGIN`` from a start state, flight
volume and course that Python wrote (reset options, a course drawn per episode). The kernel also
counts each episode's steps, truncates, lists the envs whose episode ended, and in a vector env's
NEXT_STEP mode marks an ended episode for its start at the next call (I_AUTORESET). So an
autoreset costs no Python per env where the generators draw nothing but start states and vehicles
(domain randomisation: 4 uniforms after the start's 12), and resets and steps share one compiled
kernel.

Both the single env and the vector env call :func:`step_blocks` (the single env is a batch of
one); a vector env of ``quadenv._threads.PARALLEL_MIN_ENVS`` envs or more calls
:func:`step_blocks_parallel`, the same code over contiguous runs of blocks on numba's threads.
The layouts of the packed arguments are named below and built by :mod:`quadenv.envs.batch`;
nothing outside those two modules indexes them.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv import pcg64
from quadenv._jit import njit, prange
from quadenv.actions import ROTOR_SPEEDS, THRUST_RATES
from quadenv.dynamics import (
    BLOCK,
    W_CMD,
    W_FORCE,
    W_ROTOR,
    W_SIZE,
    W_STATE,
    W_TORQUE,
    advance_work,
    fill_vehicle,
    row4,
    sincos_angles,
    store4,
    store_state,
    work_rotor,
    work_state,
)
from quadenv.params import IXX, IYY, IZZ, MODEL_SIZE, OMEGA_MAX, OMEGA_MIN, B, K, L, M
from quadenv.rotors import mix_one
from quadenv.tasks.terms import REWARD_TERMS, TERMINATION_REASONS

NUM_TERMS = len(REWARD_TERMS)
(T_ALIVE, T_POSITION, T_PROGRESS, T_REACH, T_ATTITUDE, T_RATES, T_EFFORT, T_CRASH,
 T_PROXIMITY, T_VELOCITY, T_APPROACH) = range(NUM_TERMS)  # fmt: skip
RUNNING, SUCCESS, OUT_OF_BOUNDS, TILT, NON_FINITE = range(len(TERMINATION_REASONS))

# Limits that keep every observation and reward finite. A step whose new state has a sum of
# magnitudes over STATE_LIMIT (or a NaN or inf) ends its episode as non_finite with the last state
# kept: no flight comes near it (its Euler angles stay where the branch-free sincos is exact,
# below 1.6e6 rad, and its float32 observation far from overflow). The envs refuse the inputs
# that would start beyond: positions (targets, courses, flight volumes) beyond POSITION_LIMIT [m],
# start speeds beyond START_SPEED_LIMIT [m/s] and body rates beyond START_RATE_LIMIT [rad/s] per
# axis, reward weights beyond WEIGHT_LIMIT.
STATE_LIMIT = 1e7
POSITION_LIMIT = 1e6
START_SPEED_LIMIT = 100.0
START_RATE_LIMIT = 100.0
WEIGHT_LIMIT = 1e6

# The kernel's work block: the integrator's rows (quadenv.dynamics), then R_IB of the new states.
K_ATTITUDE = W_SIZE  # 9, row-major
K_FINITE = K_ATTITUDE + 9  # 1: 1.0 if the step gave a finite state, else 0.0
K_ACTION = K_FINITE + 1  # 4, the clipped action
K_ENV = K_ACTION + 4  # 1: the env of the column (a float holding an index)
K_NEW = K_ENV + 1  # 1: the envs starting an episode, until the stepped columns are counted
K_SIZE = K_NEW + 1

# Float configuration vector `fconf`.
F_RATE_GAIN = 0  # 3
F_RATE_MAX = 3  # 3
F_ACTION_HOVER = 6  # 4: the action that holds hover, reference of the effort term
F_WEIGHTS = 10  # NUM_TERMS
F_H = F_WEIGHTS + NUM_TERMS  # physics step [s]
F_COS_TILT = F_H + 1  # cosine of the tilt limit
F_REACH = F_COS_TILT + 1  # reach radius [m]; 0: the goal never advances (hover)
F_PROXIMITY = F_REACH + 1  # 1 / proximity_scale^2 of the proximity reward term [1/m^2]
F_NOMINAL = F_PROXIMITY + 1  # MODEL_SIZE: the nominal parameters, what the flight controller knows
# the episode start of TODO_RESET: state = centre + half * (2 u - 1) for uniform draws u
F_TRUE = F_NOMINAL + MODEL_SIZE  # MODEL_SIZE: the simulated vehicle of every env (I_VEHICLES 0)
F_CENTER = F_TRUE + MODEL_SIZE  # 12
F_HALF = F_CENTER + 12  # 12
F_HOVER_OMEGA = F_HALF + 12  # the rotor speed every episode starts at [rad/s]
F_LO = F_HOVER_OMEGA + 1  # 3, flight volume of the fixed course, lower corner [m]
F_HI = F_LO + 3  # 3, upper corner [m]
# 4: the domain randomisation's fractions of mass, inertia, k and b (quadenv.disturbances), with
# which an episode start in the kernel draws its vehicle (where any is above 0)
F_RANGES = F_HI + 3
F_COURSE = F_RANGES + 4  # 3 per goal (iconf[I_COURSE] of them): the fixed course; fconf ends there

# Integer configuration vector `iconf`.
I_MODE, I_SUBSTEPS, I_METHOD, I_TASK, I_DRAG, I_GYRO, I_LAST_ACTION, I_COURSE = range(8)
# I_COURSE: goals of the fixed course (0: none; every episode start is TODO_BEGIN)
I_MAX_STEPS = 8  # steps after which an episode is truncated (0: never)
I_AUTORESET = 9  # what the kernel does with an env whose episode ended (AUTORESET_*)
I_VEHICLES = 10  # 1: each env's vehicle is its own (B_MODEL); 0: every env's is F_TRUE
I_SIZE = 11
# I_AUTORESET: nothing (the single env; a vector env in SAME_STEP mode); mark it TODO_DRAW for
# Python to draw its next start (NEXT_STEP); or, where its generator draws start states only and
# its state is in its row of `draws`, mark it TODO_RESET: the next call draws the start (NEXT_STEP).
AUTORESET_NONE, AUTORESET_PYTHON, AUTORESET_KERNEL = range(3)
TASK_HOVER, TASK_CHECKPOINT = 0, 1

# Per-env float row `fbuf` (N, FBUF_SIZE): everything an env carries from step to step.
B_STATE = 0  # 12, the physical state (layout of quadenv.conventions)
B_ROTOR = 12  # 4, actual rotor speeds [rad/s] (differ from the command under motor lag)
B_PREV_DIST = 16  # distance to the current goal after the last step [m]
B_LO = 17  # 3, flight volume, lower corner [m]
B_HI = 20  # 3, flight volume, upper corner [m]
B_FORCE = 23  # 3, external force on the vehicle [N, inertial] (wind)
# MODEL_SIZE, the simulated vehicle's parameters (MODEL_FIELDS order); a step reads them only
# where the vehicles differ (I_VEHICLES), else the batch's (F_TRUE)
B_MODEL = B_FORCE + 3
FBUF_SIZE = B_MODEL + MODEL_SIZE
# Per-env row of `draws` (N, DRAW_SIZE), uint64, kept apart from fbuf (which a step reads and
# writes): the state of the env's generator where the kernel draws its starts (J_RNG; the layout
# of quadenv.pcg64), then the 12 uniforms of its next start where Python drew them (J_DRAWN), each
# as the integer k of its value k * 2^-53 (what a PCG64 double is made of: exact both ways).
D_UNIFORMS = pcg64.ROW
DRAW_SIZE = D_UNIFORMS + 12

# Rows of a step's outputs `out` (OUT_SIZE, N): per env its reward; its termination code if the
# step terminated its episode, else 0.0 (RUNNING); the flags, as bytes (the row's first N bytes
# are the terminated flags, 1 or 0, the next N the truncated ones: bool arrays the vector env
# hands out as views); the indices of the envs whose episode the step ended (terminated or
# truncated), first to last, and their termination codes (RUNNING where truncated), as many as
# the kernel returns (the rest of these two rows is undefined).
O_REWARD, O_CODE, O_FLAGS, O_ENDED, O_ENDED_CODE = range(5)
OUT_SIZE = 5

# Per-env row of a step's info arrays `info` (N, INFO_SIZE), written by the step: what the info
# dicts report.
INFO_STATE = 0  # 12
INFO_ROTOR = 12  # 4
INFO_TERMS = 16  # NUM_TERMS
INFO_SIZE = INFO_TERMS + NUM_TERMS

# Per-env integer row `ibuf` (N, IBUF_SIZE).
J_GOAL = 0  # index of the current goal
J_GOALS = 1  # number of goals
J_CODE = 2  # termination code of the last step (TERMINATION_REASONS; INVALID_ACTION)
J_TODO = 3  # what the next kernel call does with the env (TODO_*)
J_DRAWN = 4  # 1: the env's row of `draws` holds its next start, unused (else 0)
J_ELAPSED = 5  # steps of the episode so far
J_RNG = 6  # 1: the state of the env's generator is in its row of `draws` (else Python's generator)
IBUF_SIZE = 7
INVALID_ACTION = -1  # a non-finite action: the env was left unchanged
# J_TODO: leave the env alone (nothing written); step it; start an episode of the fixed course
# from its draws (J_DRAWN) or else from its generator's state (J_RNG); start the episode Python
# wrote (state, flight volume, course). A started episode is observed, and the next call steps it.
# TODO_DRAW: the episode ended and Python has to draw the next start before the next call
# (written by the kernel under I_AUTORESET only).
TODO_SKIP, TODO_STEP, TODO_RESET, TODO_BEGIN, TODO_DRAW = range(5)


@njit(inline="always")
def _nominal(fconf):
    """The nominal parameters in fconf, as a tuple in MODEL_FIELDS order."""
    p = F_NOMINAL
    return (
        fconf[p], fconf[p + 1], fconf[p + 2], fconf[p + 3], fconf[p + 4], fconf[p + 5],
        fconf[p + 6], fconf[p + 7], fconf[p + 8], fconf[p + 9], fconf[p + 10], fconf[p + 11],
        fconf[p + 12], fconf[p + 13], fconf[p + 14],
    )  # fmt: skip


@njit(inline="always")
def _thrust(a0, nom):
    """Collective thrust of a normalised action a_0 (quadenv.actions)."""
    # squares written as products: numba compiles ``x ** 2`` to a call it cannot vectorise
    t_min = 4.0 * nom[K] * (nom[OMEGA_MIN] * nom[OMEGA_MIN])
    t_max = 4.0 * nom[K] * (nom[OMEGA_MAX] * nom[OMEGA_MAX])
    return t_min + 0.5 * (a0 + 1.0) * (t_max - t_min)


@njit(inline="always")
def _rate_loop_wrench(a, s, nom, gain, rate_max):
    """Thrust and torques of the inner rate loop: tau = I K (nu_c - nu) + nu x I nu (RateLoop)."""
    p, q, r = s[9], s[10], s[11]
    ixx, iyy, izz = nom[IXX], nom[IYY], nom[IZZ]
    tx = ixx * gain[0] * (a[1] * rate_max[0] - p) + (izz - iyy) * q * r
    ty = iyy * gain[1] * (a[2] * rate_max[1] - q) + (ixx - izz) * p * r
    tz = izz * gain[2] * (a[3] * rate_max[2] - r) + (iyy - ixx) * p * q
    return _thrust(a[0], nom), tx, ty, tz


@njit(inline="always")
def _rotor_speeds_command(a, nom):
    """Rotor command of the ``rotor_speeds`` mapping (quadenv.actions)."""
    lo, hi = nom[OMEGA_MIN], nom[OMEGA_MAX]
    return (
        lo + 0.5 * (a[0] + 1.0) * (hi - lo),
        lo + 0.5 * (a[1] + 1.0) * (hi - lo),
        lo + 0.5 * (a[2] + 1.0) * (hi - lo),
        lo + 0.5 * (a[3] + 1.0) * (hi - lo),
    )


@njit(inline="always")
def _thrust_torque_wrench(a, nom):
    """Thrust and torques of the ``thrust_torque`` mapping (quadenv.actions)."""
    lo, hi = nom[OMEGA_MIN], nom[OMEGA_MAX]
    k, l, b = nom[K], nom[L], nom[B]
    span = hi * hi - lo * lo
    return _thrust(a[0], nom), a[1] * l * k * span, a[2] * l * k * span, a[3] * 2.0 * b * span


@njit(inline="always")
def _attitude(sc):
    """R_IB of Eq. 3 (a 9-tuple, row-major) from the sines and cosines of the Euler angles."""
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
def _write_observation(obs, i, s, R, goal, nxt, progress, a, task, last_action):
    """Env i's observation into obs[i] (float32). Layout (names in
    quadenv.envs.batch.observation_layout): goal error, [next goal error, progress], velocity,
    R_IB row-major, body rates, [last action]."""
    for j in range(3):
        obs[i, j] = goal[j] - s[j]
    n = 3
    if task == TASK_CHECKPOINT:
        for j in range(3):
            obs[i, 3 + j] = nxt[j] - s[j]
        obs[i, 6] = progress
        n = 7
    for j in range(3):
        obs[i, n + j] = s[6 + j]
    for j in range(9):
        obs[i, n + 3 + j] = R[j]
    for j in range(3):
        obs[i, n + 12 + j] = s[9 + j]
    if last_action:
        for j in range(4):
            obs[i, n + 15 + j] = a[j]


@njit(inline="always")
def _outcome(s, R, lo, hi, cos_tilt, goal, prev_dist, reach, is_last):
    """Termination code, distance to the goal, progress and whether the goal was reached."""
    c = RUNNING
    for j in range(3):
        if s[j] < lo[j] or s[j] > hi[j]:
            c = OUT_OF_BOUNDS
    if c == RUNNING and R[8] < cos_tilt:  # R_IB[2, 2] = cos(tilt)
        c = TILT
    ex, ey, ez = goal[0] - s[0], goal[1] - s[1], goal[2] - s[2]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    reached = c == RUNNING and reach > 0.0 and dist <= reach
    if reached and is_last:
        c = SUCCESS
    return c, dist, prev_dist - dist, reached


@njit(inline="always")
def _proximity(dist, inv_scale2):
    """1 / (1 + (d / proximity_scale)^2)."""
    return 1.0 / (1.0 + (dist * dist) * inv_scale2)


@njit(inline="always")
def _terms(weights, inv_scale2, dist, progress, approach, reached, R, s, a, a_hover, crashed):
    """The weighted reward terms (a tuple in REWARD_TERMS order)."""
    effort = 0.0
    for j in range(4):
        d = a[j] - a_hover[j]
        effort += d * d
    return (
        weights[T_ALIVE],
        -weights[T_POSITION] * dist,
        weights[T_PROGRESS] * progress,
        weights[T_REACH] * (1.0 if reached else 0.0),
        -weights[T_ATTITUDE] * 0.5 * (3.0 - (R[0] + R[4] + R[8])),  # 1 - cos(rotation angle)
        -weights[T_RATES] * math.sqrt(s[9] * s[9] + s[10] * s[10] + s[11] * s[11]),
        -weights[T_EFFORT] * effort,
        -weights[T_CRASH] if crashed else 0.0,
        weights[T_PROXIMITY] * _proximity(dist, inv_scale2),
        -weights[T_VELOCITY] * math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8]),
        weights[T_APPROACH] * approach,
    )


@njit(inline="always")
def _goal(goals, i, g):
    return (goals[i, g, 0], goals[i, g, 1], goals[i, g, 2])


@njit(inline="always")
def _draw_vehicle(i, fbuf, fconf, draws):
    """Env i's randomised vehicle from its generator's state: the nominal vehicle's mass, inertia,
    k and b times 1 + U(-1, 1) times their fractions, the numbers of ``QuadBatch._draw_model``
    (``Generator.uniform(-1, 1)`` is ``-1 + 2 u`` for the generator's next double u)."""
    f_m = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[F_RANGES]
    f_i = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[F_RANGES + 1]
    f_k = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[F_RANGES + 2]
    f_b = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[F_RANGES + 3]
    for p in range(MODEL_SIZE):
        fbuf[i, B_MODEL + p] = fconf[F_TRUE + p]
    fbuf[i, B_MODEL + M] = fconf[F_TRUE + M] * (1.0 + f_m)
    fbuf[i, B_MODEL + IXX] = fconf[F_TRUE + IXX] * (1.0 + f_i)
    fbuf[i, B_MODEL + IYY] = fconf[F_TRUE + IYY] * (1.0 + f_i)
    fbuf[i, B_MODEL + IZZ] = fconf[F_TRUE + IZZ] * (1.0 + f_i)
    fbuf[i, B_MODEL + K] = fconf[F_TRUE + K] * (1.0 + f_k)
    fbuf[i, B_MODEL + B] = fconf[F_TRUE + B] * (1.0 + f_b)


@njit(inline="always")
def _start_episode(i, todo, fbuf, ibuf, fconf, iconf, goals, draws):
    """Env i's new episode: the fixed course from its draws, or else from 12 uniforms drawn from
    its generator's state (TODO_RESET; then also its vehicle where the vehicles are randomised),
    or the state, flight volume and course already in its rows (TODO_BEGIN). The rotors spin at
    hover speed; the finish phase observes the episode with the hover action as its last action
    and no reward terms yet."""
    if todo == TODO_RESET:
        drawn = ibuf[i, J_DRAWN] != 0
        ibuf[i, J_DRAWN] = 0
        for j in range(12):
            if drawn:
                u_j = float(draws[i, D_UNIFORMS + j]) * pcg64.UNIT
            else:
                u_j = pcg64.next_double(draws, i)
            fbuf[i, B_STATE + j] = fconf[F_CENTER + j] + fconf[F_HALF + j] * (2.0 * u_j - 1.0)
        randomised = (fconf[F_RANGES] + fconf[F_RANGES + 1] + fconf[F_RANGES + 2]
                      + fconf[F_RANGES + 3]) > 0.0  # fmt: skip
        if randomised and not drawn:  # the vehicle: 4 uniforms, after the state
            _draw_vehicle(i, fbuf, fconf, draws)
        for j in range(3):
            fbuf[i, B_LO + j] = fconf[F_LO + j]
            fbuf[i, B_HI + j] = fconf[F_HI + j]
        count = iconf[I_COURSE]
        for g in range(count):
            for j in range(3):
                goals[i, g, j] = fconf[F_COURSE + 3 * g + j]
        ibuf[i, J_GOALS] = count
    for j in range(4):
        fbuf[i, B_ROTOR + j] = fconf[F_HOVER_OMEGA]
    d2 = 0.0
    for j in range(3):
        d = fbuf[i, B_STATE + j] - goals[i, 0, j]
        d2 += d * d
    fbuf[i, B_PREV_DIST] = math.sqrt(d2)
    ibuf[i, J_GOAL] = 0
    ibuf[i, J_CODE] = RUNNING
    ibuf[i, J_TODO] = TODO_STEP
    ibuf[i, J_ELAPSED] = 0


@njit(nogil=True)
def _rate_commands(work, m, fconf):
    """The rate loop's rotor commands for the states of the work block (thrust_rates mode):
    one vectorised pass."""
    nom = _nominal(fconf)
    gain = (fconf[F_RATE_GAIN], fconf[F_RATE_GAIN + 1], fconf[F_RATE_GAIN + 2])
    rate_max = (fconf[F_RATE_MAX], fconf[F_RATE_MAX + 1], fconf[F_RATE_MAX + 2])
    for c in range(m):
        wrench = _rate_loop_wrench(row4(work, K_ACTION, c), work_state(work, c), nom, gain, rate_max)
        store4(work, W_CMD, c, wrench)
    _mix_rows(work, m, fconf)


@njit(nogil=True)
def _mix_rows(work, m, fconf):
    """The mixer (Eq. 24 with its saturation policy) over the first m columns of a work block,
    in place: the command rows hold thrust and torques before, rotor speeds after. One vectorised
    pass, and the one place the kernel compiles the mixer."""
    nom = _nominal(fconf)
    for c in range(m):
        wrench = row4(work, W_CMD, c)
        w, _ = mix_one(wrench[0], wrench[1], wrench[2], wrench[3], nom)
        store4(work, W_CMD, c, w)


@njit(nogil=True)
def _attitudes(work, m):
    """R_IB of the states of the first m columns of a work block, into its attitude rows: one
    vectorised pass (the sines and cosines are branch-free)."""
    n = BLOCK
    for c in range(m):
        R = _attitude(sincos_angles(work_state(work, c)))
        # the stores written out: a loop over a tuple's index would stop the vectoriser
        b = K_ATTITUDE * n + c
        work[b], work[b + n], work[b + 2 * n] = R[0], R[1], R[2]
        work[b + 3 * n], work[b + 4 * n], work[b + 5 * n] = R[3], R[4], R[5]
        work[b + 6 * n], work[b + 7 * n], work[b + 8 * n] = R[6], R[7], R[8]


@njit(nogil=True)
def _finish_block(work, m, total, fbuf, ibuf, fconf, iconf, goals, obs, info, out, flags,
                  listed):  # fmt: skip
    """Phase 3. A stepped column whose new state is not finite (or beyond STATE_LIMIT) gets its
    env's last state and rotor speeds back (so the observation is never NaN) and 0 in the finite
    row, else 1; R_IB of
    every column's state goes into the attitude rows (a vectorised loop). Then per stepped env:
    store the new state, termination, truncation, goal switching and reward terms, and mark an
    ended episode for its autoreset (I_AUTORESET); and per env of the block's columns, stepped or
    not: observation, info row and outputs (``out``; ``flags`` is its O_FLAGS row as bytes). The
    envs whose episode ended and their codes go into the O_ENDED rows from column ``listed`` on;
    returns ``listed`` plus their number."""
    for c in range(m):  # branch-free, one vectorised pass: NaN compares false, inf is above
        s = work_state(work, c)
        z = (abs(s[0]) + abs(s[1]) + abs(s[2]) + abs(s[3]) + abs(s[4]) + abs(s[5]) + abs(s[6])
             + abs(s[7]) + abs(s[8]) + abs(s[9]) + abs(s[10]) + abs(s[11]))  # fmt: skip
        work[K_FINITE * BLOCK + c] = 1.0 if z <= STATE_LIMIT else 0.0
    for c in range(m):
        if work[K_FINITE * BLOCK + c] == 0.0:
            i = _env(work, c)
            for j in range(12):
                work[(W_STATE + j) * BLOCK + c] = fbuf[i, B_STATE + j]
            for j in range(4):
                work[(W_ROTOR + j) * BLOCK + c] = fbuf[i, B_ROTOR + j]
    _attitudes(work, total)
    a_hover = (fconf[F_ACTION_HOVER], fconf[F_ACTION_HOVER + 1], fconf[F_ACTION_HOVER + 2],
               fconf[F_ACTION_HOVER + 3])  # fmt: skip
    weights = (fconf[F_WEIGHTS], fconf[F_WEIGHTS + 1], fconf[F_WEIGHTS + 2], fconf[F_WEIGHTS + 3],
               fconf[F_WEIGHTS + 4], fconf[F_WEIGHTS + 5], fconf[F_WEIGHTS + 6],
               fconf[F_WEIGHTS + 7], fconf[F_WEIGHTS + 8], fconf[F_WEIGHTS + 9],
               fconf[F_WEIGHTS + 10])  # fmt: skip
    cos_tilt, reach, inv_scale2 = fconf[F_COS_TILT], fconf[F_REACH], fconf[F_PROXIMITY]
    task, last_action = iconf[I_TASK], iconf[I_LAST_ACTION] != 0
    max_steps, autoreset = iconf[I_MAX_STEPS], iconf[I_AUTORESET]
    n = fbuf.shape[0]
    for c in range(total):
        i = _env(work, c)
        s = work_state(work, c)  # the new state, the last one if the new one is not finite, or
        w = work_rotor(work, c)  # the present one of an env not stepped
        R = _work_attitude(work, c)
        a = row4(work, K_ACTION, c) if c < m else a_hover
        g, count = ibuf[i, J_GOAL], ibuf[i, J_GOALS]
        terminated = truncated = False  # a new episode's: no reward terms yet
        terms = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if c < m:
            store_state(fbuf, i, s)
            for j in range(4):
                fbuf[i, B_ROTOR + j] = w[j]
            lo = (fbuf[i, B_LO], fbuf[i, B_LO + 1], fbuf[i, B_LO + 2])
            hi = (fbuf[i, B_HI], fbuf[i, B_HI + 1], fbuf[i, B_HI + 2])
            goal, last = _goal(goals, i, g), g + 1 >= count
            prev_dist = fbuf[i, B_PREV_DIST]
            code, dist, progress, reached = _outcome(
                s, R, lo, hi, cos_tilt, goal, prev_dist, reach, last
            )
            # to the goal of the step's start, as progress
            approach = _proximity(dist, inv_scale2) - _proximity(prev_dist, inv_scale2)
            if work[K_FINITE * BLOCK + c] == 0.0:
                code = NON_FINITE
                reached = False
            if reached and code == RUNNING:  # on to the next checkpoint
                g += 1
                ibuf[i, J_GOAL] = g
                goal = _goal(goals, i, g)
                ex, ey, ez = goal[0] - s[0], goal[1] - s[1], goal[2] - s[2]
                dist = math.sqrt(ex * ex + ey * ey + ez * ez)
            fbuf[i, B_PREV_DIST] = dist
            ibuf[i, J_CODE] = code
            crashed = code == OUT_OF_BOUNDS or code == TILT or code == NON_FINITE
            terms = _terms(weights, inv_scale2, dist, progress, approach, reached, R, s, a, a_hover,
                           crashed)  # fmt: skip
            elapsed = ibuf[i, J_ELAPSED] + 1
            ibuf[i, J_ELAPSED] = elapsed
            terminated = code != RUNNING
            # the time limit as gymnasium's TimeLimit sets it: on the last step, terminated or not
            truncated = max_steps > 0 and elapsed >= max_steps
            if terminated or truncated:
                out[O_ENDED, listed] = i
                out[O_ENDED_CODE, listed] = code
                listed += 1
                if autoreset == AUTORESET_KERNEL:
                    ibuf[i, J_TODO] = TODO_RESET
                elif autoreset == AUTORESET_PYTHON:
                    ibuf[i, J_TODO] = TODO_DRAW
        reward = 0.0
        for j in range(NUM_TERMS):
            info[i, INFO_TERMS + j] = terms[j]
            reward += terms[j]
        out[O_REWARD, i] = reward
        out[O_CODE, i] = ibuf[i, J_CODE] if terminated else RUNNING
        flags[i] = terminated
        flags[n + i] = truncated
        for j in range(12):
            info[i, INFO_STATE + j] = s[j]
        for j in range(4):
            info[i, INFO_ROTOR + j] = w[j]
        _write_observation(obs, i, s, R, _goal(goals, i, g), _goal(goals, i, min(g + 1, count - 1)),
                           g / count, a, task, last_action)  # fmt: skip
    return listed


@njit(inline="always")
def _env(work, c):
    return int(work[K_ENV * BLOCK + c])


@njit(inline="always")
def _work_attitude(work, c):
    b, n = K_ATTITUDE * BLOCK + c, BLOCK
    return (work[b], work[b + n], work[b + 2 * n], work[b + 3 * n], work[b + 4 * n],
            work[b + 5 * n], work[b + 6 * n], work[b + 7 * n], work[b + 8 * n])  # fmt: skip


@njit(nogil=True)
def actions_finite(action):
    """Whether every entry of a C-contiguous float array is finite: one branch-free pass, which
    vectorises (a vector env's check of its caller's actions, without numpy's temporaries)."""
    flat = action.reshape(action.size)
    ok = True
    for k in range(flat.size):
        ok &= math.isfinite(flat[k])
    return ok


@njit(inline="always")
def num_blocks(n):
    """Blocks of BLOCK envs that cover n envs."""
    return (n + BLOCK - 1) // BLOCK


@njit(nogil=True)
def _load_block(start, stop, fbuf, ibuf, action, fconf, iconf, goals, draws, work):
    """Phase 1 of a block of envs start..stop-1. Each env to step: check and clip its
    action and fill a column of the work block (all but the rotor command). Each env to start
    an episode: write the episode. An env whose action is not finite gets the code
    INVALID_ACTION and nothing else. Returns (m, total): the m stepped envs hold columns
    0..m-1, the new episodes columns m..total-1 with their states; the K_ENV row maps columns
    to envs."""
    h = fconf[F_H]
    per_env = iconf[I_VEHICLES] != 0  # else step_blocks wrote the batch's vehicle once per call
    m = 0
    k = 0  # new episodes, kept in the K_NEW row until m is known
    for i in range(start, stop):
        todo = ibuf[i, J_TODO]
        if todo == TODO_SKIP:
            continue
        if todo != TODO_STEP:
            _start_episode(i, todo, fbuf, ibuf, fconf, iconf, goals, draws)
            work[K_NEW * BLOCK + k] = i
            k += 1
            continue
        # float32 or float64 actions, as float64 (a vector env passes its caller's array)
        a = (float(action[i, 0]), float(action[i, 1]), float(action[i, 2]), float(action[i, 3]))
        if not (math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])
                and math.isfinite(a[3])):  # fmt: skip
            ibuf[i, J_CODE] = INVALID_ACTION  # nothing else is written
            continue
        # out-of-range actions are clipped
        a = (min(max(a[0], -1.0), 1.0), min(max(a[1], -1.0), 1.0), min(max(a[2], -1.0), 1.0),
             min(max(a[3], -1.0), 1.0))  # fmt: skip
        store4(work, K_ACTION, m, a)
        # state, rotors and force; the command is written by the mode's phase before the physics,
        # the torque rows (zero) by step_blocks
        for j in range(12):
            work[(W_STATE + j) * BLOCK + m] = fbuf[i, B_STATE + j]
        for j in range(4):
            work[(W_ROTOR + j) * BLOCK + m] = fbuf[i, B_ROTOR + j]
        for j in range(3):
            work[(W_FORCE + j) * BLOCK + m] = fbuf[i, B_FORCE + j]
        if per_env:
            fill_vehicle(work, m, fbuf, i, B_MODEL, h)
        work[K_ENV * BLOCK + m] = i
        m += 1
    for q in range(k):  # after the stepped columns (the physics only touches those)
        c, i = m + q, int(work[K_NEW * BLOCK + q])
        work[K_ENV * BLOCK + c] = i
        for j in range(12):
            work[(W_STATE + j) * BLOCK + c] = fbuf[i, B_STATE + j]
        for j in range(4):
            work[(W_ROTOR + j) * BLOCK + c] = fbuf[i, B_ROTOR + j]
    return m, m + k


@njit(inline="always")
def _commands(work, m, fconf, mode):
    """Rotor commands of the first m columns from their actions: the ``rotor_speeds`` mapping or
    the mixer (``thrust_torque``), one vectorised pass; ``thrust_rates`` writes its own at each
    physics step (:func:`_rate_commands`)."""
    if mode == THRUST_RATES:
        return
    nom = _nominal(fconf)
    speeds = mode == ROTOR_SPEEDS
    for c in range(m):
        a = row4(work, K_ACTION, c)
        cmd = _rotor_speeds_command(a, nom) if speeds else _thrust_torque_wrench(a, nom)
        store4(work, W_CMD, c, cmd)
    if not speeds:
        _mix_rows(work, m, fconf)


@njit(nogil=True)
def step_blocks(first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, info, out,
                work):  # fmt: skip
    """One control period of the envs of blocks first..last-1 (BLOCK envs each; the last block
    of the batch may be shorter), each env as its ``J_TODO`` entry says: the one-thread kernel.
    ``work`` is the call's scratch, one work block (K_SIZE * BLOCK). Returns the number of envs
    whose episode ended, which it lists with their codes in the O_ENDED rows of ``out`` from
    column ``first * BLOCK`` on."""
    n, mode = fbuf.shape[0], iconf[I_MODE]
    substeps, method = iconf[I_SUBSTEPS], iconf[I_METHOD]
    drag, gyro, h = iconf[I_DRAG] != 0, iconf[I_GYRO] != 0, fconf[F_H]
    rates = mode == THRUST_RATES
    # thrust_rates runs its rate loop at every physics step; the other modes hold one command
    outer, inner = (substeps, 1) if rates else (1, substeps)
    if iconf[I_VEHICLES] == 0:  # every env flies the same vehicle: its rows once for all blocks
        vehicle = fconf.reshape((1, fconf.shape[0]))
        for c in range(min(BLOCK, n)):
            fill_vehicle(work, c, vehicle, 0, F_TRUE, h)
    for j in range(3):  # no external torque (the torque rows are the physics' input)
        for c in range(min(BLOCK, n)):
            work[(W_TORQUE + j) * BLOCK + c] = 0.0
    listed = first * BLOCK  # where the next ended env goes in the O_ENDED rows
    flags = out[O_FLAGS].view(np.uint8)
    for block in range(first, last):
        start = block * BLOCK
        m, total = _load_block(start, min(start + BLOCK, n), fbuf, ibuf, action, fconf, iconf,
                               goals, draws, work)  # fmt: skip
        _commands(work, m, fconf, mode)
        for _ in range(outer):  # the physics of the whole block, several envs per instruction
            if rates:
                _rate_commands(work, m, fconf)
            advance_work(work, m, h, inner, method, drag, gyro)
        listed = _finish_block(work, m, total, fbuf, ibuf, fconf, iconf, goals, obs, info, out,
                               flags, listed)  # fmt: skip
    return listed - first * BLOCK


@njit(nogil=True, parallel=True)
def step_blocks_parallel(parts, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, info, out,
                         work):  # fmt: skip
    """:func:`step_blocks` over all blocks, cut into ``parts`` contiguous runs run by numba's
    threads, each with its own scratch work block (``work``: parts, K_SIZE * BLOCK); then the
    envs whose episode ended are moved to the front of the O_ENDED rows, in order."""
    blocks = num_blocks(fbuf.shape[0])
    counts = np.empty(parts, dtype=np.int64)
    for part in prange(parts):
        counts[part] = step_blocks(part * blocks // parts, (part + 1) * blocks // parts, fbuf, ibuf,
                                   action, fconf, iconf, goals, draws, obs, info, out,
                                   work[part])  # fmt: skip
    listed = 0
    for part in range(parts):
        first = part * blocks // parts * BLOCK
        for k in range(counts[part]):
            out[O_ENDED, listed] = out[O_ENDED, first + k]
            out[O_ENDED_CODE, listed] = out[O_ENDED_CODE, first + k]
            listed += 1
    return listed
