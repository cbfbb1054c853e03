"""The paper's Section 3 open-loop flight (Figures 2-4): a fixed rotor-speed schedule from hover.

The vehicle starts hovering at rest at the origin and flies four manoeuvres of 0.5 s each, every one
a full sine period ``s = sin(4 pi t')`` on its segment (t' the time since the segment began):

=========  ==========================================  ==========================
0-0.5 s    climb: all four rotors together              ``climb="figure"`` or ``"sine"``
0.5-1.0 s  roll:  w4 = h + A s, w2 = h - A s
1.0-1.5 s  pitch: w3 = h + A s, w1 = h - A s
1.5-2.0 s  yaw:   w1, w3 = h + A s; w2, w4 = h - A s
=========  ==========================================  ==========================

h is the hover speed sqrt(m g / 4 k) (620.61 rad/s for Table 1) and A = 5 % of h. The climb is
either the Figure 2 curve as read off the figure every 10 ms (package data
``baselines/data/figure2_climb_schedule.csv``, slightly skewed: peak near 0.105 s, trough near
0.393 s; it climbs about 0.083 m) or a pure sine of 10 % of h (about 0.074 m). Before 0 s and after
2 s every rotor runs at h.

The paper integrates with explicit Euler at 0.1 ms, the default of :func:`simulate_section3` (about
0.5 s of computing). RK4 at 1 ms gives the same curves to plotting accuracy (within 2 mm and 0.05
degree over the 2 s, mostly from sampling the schedule every 1 ms instead of 0.1 ms) in 1/15 of the
time.
"""

from __future__ import annotations

import functools
import math
from importlib import resources

import numpy as np

from quadenv.sim.dynamics import hover_state, step
from quadenv.sim.params import QuadParams

SEGMENT = 0.5  # length of each manoeuvre [s]
DURATION = 4 * SEGMENT  # the whole flight [s]
CLIMBS = ("figure", "sine")
CLIMB_AMPLITUDE = 0.10  # of hover speed, for climb="sine"
MANOEUVRE_AMPLITUDE = 0.05  # A, of hover speed
# Direction of each rotor's deviation from hover in each segment (climb, roll, pitch, yaw), then a
# row of zeros for "outside the flight".
_SIGNS = np.array(
    [
        [1.0, 1.0, 1.0, 1.0],
        [0.0, -1.0, 0.0, 1.0],
        [-1.0, 0.0, 1.0, 0.0],
        [1.0, -1.0, 1.0, -1.0],
        [0.0, 0.0, 0.0, 0.0],
    ]
)


@functools.cache
def figure2_climb_schedule() -> tuple[np.ndarray, np.ndarray]:
    """Figure 2's climb, read off every 10 ms: times [s] and rotor speed minus hover [rad/s].

    The deviations belong to Table 1's vehicle (hover 620.61 rad/s). Read-only arrays.
    """
    text = resources.files(__package__).joinpath("data/figure2_climb_schedule.csv").read_text()
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])  # after the header
    t, delta = rows[:, 0].copy(), rows[:, 1].copy()
    t.flags.writeable = False
    delta.flags.writeable = False
    return t, delta


def section3_rotor_speeds(t, params: QuadParams | None = None, climb: str = "figure") -> np.ndarray:
    """Rotor speeds [rad/s] of the Section 3 schedule at time(s) ``t`` [s].

    t: a number or an array of any shape; returns shape ``np.shape(t) + (4,)``. With
    ``climb="figure"`` the climb deviations of Figure 2 are scaled by ``h / 620.61`` for
    parameters other than Table 1's, so they stay the same fraction of hover.
    """
    if climb not in CLIMBS:
        raise ValueError(f"climb must be one of {CLIMBS}, got {climb!r}")
    params = QuadParams() if params is None else params
    t = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise ValueError(f"t must be finite, got {t!r}")
    h = params.hover_omega
    inside = (t >= 0.0) & (t < DURATION)
    segment = np.where(inside, np.floor(t / SEGMENT), len(_SIGNS) - 1).astype(np.intp)
    t_local = t - SEGMENT * np.minimum(segment, 3)
    delta = MANOEUVRE_AMPLITUDE * h * np.sin(4.0 * math.pi * t_local)
    if climb == "sine":
        climb_delta = CLIMB_AMPLITUDE * h * np.sin(4.0 * math.pi * t_local)
    else:
        t_table, delta_table = figure2_climb_schedule()
        climb_delta = np.interp(t_local, t_table, delta_table) * (h / QuadParams().hover_omega)
    delta = np.where(segment == 0, climb_delta, delta)
    return h + delta[..., None] * _SIGNS[segment]


def simulate_section3(
    dt: float = 1e-4,
    method: str = "euler",
    climb: str = "figure",
    params: QuadParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fly the Section 3 schedule from hover at the origin for 2 s.

    The rotor speeds at each step's start are held over the step (``quadenv.sim.dynamics.step``).
    Defaults: the paper's explicit Euler at 0.1 ms.

    Returns:
        t (K,) [s], states (K, 12) (layout of :mod:`quadenv.sim.conventions`) and omegas (K, 4), the
        rotor speeds applied from each t on; K = 2 s / dt + 1.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    n = round(DURATION / dt)
    if n < 1 or abs(n * dt - DURATION) > 1e-9 * DURATION:
        raise ValueError(f"dt must divide the {DURATION} s flight into whole steps, got {dt!r}")
    params = QuadParams() if params is None else params
    t = np.arange(n + 1) * (DURATION / n)
    omegas = section3_rotor_speeds(t, params, climb)  # (K, 4)
    states = np.empty((n + 1, 12))
    states[0] = hover_state()
    for i in range(n):
        states[i + 1] = step(states[i], omegas[i], DURATION / n, params, method=method)
    return t, states, omegas
