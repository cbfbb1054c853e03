"""The LQR's weights for the Crazyflie preset (``CRAZYFLIE21_WEIGHTS``), chosen by the method of
Table 1's (docs/baselines.md), and the Crazyflie figures of the LQR, the MPC and the cascade that
docs/baselines.md quotes.

Printed as one JSON object:

* ``sweep``: step by step, the grid (weights not named keep the previous step's best), each
  point's mean RMS error [m] and crashed episodes on the hover suite's training seeds 0-99 on the
  Crazyflie (``params="crazyflie21"``; the design model with its 72 ms motor lag), and the step's
  best: the least mean RMS error of the points that crash no episode. Then the yaw's weight apart
  (each point's heading error after 2 s too; the weight stays Table 1's 1, as the yaw does not
  enter the RMS error), and the margin of Table 1's method: of a grid around the best, the least
  RMS error whose position weight times 1.7 also crashes no training episode of hover, hover in
  wind and the heavier vehicle. ``sweep_best`` is the result, ``shipped`` ``CRAZYFLIE21_WEIGHTS``;
* ``margin``: the shipped weights, and their position weight times 1.7 and 3, on the training seeds
  of the four hover suites on the Crazyflie (hover, hover in wind and gusts with noise, the
  vehicle 20 % heavier and lighter): mean RMS and crashes;
* ``references``: on the hover suite's training seeds, Table 1's weights (``DEFAULT_WEIGHTS``) on
  the lagged model, and the 12-state model without the lag (``motor_tau=0``) with Table 1's and
  with the shipped weights, and the shipped weights on the lagged model;
* ``benchmark``: the cascade, the LQR and the MPC (shipped weights) on the benchmark's seeds
  100000-100099 of the same four suites: mean RMS error, final error, crash and success rates,
  settling time, effort;
* ``section4``: the paper's Section 4 start (xi = (0, 0, 1) m, eta = (10, 10, 10) degrees, at
  rest, towards the origin) in the Hover env on the Crazyflie, 10 s, for the PD stabiliser, the
  cascade, the LQR and the MPC: the largest angle and position error after 5 s, the error at 10 s,
  the time after which the position stays within 1 cm.

The suites are the benchmark's (``quadenv.train.benchmark.default_suites``) with ``params =
"crazyflie21"``. Nothing here is timed: the figures depend on the code alone.

    python benchmarks/lqr_crazyflie21.py > docs/results/lqr_crazyflie21.json
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import platform
import sys

import gymnasium as gym
import numpy as np

import quadenv
from quadenv.baselines.lqr import CRAZYFLIE21_WEIGHTS, DEFAULT_WEIGHTS, LQRPolicy, LQRWeights
from quadenv.baselines.mpc import MPCPolicy
from quadenv.baselines.policies import HoverCascadePolicy, PDStabiliserPolicy
from quadenv.train.benchmark import default_suites, episode_metrics, run_batch, suite_env_kwargs

PARAMS = "crazyflie21"
SUITES = ("hover", "hover_wind", "hover_heavy", "hover_light")
TRAINING_SEED, BENCHMARK_SEED, EPISODES = 0, 100000, 100
# The sweep's steps: a grid per step, of values or of factors ("x", ...) on the last best; each
# step's best is the least mean RMS error of its points that crash no episode of the hover suite.
START = {"position": 30.0, "angle": 0.01, "yaw": 1.0, "velocity": 1.0, "rate": 0.1,
         "thrust": 0.1, "torque": 10.0, "rotor": 0.0}  # fmt: skip
STEPS = (
    ("Q", {"position": (10.0, 30.0, 100.0, 300.0), "velocity": (0.1, 0.3, 1.0, 3.0),
           "angle": (0.01, 0.1, 1.0), "rate": (0.01, 0.03, 0.1, 0.3)}),
    ("R and the rotor speeds", {"thrust": (0.03, 0.1, 0.3, 1.0), "torque": (1.0, 3.0, 10.0, 30.0, 100.0),
                                "rotor": (0.0, 1e-7, 1e-6, 1e-5)}),
    ("refine", {"position": ("x", 0.5, 0.7, 1.0, 1.4, 2.0), "rate": ("x", 0.5, 0.7, 1.0, 1.4, 2.0),
                "velocity": ("x", 0.5, 1.0, 2.0)}),
    ("refine R", {"torque": ("x", 0.5, 0.7, 1.0, 1.4, 2.0), "thrust": ("x", 0.5, 1.0, 2.0),
                  "rotor": ("x", 0.3, 1.0, 3.0)}),
)  # fmt: skip
# The yaw's weight apart (the yaw does not enter the RMS error): each point's RMS and mean heading
# error after 2 s; the weight stays Table 1's, 1.
YAW = (0.01, 0.1, 1.0, 10.0)
# The margin (Table 1's method): of these points around the best, the least RMS error whose
# position weight times MARGIN also flies every training episode of MARGIN_SUITES.
MARGIN_GRID = {"position": (0.5, 0.7, 1.0), "rate": (1.0, 1.5, 2.0, 3.0, 5.0), "torque": (1.0, 3.0)}
MARGIN, MARGIN_SUITES = 1.7, ("hover", "hover_wind", "hover_heavy")
CHECK_FACTORS = (1.0, MARGIN, 3.0)  # the position weight's factors of the "margin" entry


def rounded(value: float) -> float:
    return float(f"{value:.3g}")


class Suite:
    """A benchmark suite on the Crazyflie: its vector env (one per episode) and the nominal
    parameters its controllers assume."""

    def __init__(self, name: str) -> None:
        suite = default_suites()[name]
        suite = dataclasses.replace(suite, kwargs={**suite.kwargs, "params": PARAMS})
        kwargs, nominal = suite_env_kwargs(suite, {})
        self.env = gym.make_vec(suite.env_id, num_envs=EPISODES, **kwargs)
        self.spec = {} if nominal is None else {"params": nominal}

    def run(self, make_policy, seed: int) -> dict:
        record = run_batch(self.env, make_policy(self.env, **self.spec), seed)
        return episode_metrics(record, dt=self.env.dt, time_limit=1000, radius=0.1, window=1.0)


def lqr(weights: LQRWeights, **kwargs):
    return lambda env, **spec: LQRPolicy(env, weights=weights, **kwargs, **spec)


def score(suite: Suite, make_policy) -> dict:
    m = suite.run(make_policy, TRAINING_SEED)
    return {"rms": round(m["rms_error_mean"], 5), "crashed": round(m["crash_rate"] * EPISODES)}


def grid_points(best: dict, grid: dict) -> tuple[dict, list[dict]]:
    axes = {}
    for key, values in grid.items():
        axes[key] = [rounded(best[key] * f) for f in values[1:]] if values[0] == "x" else list(values)
    return axes, [{**best, **dict(zip(axes, c))} for c in itertools.product(*axes.values())]


def heading_after(suite: Suite, weights: LQRWeights, seconds: float = 2.0) -> float:
    """The mean |psi| [degrees] of the hover suite's training episodes after ``seconds``."""
    env = suite.env
    policy = LQRPolicy(env, weights=weights)
    obs, _ = env.reset(seed=TRAINING_SEED)
    for _ in range(round(seconds / env.dt)):
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
    return round(float(np.degrees(np.abs(info["state"][:, 5])).mean()), 3)


def sweep(suites: dict) -> tuple[dict, list]:
    hover = suites["hover"]
    best, steps = dict(START), []
    for name, grid in STEPS:
        axes, points = grid_points(best, grid)
        scored = [{"at": [p[k] for k in axes], **score(hover, lqr(LQRWeights(**p)))} for p in points]
        flying = [p for p in scored if p["crashed"] == 0]
        chosen = min(flying, key=lambda p: p["rms"])
        best = {**best, **dict(zip(axes, chosen["at"]))}
        steps.append({"step": name, "grid": axes, "best": chosen, "best_weights": dict(best),
                      "crashing_points": len(scored) - len(flying), "points": scored})  # fmt: skip
    yaw = []
    for value in YAW:
        weights = LQRWeights(**{**best, "yaw": value})
        yaw.append({"at": [value], **score(hover, lqr(weights)),
                    "heading_after_2s_deg": heading_after(hover, weights)})  # fmt: skip
    steps.append({"step": "yaw", "grid": {"yaw": list(YAW)}, "kept": best["yaw"], "points": yaw})
    axes, points = grid_points(best, {k: ("x", *v) for k, v in MARGIN_GRID.items()})
    scored = []
    for p in points:
        entry = {"at": [p[k] for k in axes], **score(hover, lqr(LQRWeights(**p)))}
        stiffer = LQRWeights(**{**p, "position": p["position"] * MARGIN})
        entry["crashed_at_margin"] = {
            n: score(suites[n], lqr(stiffer))["crashed"] for n in MARGIN_SUITES
        }
        scored.append(entry)
    passing = [p for p in scored if p["crashed"] == 0 and not any(p["crashed_at_margin"].values())]
    chosen = min(passing, key=lambda p: p["rms"])
    best = {**best, **dict(zip(axes, chosen["at"]))}
    steps.append({"step": f"margin: position x{MARGIN:g} flies {list(MARGIN_SUITES)}", "grid": axes,
                  "best": chosen, "best_weights": dict(best), "points": scored})  # fmt: skip
    return best, steps


def flight_metrics(m: dict) -> dict:
    keys = ("rms_error_mean", "final_error_mean", "crash_rate", "success_rate", "settling_time_mean",
            "effort_mean")  # fmt: skip
    return {k: m[k] for k in keys}


def section4(cls) -> dict:
    env = gym.make("quadenv/Hover-v0", params=PARAMS, target=(0.0, 0.0, 0.0))
    policy = cls(env)
    start = np.r_[0.0, 0.0, 1.0, np.radians([10.0, 10.0, 10.0]), np.zeros(6)]
    obs, _ = env.reset(seed=0, options={"state": start})
    states, crashed = [], False
    for _ in range(1000):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        states.append(info["state"])
        if terminated:
            crashed = True
            break
    s = np.array(states)
    error = np.linalg.norm(s[:, 0:3], axis=1)
    outside = np.flatnonzero(error > 0.01)
    settled = not outside.size or outside[-1] < len(s) - 1
    since = (outside[-1] + 1 if outside.size else 0) * env.unwrapped.dt
    return {
        "crashed": crashed,
        "max_angle_after_5s_deg": float(np.degrees(np.abs(s[500:, 3:6])).max()),
        "max_altitude_error_after_5s": float(np.abs(s[500:, 2]).max()),
        "max_position_error_after_5s": float(error[500:].max()),
        "position_error_10s": float(error[-1]),
        "within_1cm_from_s": float(since) if settled else None,
    }


def main() -> int:
    suites = {name: Suite(name) for name in SUITES}
    hover = suites["hover"]
    best, steps = sweep(suites)
    shipped = dataclasses.asdict(CRAZYFLIE21_WEIGHTS)
    margin = {}
    for factor in CHECK_FACTORS:
        weights = LQRWeights(**{**shipped, "position": shipped["position"] * factor})
        margin[f"position x{factor:g}"] = {name: score(s, lqr(weights)) for name, s in suites.items()}
    references = {
        "Table 1's weights, lagged model": score(hover, lqr(DEFAULT_WEIGHTS)),
        "Table 1's weights, 12-state model": score(hover, lqr(DEFAULT_WEIGHTS, motor_tau=0.0)),
        "shipped weights, 12-state model": score(hover, lqr(CRAZYFLIE21_WEIGHTS, motor_tau=0.0)),
        "shipped weights, lagged model": score(hover, lqr(CRAZYFLIE21_WEIGHTS)),
    }
    benchmark = {
        name: {
            policy: flight_metrics(s.run(make, BENCHMARK_SEED))
            for policy, make in (("cascade", HoverCascadePolicy), ("lqr", LQRPolicy), ("mpc", MPCPolicy))
        }
        for name, s in suites.items()
    }
    recovery = {name: section4(cls) for name, cls in (("pd_stabiliser", PDStabiliserPolicy),
                ("cascade", HoverCascadePolicy), ("lqr", LQRPolicy), ("mpc", MPCPolicy))}  # fmt: skip
    out = {
        "command": "python benchmarks/lqr_crazyflie21.py",
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "gymnasium": gym.__version__,
            "quadenv": quadenv.__version__,
        },
        "sweep_best": best,
        "shipped": shipped,
        "shipped_is_the_sweeps_best": best == shipped,
        "sweep": steps,
        "margin": margin,
        "references": references,
        "benchmark": benchmark,
        "section4": recovery,
    }
    sys.stdout.write(dump(out) + "\n")
    return 0


def dump(value, indent: int = 0) -> str:
    """JSON with each value on one line where it fits in 100 characters, else one entry a line."""
    flat = json.dumps(value)
    if len(flat) + indent <= 100 or not isinstance(value, (dict, list)) or not value:
        return flat
    pad = " " * (indent + 1)
    if isinstance(value, dict):
        items = [f"{pad}{json.dumps(k)}: {dump(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    items = [pad + dump(v, indent + 1) for v in value]
    return "[\n" + ",\n".join(items) + "\n" + " " * indent + "]"


if __name__ == "__main__":
    raise SystemExit(main())
