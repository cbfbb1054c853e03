"""The packed arrays of the env step, declared once: per-env rows, configuration, outputs.

The compiled step (:mod:`quadenv.sim.kernel`) takes a few packed arrays, one argument each, which
is what keeps a call cheap. Each array's fields are declared here by name, size and meaning
(:class:`quadenv.sim.layout.Layout`); offsets, sizes and slices follow, and compiled code indexes
through the layouts' named offsets (``fbuf[i, ROW.rotor + j]``), which numba folds to constants.
A task declares its own fields after the step's, in the same arrays: ``ROW_LAYOUT.size``,
``IROW_LAYOUT.size`` and ``CONF_LAYOUT.size`` are where a task's start.

Also here: the termination codes every task shares, what the step does with an env at the next
call (``TODO_*``) and the limits that keep every observation and reward finite.
"""

from __future__ import annotations

from quadenv.sim import pcg64
from quadenv.sim.conventions import STATE_SIZE
from quadenv.sim.disturbances import MAX_DELAY
from quadenv.sim.dynamics import WORK_ROWS
from quadenv.sim.layout import Layout
from quadenv.sim.params import MODEL_SIZE

# Why an episode ended (``info["termination_reason"]``): the first entry, it goes on; the codes
# the step's flight-safety check gives, in this order; a task's own reasons follow
# (quadenv.tasks.base.termination_code).
TERMINATION_REASONS = (None, "success", "out_of_bounds", "tilt", "non_finite")
RUNNING, SUCCESS, OUT_OF_BOUNDS, TILT, NON_FINITE = range(len(TERMINATION_REASONS))
INVALID_ACTION = -1  # a non-finite action: the env was left unchanged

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

VEHICLE_RANGES = ("mass", "inertia", "k", "b")  # what domain randomisation scales, in this order

# Per-env float row ``fbuf`` (N, ...): everything an env carries from step to step; a task's own
# fields follow (from ROW_LAYOUT.size on).
ROW_LAYOUT = Layout(
    "fbuf",
    (
        ("state", STATE_SIZE, "the physical state (layout of quadenv.sim.conventions)"),
        ("rotor", 4, "actual rotor speeds [rad/s] (differ from the command under motor lag)"),
        ("lo", 3, "flight volume, lower corner [m]"),
        ("hi", 3, "flight volume, upper corner [m]"),
        ("force", 3, "external force on the vehicle [N, inertial]: the drag of the air (wind, gusts)"),
        ("gust", 3, "the gust velocity [m/s, inertial] (quadenv.sim.disturbances)"),
        (
            "model",
            MODEL_SIZE,
            "the simulated vehicle's parameters (MODEL_FIELDS order); read where the vehicles"
            " differ (ICONF.vehicles), else the batch's (CONF.true)",
        ),
        (
            "lag",
            4,
            "the lag factors of the simulated vehicle's motor lag for a physics step"
            " (quadenv.sim.rotors.lag_factors), set with ROW.model",
        ),
        ("gyro_bias", 3, "the episode's gyro bias [rad/s], added to the observed body rates"),
    ),
)
ROW = ROW_LAYOUT.at

# The delays' queues (quadenv.sim.disturbances), at the end of fbuf's rows, after the task's
# fields (from ICONF.queues_at on), in the envs that have delays only: an env without them has
# rows as short as before.
QUEUE_LAYOUT = Layout(
    "fbuf",
    (
        (
            "action_queue",
            4 * MAX_DELAY,
            "under action latency, the actions given and not yet applied: the one of step e in"
            " slot e % d (IROW.action_delay d)",
        ),
        (
            "state_queue",
            (STATE_SIZE + 9) * MAX_DELAY,
            "under observation delay, the last d states, each with its R_IB (row-major), as the"
            " observation reads them (IROW.observation_delay d): the one of step e in slot e % d",
        ),
    ),
)
QUEUE = QUEUE_LAYOUT.at

# The action history, after the queues (from ICONF.history_at on), in the envs whose observation
# ends with more than one action (ICONF.last_action K > 1) only: the last K actions as given,
# 4 floats each, the latest first, which the observation copies.
MAX_ACTION_HISTORY = 64  # the most actions an observation ends with


def action_history_size(actions: int) -> int:
    """The floats of the action history in the row of an env whose observation ends with
    ``actions`` actions: 4 per action where there are more than one, else none (a last action
    alone is the step's own, in its work block)."""
    return 4 * actions if actions > 1 else 0


# The error integral, after the action history (from ICONF.integral_at on), in the envs whose
# observation ends with it (ICONF.integral 1) only: 3 floats, the clipped sum of dt times the
# observed goal error where it is within CONF.integral_radius2, which the observation copies.
ERROR_INTEGRAL_SIZE = 3
MAX_ERROR_INTEGRAL = 100.0  # the largest limit of the error integral [m s]


# Per-env integer row ``ibuf`` (N, ...); a task's own fields follow.
IROW_LAYOUT = Layout(
    "ibuf",
    (
        ("count", 1, "rows of the env's course in `goals` (goals, waypoints: the task's)"),
        ("code", 1, "termination code of the last step (TERMINATION_REASONS; INVALID_ACTION)"),
        ("todo", 1, "what the next call of the step does with the env (TODO_*)"),
        ("elapsed", 1, "steps of the episode so far"),
        ("action_delay", 1, "the episode's action latency [control steps]"),
        ("observation_delay", 1, "the episode's observation delay [control steps]"),
    ),
)
IROW = IROW_LAYOUT.at

# Float configuration vector ``fconf``; the task's configuration follows (from CONF_LAYOUT.size
# on), then the fixed course (3 per point, ICONF.course points), a task's table, the noise mask.
CONF_LAYOUT = Layout(
    "fconf",
    (
        ("rate_gain", 3, "the rate loop's gains [1/s]"),
        ("rate_max", 3, "the rate loop's full-scale body rates [rad/s]"),
        ("action_hover", 4, "the action that holds hover, reference of the effort term"),
        ("h", 1, "physics step [s]"),
        ("cos_tilt", 1, "cosine of the tilt limit"),
        ("nominal", MODEL_SIZE, "the nominal parameters: what the flight controller knows"),
        ("true", MODEL_SIZE, "the simulated vehicle of every env (where ICONF.vehicles is 0)"),
        ("center", STATE_SIZE, "a drawn start: state = center + half (2 u - 1), u uniform"),
        ("half", STATE_SIZE, "half-widths of the start draw"),
        ("hover_omega", 1, "the rotor speed every episode starts at [rad/s]"),
        ("lo", 3, "flight volume of the fixed course, lower corner [m]"),
        ("hi", 3, "upper corner [m]"),
        (
            "ranges",
            VEHICLE_RANGES,
            "the domain randomisation's fractions of mass, inertia, k and b, with which an"
            " episode start draws its vehicle (where any is above 0)",
        ),
        ("wind", 3, "the steady wind [m/s, inertial]"),
        ("gust_std", 1, "the gusts' stationary standard deviation [m/s]"),
        ("gust_decay", 1, "exp(-dt / gust_timescale): a gust's decay over a control step"),
        ("gust_spread", 1, "gust_std sqrt(1 - decay^2): the standard deviation of its innovation"),
        ("noise_std", 1, "the observation noise's standard deviation"),
        ("motor_tau_range", 2, "(lo, hi) [s] each episode draws its motor lag from (ICONF.motor_taus)"),
        ("gyro_bias_std", 1, "the standard deviation of each episode's gyro bias per axis [rad/s]"),
        (
            "ground_radius",
            1,
            "the rotor radius of the ground effect above each env's floor, its flight volume's"
            " lower face (ROW.lo z) [m]; 0: none",
        ),
        ("dt", 1, "the control period [s]"),
        ("integral_limit", 1, "the error integral's bound per axis [m s] (ICONF.integral)"),
        (
            "integral_radius2",
            1,
            "the square of the distance to the goal [m^2] within which the error integral sums"
            " (inf: everywhere)",
        ),
    ),
)
CONF = CONF_LAYOUT.at

# Integer configuration vector ``iconf``.
ICONF_LAYOUT = Layout(
    "iconf",
    (
        ("mode", 1, "the action mode (quadenv.sim.actions)"),
        ("substeps", 1, "physics steps per control step"),
        ("method", 1, "0: RK4, 1: explicit Euler"),
        ("drag", 1, "1: the drag of Eq. 21"),
        ("gyro", 1, "1: the rotors' gyroscopic torque"),
        (
            "last_action",
            1,
            "the actions the observation ends with, the latest first (0: none; more than 1: the"
            " action history, ACTION_HISTORY at ICONF.history_at)",
        ),
        ("course", 1, "points of the fixed course (0: the task's `course` draws one per episode)"),
        ("max_steps", 1, "steps after which an episode is truncated (0: never)"),
        ("autoreset", 1, "1: an ended episode is marked TODO_RESET, to start at the next call"),
        ("vehicles", 1, "1: each env's vehicle is its own (ROW.model); 0: every env's is CONF.true"),
        ("wind", 1, "1: wind or gusts blow: the step sets each env's air force (ROW.force)"),
        ("gusts", 1, "1: gusts blow (CONF.gust_std > 0)"),
        ("noise", 1, "1: the observations are noisy (CONF.noise_std > 0)"),
        (
            "noise_at",
            1,
            "where the observation noise's mask starts in fconf: per observation entry 1.0 where"
            " the noise reaches it, else 0.0",
        ),
        ("noise_masked", 1, "1: the mask has a 0.0 (an entry the noise does not reach)"),
        ("motor_taus", 1, "1: each episode draws its motor lag (CONF.motor_tau_range)"),
        ("action_delay", 2, "(lo, hi): the action latency's range [control steps]; hi 0: none"),
        ("observation_delay", 2, "(lo, hi): the observation delay's range [control steps]; hi 0: none"),
        ("queues_at", 1, "where the delays' queues (QUEUE_LAYOUT) start in fbuf's rows"),
        ("history_at", 1, "where the action history (ACTION_HISTORY) starts in fbuf's rows"),
        ("gyro_bias", 1, "1: each episode draws a gyro bias (CONF.gyro_bias_std > 0)"),
        (
            "imu",
            1,
            "1: the IMU-like observation: the task's body entries (velocity, R_IB, rates) become a"
            " quaternion and the rates (sim.blocks.observe_imu)",
        ),
        ("obs_size", 1, "entries of the observation the env hands out"),
        (
            "noise_size",
            1,
            "the observation noise's reach, one normal each: the observation's first entries, all"
            " but the error integral",
        ),
        (
            "integral",
            1,
            "1: the observation ends with the error integral (ERROR_INTEGRAL_SIZE floats at"
            " ICONF.integral_at), after the actions",
        ),
        ("integral_at", 1, "where the error integral starts in fbuf's rows"),
        ("integral_from", 1, "where the observation's goal error entry (3) starts in its rows"),
    ),
)
ICONF = ICONF_LAYOUT.at

# Per-env row of ``draws`` (N, pcg64.ROW), uint64: the state of the env's generator, which every
# random number of the env comes from (quadenv.sim.pcg64); Python's Generator of the env is
# brought up to date from it where Python draws (quadenv.envs.batch).
DRAW_SIZE = pcg64.ROW

# Rows of a step's outputs ``out`` (OUT.size, N): per env its reward; its termination code if the
# step terminated its episode, else 0.0 (RUNNING); the flags, as bytes (the row's first N bytes
# are the terminated flags, 1 or 0, the next N the truncated ones: bool arrays the vector env
# hands out as views); the indices of the envs whose episode the step ended (terminated or
# truncated), first to last, and their termination codes (RUNNING where truncated), as many as
# the step returns (the rest of these two rows is undefined).
OUT_LAYOUT = Layout(
    "out",
    (
        ("reward", 1, "reward"),
        ("code", 1, "termination code, 0.0 if running"),
        ("flags", 1, "terminated and truncated flags, as bytes"),
        ("ended", 1, "envs whose episode ended"),
        ("ended_code", 1, "their codes"),
    ),
)
OUT = OUT_LAYOUT.at

# Per-env row of a step's info arrays ``info`` (N, ...): what the info dicts report; the task's
# weighted reward terms follow (INFO_TERMS on, one per term).
INFO_LAYOUT = Layout(
    "info",
    (
        ("state", STATE_SIZE, "the state after the step"),
        ("rotor", 4, "rotor speeds after the step"),
        (
            "force",
            3,
            "the air's force on the vehicle during the step [N], where wind or gusts blow"
            " (ICONF.wind; else not written)",
        ),
    ),
)
INFO = INFO_LAYOUT.at
INFO_TERMS = INFO_LAYOUT.size  # where the terms start

# The step's work block (columns: envs): the integrator's rows (quadenv.sim.dynamics), then these.
WORK_LAYOUT = Layout(
    "work",
    (
        ("attitude", 9, "R_IB of the new states, row-major"),
        ("quaternion", 4, "their unit quaternions, where the observation is the IMU's"),
        ("finite", 1, "1.0 if the step gave a finite state, else 0.0"),
        ("action", 4, "the clipped action the vehicle flies (under latency, a queued one)"),
        ("given", 4, "under action latency, the clipped action given at this step"),
        ("env", 1, "the env of the column (a float holding an index)"),
        ("new", 1, "the envs starting an episode, until the stepped columns are counted"),
    ),
    start=WORK_ROWS.size,
)
WORK = WORK_LAYOUT.at
WORK_SIZE = WORK_LAYOUT.size

# ibuf's todo: leave the env alone (nothing written); step it; start an episode drawn from its
# generator (the task's course, the start state around CONF.center, the vehicle, the gust);
# start the episode whose course and flight volume Python wrote (a reset option), its start
# state drawn around the centre Python wrote into its state; or the episode whose course, flight
# volume and start state Python wrote. A started episode is observed, and the next call steps it.
TODO_SKIP, TODO_STEP, TODO_RESET, TODO_GIVEN_COURSE, TODO_GIVEN_STATE = range(5)
