"""The fused env step: action decoding, mixer, rate loop, motor lag, integration, the task's
observation, reward terms and termination, and every random draw, in one compiled call over the
batch.

The step is assembled per task (:func:`assemble`): its task-independent part is written here
once, as templates, and the four compiled functions of a task
(:class:`quadenv.tasks.base.TaskKernel`) are bound into a copy of them, so that the task's code
is inlined into the batch loops and nothing here branches on which task it runs. Each task's
step is compiled on first use and cached on disk, per task; the shipped tasks' are built at
install (:mod:`quadenv._aot`).

The batch is stepped in blocks of ``quadenv.sim.dynamics.BLOCK`` envs, in four phases per block:
load (per env, by what its ``todo`` entry asks: check and clip the action and fill a column of
the block's structure-of-arrays work array with it, the state, rotor speeds and external force,
and the vehicle's parameters where the vehicles differ, else once per call for all columns; or
start a new episode), commands (the action mappings and the mixer, several envs per
instruction), physics (:func:`quadenv.sim.dynamics.advance_work`, the integrator of the public
model API, several envs per instruction) and finish (per env: store the state, the flight-safety
termination, the task's goal logic, termination and reward terms (``evaluate``), truncation;
then for stepped envs and new episodes alike the task's observation (``observe``, of the state
of d steps ago under observation delay), the observation noise, the info row and the outputs).
Under action latency the load phase flies the action given d steps ago and queues the given one,
which the task's reward and the ``last_action`` observation (and the action history) see. The
error integral (``error_integral``) sums the goal error as observed, after its delay and noise.

Every random number comes from the env's own generator, whose state is the env's row of
``draws`` (:mod:`quadenv.sim.pcg64`: numpy's PCG64, the numbers numpy's Generator gives from that
state): an episode's course where the task draws one, its start state, its vehicle under domain
randomisation and its first gust; each step's gust and observation noise. Episode starts happen
here too: an env marked ``TODO_RESET`` starts an episode drawn wholly from its generator; one
marked ``TODO_GIVEN_COURSE`` or ``TODO_GIVEN_STATE`` from what Python wrote for a reset option
(:mod:`quadenv.sim.rows`). The step also counts each episode's steps, truncates, lists the envs
whose episode ended, and in a vector env's NEXT_STEP mode marks an ended episode for its start at
the next call, so that an autoreset costs no Python per env.

Both the single env and the vector env call a task's ``step_blocks`` (the single env is a batch
of one); a vector env of ``quadenv._threads.PARALLEL_MIN_ENVS`` envs or more calls its
``step_blocks_parallel``, the same code over contiguous runs of blocks on numba's threads. The
packed arguments' layouts are :mod:`quadenv.sim.rows`.
"""

from __future__ import annotations

import math
import types
from collections import namedtuple

import numpy as np

from quadenv._jit import njit, prange
from quadenv.sim import pcg64
from quadenv.sim.actions import ROTOR_SPEEDS, THRUST_RATES
from quadenv.sim.blocks import BODY_SIZE, IMU_SIZE, nominal_params, observe_imu, start_value
from quadenv.sim.conventions import RATES_START, STATE_SIZE
from quadenv.sim.dynamics import (
    BLOCK,
    W,
    advance_work,
    fill_vehicle,
    quaternion_from_rotation,
    rotation_from_sincos,
    row4,
    sincos_angles,
    store4,
    store_state,
    work_rotor,
    work_state,
)
from quadenv.sim.params import AX, IXX, IYY, IZZ, MODEL_SIZE, MOTOR_TAU, OMEGA_MAX, OMEGA_MIN
from quadenv.sim.params import B as P_B
from quadenv.sim.params import K as P_K
from quadenv.sim.params import M as P_M
from quadenv.sim.rotors import lag_factors, mix_one, thrust_from_unit, torques_from_unit
from quadenv.sim.rows import (
    CONF,
    ERROR_INTEGRAL_SIZE,
    ICONF,
    INFO,
    INFO_TERMS,
    INVALID_ACTION,
    IROW,
    NON_FINITE,
    OUT,
    OUT_OF_BOUNDS,
    QUEUE,
    ROW,
    RUNNING,
    STATE_LIMIT,
    TILT,
    TODO_GIVEN_COURSE,
    TODO_RESET,
    TODO_SKIP,
    TODO_STEP,
    WORK,
)

# ------------------------------------------------------------------------------------------------
# What the templates call (inlined, or compiled once for every task)


@njit(inline="always")
def _rate_loop_wrench(a, s, nominal, gain, rate_max):
    """Thrust and torques of the inner rate loop: tau = I K (nu_c - nu) + nu x I nu (RateLoop)."""
    p, q, r = s[RATES_START], s[RATES_START + 1], s[RATES_START + 2]
    ixx, iyy, izz = nominal[IXX], nominal[IYY], nominal[IZZ]
    tx = ixx * gain[0] * (a[1] * rate_max[0] - p) + (izz - iyy) * q * r
    ty = iyy * gain[1] * (a[2] * rate_max[1] - q) + (ixx - izz) * p * r
    tz = izz * gain[2] * (a[3] * rate_max[2] - r) + (iyy - ixx) * p * q
    return thrust_from_unit(a[0], nominal), tx, ty, tz


@njit(inline="always")
def _rotor_speeds_command(a, nominal):
    """Rotor command of the ``rotor_speeds`` mapping (quadenv.sim.actions)."""
    lo, hi = nominal[OMEGA_MIN], nominal[OMEGA_MAX]
    return (
        lo + 0.5 * (a[0] + 1.0) * (hi - lo),
        lo + 0.5 * (a[1] + 1.0) * (hi - lo),
        lo + 0.5 * (a[2] + 1.0) * (hi - lo),
        lo + 0.5 * (a[3] + 1.0) * (hi - lo),
    )


@njit(inline="always")
def _thrust_torque_wrench(a, nominal):
    """Thrust and torques of the ``thrust_torque`` mapping (quadenv.sim.actions)."""
    tx, ty, tz = torques_from_unit(a[1], a[2], a[3], nominal)
    return thrust_from_unit(a[0], nominal), tx, ty, tz


@njit(inline="always")
def _draw_vehicle(i, fbuf, fconf, iconf, draws):
    """Env i's drawn vehicle from its generator's state. Under domain randomisation the simulated
    vehicle's mass, inertia, k and b times 1 + U(-1, 1) times their fractions
    (``Generator.uniform(-1, 1)``'s numbers: ``-1 + 2 u`` for the generator's next double u);
    then, with a motor-lag range, its motor lag ``lo + (hi - lo) u``."""
    for p in range(MODEL_SIZE):
        fbuf[i, ROW.model + p] = fconf[CONF.true + p]
    ranges = CONF.ranges
    if fconf[ranges.mass] + fconf[ranges.inertia] + fconf[ranges.k] + fconf[ranges.b] > 0.0:
        f_m = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[ranges.mass]
        f_i = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[ranges.inertia]
        f_k = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[ranges.k]
        f_b = (-1.0 + 2.0 * pcg64.next_double(draws, i)) * fconf[ranges.b]
        fbuf[i, ROW.model + P_M] = fconf[CONF.true + P_M] * (1.0 + f_m)
        fbuf[i, ROW.model + IXX] = fconf[CONF.true + IXX] * (1.0 + f_i)
        fbuf[i, ROW.model + IYY] = fconf[CONF.true + IYY] * (1.0 + f_i)
        fbuf[i, ROW.model + IZZ] = fconf[CONF.true + IZZ] * (1.0 + f_i)
        fbuf[i, ROW.model + P_K] = fconf[CONF.true + P_K] * (1.0 + f_k)
        fbuf[i, ROW.model + P_B] = fconf[CONF.true + P_B] * (1.0 + f_b)
    if iconf[ICONF.motor_taus] != 0:
        lo, hi = fconf[CONF.motor_tau_range], fconf[CONF.motor_tau_range + 1]
        fbuf[i, ROW.model + MOTOR_TAU] = lo + (hi - lo) * pcg64.next_double(draws, i)
    # its lag factors, once for the episode rather than at every step
    lag = lag_factors(fbuf[i, ROW.model + MOTOR_TAU], fconf[CONF.h])
    for j in range(4):
        fbuf[i, ROW.lag + j] = lag[j]


@njit(inline="always")
def _draw_delay(i, iconf, at, draws):
    """An episode's delay from the range (lo, hi) at ``iconf[at:at + 2]``: lo where hi is lo
    (nothing drawn), else ``lo + floor((hi - lo + 1) u)``."""
    lo, hi = iconf[at], iconf[at + 1]
    if hi == lo:
        return lo
    return lo + math.floor((hi - lo + 1) * pcg64.next_double(draws, i))


SLOT = STATE_SIZE + 9  # a slot of the state queue: a state and its R_IB


@njit(inline="always")
def _start_delays(i, fbuf, ibuf, fconf, iconf, draws):
    """Env i's delays for a new episode (:func:`_draw_delay`), its action queue filled with the
    hover action (its state queue is filled where the episode is first observed,
    :func:`_fill_state_queue`)."""
    at = iconf[ICONF.queues_at]
    d = _draw_delay(i, iconf, ICONF.action_delay, draws)
    ibuf[i, IROW.action_delay] = d
    for slot in range(d):
        for j in range(4):
            fbuf[i, at + QUEUE.action_queue + 4 * slot + j] = fconf[CONF.action_hover + j]
    ibuf[i, IROW.observation_delay] = _draw_delay(i, iconf, ICONF.observation_delay, draws)


@njit(inline="always")
def _fill_state_queue(i, s, R, fbuf, ibuf, at):
    """Every slot of env i's state queue holds the start state s and its R_IB."""
    for slot in range(ibuf[i, IROW.observation_delay]):
        q = at + QUEUE.state_queue + SLOT * slot
        for j in range(STATE_SIZE):
            fbuf[i, q + j] = s[j]
        for j in range(9):
            fbuf[i, q + STATE_SIZE + j] = R[j]


@njit(inline="always")
def _delayed_action(i, a, fbuf, ibuf, at):
    """The action env i's vehicle flies at this step under action latency d: the one given d steps
    ago (the queue's slot ``elapsed % d``; the queues start at ``at`` in the row), which ``a``,
    the action given now, replaces in it."""
    d = ibuf[i, IROW.action_delay]
    if d == 0:
        return a
    q = at + QUEUE.action_queue + 4 * (ibuf[i, IROW.elapsed] % d)
    queued = (fbuf[i, q], fbuf[i, q + 1], fbuf[i, q + 2], fbuf[i, q + 3])
    fbuf[i, q], fbuf[i, q + 1], fbuf[i, q + 2], fbuf[i, q + 3] = a[0], a[1], a[2], a[3]
    return queued


@njit(inline="always")
def _delayed_state(i, s, R, elapsed, fbuf, ibuf, at):
    """The state and R_IB env i's observation sees under observation delay d, after the step that
    gave state ``s`` (attitude ``R``) at step count ``elapsed``: those of d steps ago (the queue's
    slot ``elapsed % d``; the queues start at ``at`` in the row), which ``s`` and ``R`` replace
    in it. Unchanged where d is 0."""
    d = ibuf[i, IROW.observation_delay]
    if d == 0:
        return s, R
    q = at + QUEUE.state_queue + SLOT * (elapsed % d)
    old = (
        fbuf[i, q], fbuf[i, q + 1], fbuf[i, q + 2], fbuf[i, q + 3], fbuf[i, q + 4], fbuf[i, q + 5],
        fbuf[i, q + 6], fbuf[i, q + 7], fbuf[i, q + 8], fbuf[i, q + 9], fbuf[i, q + 10],
        fbuf[i, q + 11],
    )  # fmt: skip
    r = q + STATE_SIZE
    old_R = (
        fbuf[i, r], fbuf[i, r + 1], fbuf[i, r + 2], fbuf[i, r + 3], fbuf[i, r + 4],
        fbuf[i, r + 5], fbuf[i, r + 6], fbuf[i, r + 7], fbuf[i, r + 8],
    )  # fmt: skip
    for j in range(STATE_SIZE):
        fbuf[i, q + j] = s[j]
    for j in range(9):
        fbuf[i, r + j] = R[j]
    return old, old_R


@njit(nogil=True)
def _advance_gust(i, fbuf, fconf, draws):
    """Env i's gust advanced by one control step: the Ornstein-Uhlenbeck update of
    quadenv.sim.disturbances, from the env's generator state. Not inlined: the ziggurat's code
    would crowd the batch loop."""
    decay, spread = fconf[CONF.gust_decay], fconf[CONF.gust_spread]
    for j in range(3):
        fbuf[i, ROW.gust + j] = fbuf[i, ROW.gust + j] * decay + spread * pcg64.standard_normal(draws, i)


@njit(inline="always")
def _air_force(i, fbuf, fconf, draws, gust_step):
    """Env i's air: its gust advanced where ``gust_step`` (:func:`_advance_gust`), then the force
    of the air on the vehicle, the drag of Eq. 21 on the air velocity wind + gust."""
    if gust_step:
        _advance_gust(i, fbuf, fconf, draws)
    for j in range(3):
        fbuf[i, ROW.force + j] = fbuf[i, ROW.model + AX + j] * (
            fconf[CONF.wind + j] + fbuf[i, ROW.gust + j]
        )


@njit(nogil=True)
def _draw_gust(i, fbuf, fconf, draws):
    """Env i's gust at the start of an episode, from its stationary law (3 normals)."""
    for j in range(3):
        fbuf[i, ROW.gust + j] = fconf[CONF.gust_std] * pcg64.standard_normal(draws, i)


@njit(nogil=True, _nrt=False)
def _observation_noise(obs, i, fconf, draws, mask_at, masked, size):
    """Gaussian noise on env i's observation (its first ``size`` entries: the observation the
    env hands out), one float32 normal per entry from its generator
    state, two from each 64-bit output (:func:`pcg64.normal32_pair`), times the standard
    deviation in float32 and added where the mask is 1.0 (elsewhere +0.0; ``masked``: some
    entry's is 0.0): ``Generator.standard_normal(dtype=float32)``'s numbers. Without reference
    counting (its helpers take arrays)."""
    std = np.float32(fconf[CONF.noise_std])
    # the generator's state in variables for the entry's draws (in registers: the stores to obs
    # could alias its row for all the compiler knows)
    state = (
        draws[i, pcg64.STATE_HI],
        draws[i, pcg64.STATE_LO],
        draws[i, pcg64.HAS_UINT32],
        draws[i, pcg64.UINTEGER],
    )
    inc_hi, inc_lo = draws[i, pcg64.INC_HI], draws[i, pcg64.INC_LO]
    if masked:
        state = _noise_entries(obs, i, size, std, fconf, mask_at, True, state, inc_hi, inc_lo)
    else:  # every entry: a loop that reads no mask
        state = _noise_entries(obs, i, size, std, fconf, mask_at, False, state, inc_hi, inc_lo)
    draws[i, pcg64.STATE_HI], draws[i, pcg64.STATE_LO] = state[0], state[1]
    draws[i, pcg64.HAS_UINT32], draws[i, pcg64.UINTEGER] = state[2], state[3]


@njit(inline="always")
def _noise_entries(obs, i, count, std, fconf, mask_at, masked, state, inc_hi, inc_lo):
    """:func:`_observation_noise`'s draws into env i's first ``count`` entries from the generator
    ``state``
    (state_hi, state_lo, has, buffered): returns the state after them. ``masked`` is a constant
    at each call, so that each gets a loop of its own. The indices are unsigned: no sign check."""
    high, low, has, buffered = state
    size, j, one = np.uint64(count), np.uint64(0), np.uint64(1)
    while j < size:
        if has == 0 and j + one < size:  # two entries from one output
            x, y, pair, high, low, has, buffered = pcg64.normal32_pair(high, low, inc_hi, inc_lo)
            if pair:  # (98.6 % of pairs)
                obs[i, j] += _noise_value(std, x, fconf, mask_at, j, masked)
                obs[i, j + one] += _noise_value(std, y, fconf, mask_at, j + one, masked)
                j += np.uint64(2)
                continue
        else:  # the buffered half, or the last entry
            x, high, low, has, buffered = pcg64.normal32(high, low, inc_hi, inc_lo, has, buffered)
        obs[i, j] += _noise_value(std, x, fconf, mask_at, j, masked)
        j += one
    return high, low, has, buffered


@njit(inline="always")
def _noise_value(std, x, fconf, mask_at, j, masked):
    """Entry j's noise std * x (float32); +0.0 where ``masked`` and its mask is 0.0."""
    if masked and fconf[mask_at + np.int64(j)] == 0.0:
        return np.float32(0.0)
    return std * x


@njit(nogil=True)
def _rate_commands(work, m, fconf):
    """The rate loop's rotor commands for the states of the work block (thrust_rates mode):
    one vectorised pass."""
    nominal = nominal_params(fconf)
    gain = (fconf[CONF.rate_gain], fconf[CONF.rate_gain + 1], fconf[CONF.rate_gain + 2])
    rate_max = (fconf[CONF.rate_max], fconf[CONF.rate_max + 1], fconf[CONF.rate_max + 2])
    for c in range(m):
        wrench = _rate_loop_wrench(
            row4(work, WORK.action, c), work_state(work, c), nominal, gain, rate_max
        )
        store4(work, W.command, c, wrench)
    _mix_rows(work, m, fconf)


@njit(nogil=True)
def _mix_rows(work, m, fconf):
    """The mixer (Eq. 24 with its saturation policy) over the first m columns of a work block,
    in place: the command rows hold thrust and torques before, rotor speeds after. One vectorised
    pass, and the one place the kernel compiles the mixer."""
    nominal = nominal_params(fconf)
    for c in range(m):
        wrench = row4(work, W.command, c)
        w, _ = mix_one(wrench[0], wrench[1], wrench[2], wrench[3], nominal)
        store4(work, W.command, c, w)


@njit(nogil=True)
def _attitudes(work, m):
    """R_IB of the states of the first m columns of a work block, into its attitude rows: one
    vectorised pass (the sines and cosines are branch-free)."""
    n = BLOCK
    for c in range(m):
        R = rotation_from_sincos(sincos_angles(work_state(work, c)))
        # the stores written out: a loop over a tuple's index would stop the vectoriser
        b = WORK.attitude * n + c
        work[b], work[b + n], work[b + 2 * n] = R[0], R[1], R[2]
        work[b + 3 * n], work[b + 4 * n], work[b + 5 * n] = R[3], R[4], R[5]
        work[b + 6 * n], work[b + 7 * n], work[b + 8 * n] = R[6], R[7], R[8]


@njit(nogil=True)
def _finite_rows(work, m, fbuf):
    """A stepped column whose new state is not finite (or beyond STATE_LIMIT) gets its env's last
    state and rotor speeds back (so that no observation is ever NaN) and 0 in the finite row,
    else 1."""
    for c in range(m):  # branch-free, one vectorised pass: NaN compares false, inf is above
        s = work_state(work, c)
        z = (
            abs(s[0])
            + abs(s[1])
            + abs(s[2])
            + abs(s[3])
            + abs(s[4])
            + abs(s[5])
            + abs(s[6])
            + abs(s[7])
            + abs(s[8])
            + abs(s[9])
            + abs(s[10])
            + abs(s[11])
        )
        work[WORK.finite * BLOCK + c] = 1.0 if z <= STATE_LIMIT else 0.0
    for c in range(m):
        if work[WORK.finite * BLOCK + c] == 0.0:
            i = _env(work, c)
            for j in range(STATE_SIZE):
                work[(W.state + j) * BLOCK + c] = fbuf[i, ROW.state + j]
            for j in range(4):
                work[(W.rotor + j) * BLOCK + c] = fbuf[i, ROW.rotor + j]


@njit(inline="always")
def _safety(s, R, lo, hi, cos_tilt):
    """The flight-safety termination every task shares: out of the flight volume, or tilted
    past the limit (else RUNNING)."""
    c = RUNNING
    for j in range(3):
        if s[j] < lo[j] or s[j] > hi[j]:
            c = OUT_OF_BOUNDS
    if c == RUNNING and R[8] < cos_tilt:  # R_IB[2, 2] = cos(tilt)
        c = TILT
    return c


@njit(inline="always")
def _env(work, c):
    return int(work[WORK.env * BLOCK + c])


@njit(inline="always")
def _work_attitude(work, c):
    b, n = WORK.attitude * BLOCK + c, BLOCK
    return (
        work[b],
        work[b + n],
        work[b + 2 * n],
        work[b + 3 * n],
        work[b + 4 * n],
        work[b + 5 * n],
        work[b + 6 * n],
        work[b + 7 * n],
        work[b + 8 * n],
    )


@njit(nogil=True)
def _quaternions(work, m):
    """The unit quaternion of the attitude rows of the first m columns of a work block, into its
    quaternion rows (the IMU observation): one vectorised pass, as :func:`_attitudes`."""
    for c in range(m):
        store4(work, WORK.quaternion, c, quaternion_from_rotation(_work_attitude(work, c)))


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


@njit(inline="always")
def _commands(work, m, fconf, mode):
    """Rotor commands of the first m columns from their actions: the ``rotor_speeds`` mapping or
    the mixer (``thrust_torque``), one vectorised pass; ``thrust_rates`` writes its own at each
    physics step (:func:`_rate_commands`)."""
    if mode == THRUST_RATES:
        return
    nominal = nominal_params(fconf)
    speeds = mode == ROTOR_SPEEDS
    for c in range(m):
        a = row4(work, WORK.action, c)
        cmd = _rotor_speeds_command(a, nominal) if speeds else _thrust_torque_wrench(a, nominal)
        store4(work, W.command, c, cmd)
    if not speeds:
        _mix_rows(work, m, fconf)


# ------------------------------------------------------------------------------------------------
# The per-task part: templates that :func:`assemble` compiles once per task, with the task's
# functions and sizes bound to these names (the values here are what the templates read).

task_course = task_begin = task_evaluate = task_observe = None  # the task's compiled functions
TASK_TERMS = 0  # reward terms of the task
TASK_ZERO_TERMS = ()  # a tuple of TASK_TERMS zeros: a new episode's terms
COURSE_AT = 0  # where the fixed course starts in fconf (after the task's configuration)

_TEMPLATES: dict[str, dict] = {}  # name -> the options its compiled copies get


def _template(**options):
    def record(function):
        _TEMPLATES[function.__name__] = options
        return function

    return record


@_template(inline="always")
def _start_episode(i, todo, fbuf, ibuf, fconf, iconf, goals, draws):
    """Env i's new episode, drawn from its generator in this order: its course (TODO_RESET: the
    task's ``course``, the fixed one or one it draws), its start state (12 uniforms about
    CONF.center, or about the centre Python wrote into its state for TODO_GIVEN_COURSE; none for
    TODO_GIVEN_STATE, whose state Python wrote), its vehicle where the vehicles are drawn (4
    uniforms under randomisation, 1 for a motor-lag range), its gust where gusts blow (3
    normals), its delays where they are drawn (1 uniform each), its gyro bias where it has one
    (3 normals). The rotors spin at hover speed;
    the task's ``begin`` sets its fields; the finish phase observes the episode with the hover
    action as its last action and no reward terms yet."""
    if todo == TODO_RESET:
        task_course(i, fbuf, ibuf, goals, fconf, draws, COURSE_AT, iconf[ICONF.course])
        for j in range(STATE_SIZE):
            u = pcg64.next_double(draws, i)
            fbuf[i, ROW.state + j] = start_value(fconf[CONF.center + j], fconf[CONF.half + j], u)
    elif todo == TODO_GIVEN_COURSE:
        for j in range(STATE_SIZE):
            u = pcg64.next_double(draws, i)
            fbuf[i, ROW.state + j] = start_value(fbuf[i, ROW.state + j], fconf[CONF.half + j], u)
    if iconf[ICONF.vehicles] != 0:  # the vehicle: 4 uniforms, and 1 for its motor lag
        _draw_vehicle(i, fbuf, fconf, iconf, draws)
    if iconf[ICONF.gusts] != 0:  # from the gusts' stationary law
        _draw_gust(i, fbuf, fconf, draws)
    if iconf[ICONF.wind] != 0:  # the force of the first step's air, reported by the start's info
        _air_force(i, fbuf, fconf, draws, False)
    if iconf[ICONF.action_delay + 1] + iconf[ICONF.observation_delay + 1] > 0:
        _start_delays(i, fbuf, ibuf, fconf, iconf, draws)
    else:
        ibuf[i, IROW.action_delay] = 0
        ibuf[i, IROW.observation_delay] = 0
    if iconf[ICONF.gyro_bias] != 0:  # 3 normals
        for j in range(3):
            fbuf[i, ROW.gyro_bias + j] = fconf[CONF.gyro_bias_std] * pcg64.standard_normal(draws, i)
    for j in range(4):
        fbuf[i, ROW.rotor + j] = fconf[CONF.hover_omega]
    task_begin(i, fbuf, ibuf, goals, fconf)
    ibuf[i, IROW.code] = RUNNING
    ibuf[i, IROW.todo] = TODO_STEP
    ibuf[i, IROW.elapsed] = 0


@_template(nogil=True, _nrt=False)
def _load_block(start, stop, fbuf, ibuf, action, fconf, iconf, goals, draws, work):
    """Phase 1 of a block of envs start..stop-1. Each env to step: check and clip its action and
    fill a column of the work block (all but the rotor command), its gust advanced where gusts
    blow. Each env to start an episode: write the episode. An env whose action is not finite gets
    the code INVALID_ACTION and nothing else (nothing drawn). Returns (m, total): the m stepped
    envs hold columns 0..m-1, the new episodes columns m..total-1 with their states; the WORK.env
    row maps columns to envs."""
    per_env = iconf[ICONF.vehicles] != 0  # else step_blocks wrote the batch's vehicle once per call
    wind = iconf[ICONF.wind] != 0
    ground = fconf[CONF.ground_radius] > 0.0  # the stage loop reads the floor row only then
    gusts = iconf[ICONF.gusts] != 0
    latency = iconf[ICONF.action_delay + 1] > 0
    m = 0
    k = 0  # new episodes, kept in the WORK.new row until m is known
    for i in range(start, stop):
        todo = ibuf[i, IROW.todo]
        if todo == TODO_SKIP:
            continue
        if todo != TODO_STEP:
            _start_episode(i, todo, fbuf, ibuf, fconf, iconf, goals, draws)
            work[WORK.new * BLOCK + k] = i
            k += 1
            continue
        # float32 or float64 actions, as float64 (a vector env passes its caller's array)
        a = (float(action[i, 0]), float(action[i, 1]), float(action[i, 2]), float(action[i, 3]))
        finite = math.isfinite(a[0]) and math.isfinite(a[1])
        if not (finite and math.isfinite(a[2]) and math.isfinite(a[3])):
            ibuf[i, IROW.code] = INVALID_ACTION  # nothing else is written
            continue
        # out-of-range actions are clipped
        a = (
            min(max(a[0], -1.0), 1.0),
            min(max(a[1], -1.0), 1.0),
            min(max(a[2], -1.0), 1.0),
            min(max(a[3], -1.0), 1.0),
        )
        store4(work, WORK.action, m, a)
        if wind:
            _air_force(i, fbuf, fconf, draws, gusts)
        # state, rotors and force; the command is written by the mode's phase before the physics,
        # the torque rows (zero) by step_blocks
        for j in range(STATE_SIZE):
            work[(W.state + j) * BLOCK + m] = fbuf[i, ROW.state + j]
        for j in range(4):
            work[(W.rotor + j) * BLOCK + m] = fbuf[i, ROW.rotor + j]
        for j in range(3):
            work[(W.force + j) * BLOCK + m] = fbuf[i, ROW.force + j]
        if per_env:
            lag = (fbuf[i, ROW.lag], fbuf[i, ROW.lag + 1], fbuf[i, ROW.lag + 2], fbuf[i, ROW.lag + 3])
            fill_vehicle(work, m, fbuf, i, ROW.model, lag)
        work[WORK.env * BLOCK + m] = i
        m += 1
    # the options, one pass each over the stepped columns, as in _finish_block
    if latency:  # the action given now is queued, the one given d steps ago flown
        for c in range(m):
            a = row4(work, WORK.action, c)
            store4(work, WORK.given, c, a)
            a = _delayed_action(_env(work, c), a, fbuf, ibuf, iconf[ICONF.queues_at])
            store4(work, WORK.action, c, a)
    if ground:  # the ground effect's floor
        for c in range(m):
            work[W.floor * BLOCK + c] = fbuf[_env(work, c), ROW.lo + 2]
    for q in range(k):  # after the stepped columns (the physics only touches those)
        c, i = m + q, int(work[WORK.new * BLOCK + q])
        work[WORK.env * BLOCK + c] = i
        for j in range(STATE_SIZE):
            work[(W.state + j) * BLOCK + c] = fbuf[i, ROW.state + j]
        for j in range(4):
            work[(W.rotor + j) * BLOCK + c] = fbuf[i, ROW.rotor + j]
    return m, m + k


@_template(nogil=True, _nrt=False)
def _finish_block(
    work, m, total, fbuf, ibuf, fconf, iconf, goals, draws, obs, rows, info, out, flags, listed
):
    """Phase 3. Non-finite steps are undone (:func:`_finite_rows`), R_IB of every column's state
    goes into the attitude rows (a vectorised loop). Then per stepped env: store the new state,
    the flight-safety termination, the task's goal logic, termination and reward terms, the step
    count and truncation, and mark an ended episode for its autoreset (ICONF.autoreset); per env
    of the block's columns, stepped or not, the info row, the outputs (``out``; ``flags`` is its
    OUT.flags row as bytes) and the task's observation; then over the columns, one pass per
    option that is on: the observation delay, the IMU, the gyro bias, the last action (or the
    action history), the observation noise and the error integral (``rows``: where the
    observations are written, ``obs`` itself, or with the IMU observation the wider rows they are
    made from, then copied to ``obs``). The envs whose episode ended and their codes go into the
    OUT.ended rows from column ``listed`` on; returns ``listed`` plus their number."""
    _finite_rows(work, m, fbuf)
    _attitudes(work, total)
    imu, gyro_bias = iconf[ICONF.imu] != 0, iconf[ICONF.gyro_bias] != 0
    delayed = iconf[ICONF.observation_delay + 1] > 0
    if imu and not delayed:  # the observation's attitudes, the present ones: in one pass
        _quaternions(work, total)
    a_hover = (
        fconf[CONF.action_hover],
        fconf[CONF.action_hover + 1],
        fconf[CONF.action_hover + 2],
        fconf[CONF.action_hover + 3],
    )
    cos_tilt = fconf[CONF.cos_tilt]
    actions = iconf[ICONF.last_action]  # the actions the observation ends with
    max_steps, autoreset = iconf[ICONF.max_steps], iconf[ICONF.autoreset] != 0
    wind = iconf[ICONF.wind] != 0
    noise = iconf[ICONF.noise] != 0
    mask_at, masked = iconf[ICONF.noise_at], iconf[ICONF.noise_masked] != 0
    given = WORK.given if iconf[ICONF.action_delay + 1] > 0 else WORK.action
    obs_size, noise_size = iconf[ICONF.obs_size], iconf[ICONF.noise_size]
    n = fbuf.shape[0]
    k = 0  # where the task's entries end (the same for every env)
    for c in range(total):
        i = _env(work, c)
        s = work_state(work, c)  # the new state, the last one if the new one is not finite, or
        w = work_rotor(work, c)  # the present one of an env not stepped
        R = _work_attitude(work, c)
        terminated = truncated = False  # a new episode's: no reward terms yet
        terms = TASK_ZERO_TERMS
        elapsed = ibuf[i, IROW.elapsed]
        if c < m:
            store_state(fbuf, i, s)
            for j in range(4):
                fbuf[i, ROW.rotor + j] = w[j]
            lo = (fbuf[i, ROW.lo], fbuf[i, ROW.lo + 1], fbuf[i, ROW.lo + 2])
            hi = (fbuf[i, ROW.hi], fbuf[i, ROW.hi + 1], fbuf[i, ROW.hi + 2])
            code = _safety(s, R, lo, hi, cos_tilt)
            if work[WORK.finite * BLOCK + c] == 0.0:
                code = NON_FINITE
            elapsed += 1
            a = row4(work, given, c)  # the action as given
            code, terms = task_evaluate(i, s, R, a, code, elapsed, fbuf, ibuf, goals, fconf)
            ibuf[i, IROW.code] = code
            ibuf[i, IROW.elapsed] = elapsed
            terminated = code != RUNNING
            # the time limit as gymnasium's TimeLimit sets it: on the last step, terminated or not
            truncated = max_steps > 0 and elapsed >= max_steps
            if terminated or truncated:
                out[OUT.ended, listed] = i
                out[OUT.ended_code, listed] = code
                listed += 1
                if autoreset:
                    ibuf[i, IROW.todo] = TODO_RESET
        reward = 0.0
        for j in range(TASK_TERMS):
            info[i, INFO_TERMS + j] = terms[j]
            reward += terms[j]
        out[OUT.reward, i] = reward
        out[OUT.code, i] = ibuf[i, IROW.code] if terminated else RUNNING
        flags[i] = terminated
        flags[n + i] = truncated
        for j in range(STATE_SIZE):
            info[i, INFO.state + j] = s[j]
        for j in range(4):
            info[i, INFO.rotor + j] = w[j]
        if wind:
            for j in range(3):
                info[i, INFO.force + j] = fbuf[i, ROW.force + j]
        if not delayed:  # the task's entries, of the present state
            k = task_observe(rows, i, s, R, elapsed, fbuf, ibuf, goals, fconf)
    # The observation's options, one pass each over the block's columns: the loop above holds
    # none of them (with them in it, the one-thread step of an env that uses none took 3 % more
    # instructions, callgrind). The task's entries go into the observation itself, or under
    # observation_mode="imu" into the wider rows it is made from: the task writes its body
    # entries, which become the IMU's.
    if delayed:  # the state of d steps ago and its attitude; a new episode fills the queue
        for c in range(total):
            i = _env(work, c)
            s = work_state(work, c)
            R = _work_attitude(work, c)
            if c < m:
                s, R = _delayed_state(i, s, R, ibuf[i, IROW.elapsed], fbuf, ibuf,
                                      iconf[ICONF.queues_at])  # fmt: skip
            else:
                _fill_state_queue(i, s, R, fbuf, ibuf, iconf[ICONF.queues_at])
            k = task_observe(rows, i, s, R, ibuf[i, IROW.elapsed], fbuf, ibuf, goals, fconf)
            if imu:  # the delayed attitude's quaternion
                observe_imu(rows, i, k - BODY_SIZE, s, quaternion_from_rotation(R))
    elif imu:  # the body entries the task wrote last, as an IMU measures them
        for c in range(total):
            observe_imu(rows, _env(work, c), k - BODY_SIZE, work_state(work, c),
                        row4(work, WORK.quaternion, c))  # fmt: skip
    if imu:  # where the IMU's entries end
        k += IMU_SIZE - BODY_SIZE
    if gyro_bias:  # the body rates end the task's entries in either observation
        for c in range(total):
            i = _env(work, c)
            for j in range(3):
                rows[i, k - 3 + j] += fbuf[i, ROW.gyro_bias + j]
    if actions == 1:
        for c in range(total):
            i = _env(work, c)
            a = row4(work, given, c) if c < m else a_hover  # the action as given
            for j in range(4):
                rows[i, k + j] = a[j]
    elif actions > 1:  # the last K actions as given, the latest first; a new episode's: hover
        at, size = iconf[ICONF.history_at], 4 * actions
        for c in range(total):
            i = _env(work, c)
            if c < m:
                for j in range(size - 1, 3, -1):
                    fbuf[i, at + j] = fbuf[i, at + j - 4]
                a = row4(work, given, c)
                for j in range(4):
                    fbuf[i, at + j] = a[j]
            else:
                for j in range(size):
                    fbuf[i, at + j] = fconf[CONF.action_hover + j % 4]
            for j in range(size):
                rows[i, k + j] = fbuf[i, at + j]
    if noise:
        for c in range(total):
            _observation_noise(rows, _env(work, c), fconf, draws, mask_at, masked, noise_size)
    if iconf[ICONF.integral] != 0:  # the observed goal error's clipped sum; a new episode's: 0
        at, error_at, entry_at = iconf[ICONF.integral_at], iconf[ICONF.integral_from], k + 4 * actions
        dt, limit = fconf[CONF.dt], fconf[CONF.integral_limit]
        radius2 = fconf[CONF.integral_radius2]
        for c in range(total):
            i = _env(work, c)
            distance2 = 0.0
            for j in range(ERROR_INTEGRAL_SIZE):
                distance2 += float(rows[i, error_at + j]) ** 2
            gain = dt if distance2 <= radius2 else 0.0  # it sums only near the goal
            for j in range(ERROR_INTEGRAL_SIZE):
                value = fbuf[i, at + j] if c < m else 0.0
                value = min(max(value + gain * rows[i, error_at + j], -limit), limit)
                fbuf[i, at + j] = value
                rows[i, entry_at + j] = value
    if imu:  # on the thread that wrote them, while they are in its cache
        for c in range(total):
            i = _env(work, c)
            for j in range(obs_size):
                obs[i, j] = rows[i, j]
    return listed


@_template(nogil=True, _nrt=False)
def step_blocks(first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out, work):
    """One control period of the envs of blocks first..last-1 (BLOCK envs each; the last block
    of the batch may be shorter), each env as its ``todo`` entry says: the one-thread step.
    ``work`` is the call's scratch, one work block (WORK_SIZE * BLOCK). Returns the number of envs
    whose episode ended, which it lists with their codes in the OUT.ended rows of ``out`` from
    column ``first * BLOCK`` on."""
    n, mode = fbuf.shape[0], iconf[ICONF.mode]
    substeps, method = iconf[ICONF.substeps], iconf[ICONF.method]
    drag, gyro, h = iconf[ICONF.drag] != 0, iconf[ICONF.gyro] != 0, fconf[CONF.h]
    radius = fconf[CONF.ground_radius]  # the ground effect's rotor radius (0: none)
    rates = mode == THRUST_RATES
    # thrust_rates runs its rate loop at every physics step; the other modes hold one command
    outer, inner = (substeps, 1) if rates else (1, substeps)
    if iconf[ICONF.vehicles] == 0:  # every env flies the same vehicle: its rows once for all blocks
        vehicle = fconf.reshape((1, fconf.shape[0]))
        lag = lag_factors(fconf[CONF.true + MOTOR_TAU], h)
        for c in range(min(BLOCK, n)):
            fill_vehicle(work, c, vehicle, 0, CONF.true, lag)
    for j in range(3):  # no external torque (the torque rows are the physics' input)
        for c in range(min(BLOCK, n)):
            work[(W.torque + j) * BLOCK + c] = 0.0
    listed = first * BLOCK  # where the next ended env goes in the OUT.ended rows
    flags = out[OUT.flags].view(np.uint8)
    for block in range(first, last):
        start = block * BLOCK
        stop = min(start + BLOCK, n)
        m, total = _load_block(start, stop, fbuf, ibuf, action, fconf, iconf, goals, draws, work)
        _commands(work, m, fconf, mode)
        for _ in range(outer):  # the physics of the whole block, several envs per instruction
            if rates:
                _rate_commands(work, m, fconf)
            advance_work(work, m, h, inner, method, drag, gyro, radius)
        listed = _finish_block(
            work, m, total, fbuf, ibuf, fconf, iconf, goals, draws, obs, rows, info, out, flags, listed
        )
    return listed - first * BLOCK


@_template(nogil=True, parallel=True)
def step_blocks_parallel(
    parts, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out, work, counts
):
    """:func:`step_blocks` over all blocks, cut into ``parts`` contiguous runs run by numba's
    threads, each with its own scratch work block (``work``: parts, WORK_SIZE * BLOCK) and count
    (``counts``: parts); then the envs whose episode ended are moved to the front of the OUT.ended
    rows, in order."""
    blocks = num_blocks(fbuf.shape[0])
    for part in prange(parts):
        first, last = part * blocks // parts, (part + 1) * blocks // parts
        counts[part] = step_blocks(
            first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out,
            work[part],
        )  # fmt: skip
    listed = 0
    for part in range(parts):
        first = part * blocks // parts * BLOCK
        for k in range(counts[part]):
            out[OUT.ended, listed] = out[OUT.ended, first + k]
            out[OUT.ended_code, listed] = out[OUT.ended_code, first + k]
            listed += 1
    return listed


# ------------------------------------------------------------------------------------------------
# Assembly

TaskKernels = namedtuple("TaskKernels", "step_blocks step_blocks_parallel")
_ASSEMBLED: dict[tuple, TaskKernels] = {}


def assemble(task_kernel, tag: str, num_terms: int, course_at: int, sources: tuple = ()) -> TaskKernels:
    """The step of a task: the templates above compiled with the task's functions
    (``task_kernel``: a :class:`quadenv.tasks.base.TaskKernel`), its number of reward terms and
    where the fixed course starts in fconf (``course_at``) bound in. ``tag`` names the compiled
    copies (and their cache files: one per task); ``sources``: files besides quadenv's whose
    edits must recompile them (a task defined outside the package). Assembled once per process
    and arguments.

    A copy is a plain function with the template's code and a globals dict of its own, not a
    closure: numba keys a closure's cache entry on pickled cells that differ per process."""
    key = (task_kernel, tag, num_terms, course_at)
    if key in _ASSEMBLED:
        return _ASSEMBLED[key]
    names = dict(globals())
    names.update(
        task_course=task_kernel.course,
        task_begin=task_kernel.begin,
        task_evaluate=task_kernel.evaluate,
        task_observe=task_kernel.observe,
        TASK_TERMS=num_terms,
        TASK_ZERO_TERMS=(0.0,) * num_terms,
        COURSE_AT=course_at,
    )
    for name, options in _TEMPLATES.items():  # callees first: the order of definition
        template = globals()[name]
        function = types.FunctionType(template.__code__, names, name, template.__defaults__)
        function.__qualname__ = f"{name}__{tag}"
        function.__module__ = __name__
        function.__doc__ = template.__doc__
        names[name] = njit(function, sources=sources, **options)
    kernels = TaskKernels(names["step_blocks"], names["step_blocks_parallel"])
    _ASSEMBLED[key] = kernels
    return kernels
