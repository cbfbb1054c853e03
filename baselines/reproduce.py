"""Reproduce the paper: Figures 2-7, 10-13 and 15-17 as PNG files, and the key numbers as JSON.

``quadenv reproduce [--out DIR]`` or ``python -m quadenv.baselines.reproduce [--out DIR]`` (default
``out/reproduction/``). The simulations are plain functions of this module (no matplotlib), which
the tests use to check the paper's numbers; plotting needs the ``plot`` extra (matplotlib).

How each case is flown (docs/paper-reproduction.md compares the numbers with the paper's):

* Section 3 (Figures 2-4): :func:`quadenv.baselines.open_loop.simulate_section3`, explicit Euler at
  0.1 ms, as the paper;
* Section 4 (Figures 5-7): the PD stabiliser (Table 2) updated every 1 ms, RK4;
* Section 5.1 (Figures 10-13): the feed-forward rotor speeds of the jounce profile (a = 1,
  b = 0.5, c = 2) sampled at the middle of each 1 ms interval and held over it, open loop, RK4;
* Section 5.2 (Figures 15-17): the integrated PD updated every 1 ms, RK4, with the printed phi
  formula and Table 3 (the paper's case), and with the corrected formula and either Table 3
  (y diverges, E12) or the shipped gains.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from quadenv.baselines.controllers import (
    SHIPPED,
    TABLE2,
    TABLE3,
    IntegratedPD,
    IntegratedPDGains,
    pd_stabiliser,
)
from quadenv.baselines.inversion import feedforward
from quadenv.baselines.trajectory import JounceLeg, JounceProfile, TrajectorySample
from quadenv.sim.dynamics import step
from quadenv.sim.lagrange import W_eta_inv
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix

DEFAULT_OUT = Path("out/reproduction")
PROFILE = JounceProfile(a=1.0, b=0.5, c=2.0)  # Figures 10-13 and the references of 15-17
CONTROL_DT = 1e-3  # controller period of the reproductions [s]


@dataclass(frozen=True)
class Flight:
    """A simulated flight: times t (K,) [s], states (K, 12), rotor speeds omega (K, 4) [rad/s]
    applied from each t on (the last row repeats the one before), and the reference positions
    (K, 3) where there is one."""

    t: np.ndarray
    states: np.ndarray
    omega: np.ndarray
    reference: np.ndarray | None = None


def _euler_rates(state):
    return W_eta_inv(state[3:6]) @ state[9:12]


def simulate_section4(duration: float = 10.0, dt: float = CONTROL_DT, params: QuadParams | None = None):
    """Section 4: the PD stabiliser (Eq. 23, Table 2) from xi = (0, 0, 1) m, eta = (10, 10, 10)
    degrees, at rest, with z_d = 0 and eta_d = 0 (Figures 5-7)."""
    params = params or QuadParams()
    n = round(duration / dt)
    states = np.empty((n + 1, 12))
    omega = np.empty((n + 1, 4))
    s = np.zeros(12)
    s[2] = 1.0
    s[3:6] = np.radians(10.0)
    states[0] = s
    for i in range(n):
        wrench = pd_stabiliser(s[2], s[8], s[3:6], _euler_rates(s), params, TABLE2)
        omega[i] = mix(wrench, params)
        s = step(s, omega[i], dt, params)
        states[i + 1] = s
    omega[n] = omega[n - 1]
    return Flight(np.arange(n + 1) * dt, states, omega)


def section5_leg(axes=(1.0, 0.0, 0.0), profile: JounceProfile = PROFILE) -> JounceLeg:
    """The leg that flies ``profile`` on each axis where ``axes`` is 1 (x only for Figures 10-13,
    x, y and z together for Figures 15-17)."""
    end = profile.distance * np.asarray(axes, dtype=np.float64)
    return JounceLeg((0.0, 0.0, 0.0), tuple(end), profile.b, profile.c)


def simulate_section5_1(duration: float = 7.0, dt: float = CONTROL_DT, params: QuadParams | None = None):
    """Section 5.1: the feed-forward of the x leg flown open loop from rest at the origin."""
    params = params or QuadParams()
    leg = section5_leg()
    n = round(duration / dt)
    t = np.arange(n + 1) * dt
    omega = mix(feedforward(leg.sample(t + 0.5 * dt), params).wrench, params)  # (K, 4)
    omega[n] = omega[n - 1]
    states = np.empty((n + 1, 12))
    states[0] = 0.0
    for i in range(n):
        states[i + 1] = step(states[i], omega[i], dt, params)
    return Flight(t, states, omega, leg.sample(t).position)


def simulate_section5_2(
    gains: IntegratedPDGains = TABLE3,
    phi_formula: str = "paper",
    duration: float = 14.0,
    dt: float = CONTROL_DT,
    params: QuadParams | None = None,
    diverged: float = 20.0,
):
    """Section 5.2: the integrated PD tracking the Figure 10 profile on x, y and z together.

    A flight that leaves ``diverged`` metres around the reference stops there (the arrays end).
    """
    params = params or QuadParams()
    leg = section5_leg((1.0, 1.0, 1.0))
    controller = IntegratedPD(params, gains, dt=dt, phi_formula=phi_formula)
    n = round(duration / dt)
    t = np.arange(n + 1) * dt
    reference = leg.sample(t)
    states = np.zeros((n + 1, 12))
    omega = np.empty((n + 1, 4))
    s = states[0].copy()
    last = n
    for i in range(n):
        ref_i = TrajectorySample(*(getattr(reference, f.name)[i : i + 1] for f in fields(reference)))
        wrench = controller(s[0:3], s[6:9], s[3:6], _euler_rates(s), ref_i)
        omega[i] = mix(wrench[0], params)
        s = step(s, omega[i], dt, params)
        states[i + 1] = s
        if not np.all(np.isfinite(s)) or np.abs(s[0:3] - reference.position[i + 1]).max() > diverged:
            last = i + 1
            break
    omega[last] = omega[last - 1]
    k = last + 1
    return Flight(t[:k], states[:k], omega[:k], reference.position[:k])


# Key numbers ------------------------------------------------------------------------------------
def _at(flight: Flight, time: float) -> np.ndarray:
    return flight.states[int(np.argmin(np.abs(flight.t - time)))]


def numbers_section3(t, states, omega) -> dict:
    def at(time):
        return states[int(np.argmin(np.abs(t - time)))]

    psi = np.degrees(states[:, 5])
    pitch = (t >= 1.0) & (t <= 1.5)
    yaw = (t >= 1.5) & (t <= 2.0)
    return {
        "climb_0_to_0.5s_m": float(at(0.5)[2] - states[0, 2]),
        "phi_at_1.0s_deg": math.degrees(at(1.0)[3]),
        "theta_at_1.5s_deg": math.degrees(at(1.5)[4]),
        "psi_change_during_pitch_deg": float(psi[pitch][-1] - psi[pitch][0]),
        "psi_change_during_yaw_deg": float(psi[yaw][-1] - psi[yaw][0]),
        "position_at_2s_m": states[-1, 0:3].tolist(),
    }


def numbers_section4(flight: Flight) -> dict:
    s5 = _at(flight, 5.0)
    after5 = flight.t >= 5.0
    return {
        "x_at_5s_m": float(s5[0]),
        "y_at_5s_m": float(s5[1]),
        "z_at_5s_m": float(s5[2]),
        "max_abs_angle_after_5s_deg": float(np.degrees(np.abs(flight.states[after5, 3:6]).max())),
        "final_position_m": flight.states[-1, 0:3].tolist(),
    }


def numbers_section5_1(flight: Flight, params: QuadParams | None = None) -> dict:
    params = params or QuadParams()
    p = PROFILE
    t = np.linspace(0.0, p.duration, 20001)
    sample = p.sample(t)
    h = params.hover_omega
    return {
        "profile": {"a": p.a, "b": p.b, "c": p.c},
        "peak_jerk_m_s3": {"closed_form": p.peak_jerk, "sampled": float(np.abs(sample.jerk).max())},
        "peak_acceleration_m_s2": {
            "closed_form": p.peak_acceleration,
            "sampled": float(np.abs(sample.acceleration).max()),
        },
        "plateau_velocity_m_s": {
            "closed_form": p.plateau_velocity,
            "sampled": float(sample.velocity.max()),
        },
        "leg_length_m": {"closed_form": p.distance, "sampled": float(sample.position[-1])},
        "open_loop_final_x_m": float(flight.states[-1, 0]),
        "open_loop_max_abs_y_m": float(np.abs(flight.states[:, 1]).max()),
        "open_loop_max_abs_z_m": float(np.abs(flight.states[:, 2]).max()),
        "max_theta_deg": float(np.degrees(np.abs(flight.states[:, 4]).max())),
        "omega_1_3_max_deviation_from_hover_rad_s": float(np.abs(flight.omega[:, [0, 2]] - h).max()),
        "omega_2_4_max_deviation_from_hover_rad_s": float(np.abs(flight.omega[:, [1, 3]] - h).max()),
    }


def numbers_section5_2(flight: Flight) -> dict:
    x = flight.states[:, 0]
    i = int(np.argmax(x))
    error = flight.states[:, 0:3] - flight.reference
    late = flight.t >= 10.0
    return {
        "completed": bool(flight.t[-1] >= 14.0 - 1e-9),
        "x_peak_m": float(x[i]),
        "x_peak_time_s": float(flight.t[i]),
        "max_abs_error_m": np.abs(error).max(axis=0).tolist(),
        "max_abs_error_after_10s_m": np.abs(error[late]).max(axis=0).tolist() if late.any() else None,
        "final_position_m": flight.states[-1, 0:3].tolist(),
    }


# Figures ----------------------------------------------------------------------------------------
def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise SystemExit(
            "quadenv reproduce needs matplotlib for the figures: pip install 'quadenv[plot]'"
            " (or pass --no-figures for the numbers only)"
        ) from error
    return plt


def _save(plt, fig, out: Path, name: str, written: list) -> None:
    fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(str(path))


def _plot_triplet(plt, out, written, numbers, t, states, omega, title, reference=None):
    """Three figures: rotor speeds, positions, angles (the paper's layout)."""
    first, second, third = numbers
    fig, ax = plt.subplots(figsize=(7, 4))
    for j in range(4):
        ax.plot(t, omega[:, j], label=f"$\\omega_{j + 1}$")
    ax.set(
        xlabel="t [s]", ylabel="rotor speed [rad/s]", title=f"Figure {first}: control inputs ({title})"
    )
    ax.legend()
    ax.grid(alpha=0.3)
    _save(plt, fig, out, f"fig{first:02d}_rotor_speeds.png", written)
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, name in enumerate("xyz"):
        (line,) = ax.plot(t, states[:, j], label=name)
        if reference is not None:
            ax.plot(t, reference[:, j], "--", color=line.get_color(), lw=0.8, label=f"{name} planned")
    ax.set(xlabel="t [s]", ylabel="position [m]", title=f"Figure {second}: positions ({title})")
    ax.legend()
    ax.grid(alpha=0.3)
    _save(plt, fig, out, f"fig{second:02d}_positions.png", written)
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, name in enumerate(("\\phi", "\\theta", "\\psi")):
        ax.plot(t, np.degrees(states[:, 3 + j]), label=f"${name}$")
    ax.set(xlabel="t [s]", ylabel="angle [deg]", title=f"Figure {third}: angles ({title})")
    ax.legend()
    ax.grid(alpha=0.3)
    _save(plt, fig, out, f"fig{third:02d}_angles.png", written)


def _plot_profile(plt, out, written):
    t = np.linspace(0.0, 7.0, 3501)
    sample = PROFILE.sample(t)
    rows = [("jounce [m/s$^4$]", sample.jounce), ("jerk [m/s$^3$]", sample.jerk),
            ("acceleration [m/s$^2$]", sample.acceleration), ("velocity [m/s]", sample.velocity),
            ("position [m]", sample.position)]  # fmt: skip
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 8), sharex=True)
    for ax, (label, values) in zip(axes, rows):
        ax.plot(t, values)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title("Figure 10: the jounce profile (a = 1, b = 0.5, c = 2) and its integrals")
    axes[-1].set_xlabel("t [s]")
    _save(plt, fig, out, "fig10_profile.png", written)


def _plot_positions(plt, out, written, flight: Flight, name: str, title: str):
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, axis in enumerate("xyz"):
        (line,) = ax.plot(flight.t, flight.states[:, j], label=axis)
        ax.plot(flight.t, flight.reference[:, j], "--", color=line.get_color(), lw=0.8)
    ax.set(xlabel="t [s]", ylabel="position [m]", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    _save(plt, fig, out, name, written)


# Entry point ------------------------------------------------------------------------------------
def run(out: Path, figures: bool = True) -> dict:
    """Simulate every case, write ``numbers.json`` (and the figures) to ``out``; the numbers."""
    from quadenv.baselines.open_loop import simulate_section3
    from quadenv.baselines.tuning import decay_rates

    out.mkdir(parents=True, exist_ok=True)
    t3, states3, omega3 = simulate_section3()
    s4 = simulate_section4()
    s51 = simulate_section5_1()
    s52 = {
        "paper_phi_table3": simulate_section5_2(TABLE3, "paper"),
        "corrected_phi_table3": simulate_section5_2(TABLE3, "corrected"),
        "corrected_phi_shipped": simulate_section5_2(SHIPPED, "corrected"),
    }
    numbers = {
        "settings": {
            "section3": "explicit Euler, 0.1 ms (quadenv.baselines.open_loop.simulate_section3)",
            "section4": f"PD stabiliser every {CONTROL_DT * 1e3:g} ms, RK4",
            "section5_1": f"feed-forward sampled mid-interval every {CONTROL_DT * 1e3:g} ms,"
            " open loop, RK4",
            "section5_2": f"integrated PD every {CONTROL_DT * 1e3:g} ms, RK4",
        },
        "section3": numbers_section3(t3, states3, omega3),
        "section4": numbers_section4(s4),
        "section5_1": numbers_section5_1(s51),
        "section5_2": {name: numbers_section5_2(f) for name, f in s52.items()},
        "integrated_pd_gains": {"table3": asdict(TABLE3), "shipped": asdict(SHIPPED)},
        "hover_decay_rates_1_per_s_at_100Hz": {
            "paper_phi_table3": decay_rates(TABLE3, phi_formula="paper"),
            "corrected_phi_table3": decay_rates(TABLE3),
            "corrected_phi_shipped": decay_rates(SHIPPED),
        },
    }
    written = []
    if figures:
        plt = _pyplot()
        _plot_triplet(plt, out, written, (2, 3, 4), t3, states3, omega3, "Section 3, open loop")
        _plot_triplet(
            plt, out, written, (5, 6, 7), s4.t, s4.states, s4.omega, "Section 4, PD stabiliser"
        )
        _plot_profile(plt, out, written)
        _plot_triplet(plt, out, written, (11, 12, 13), s51.t, s51.states, s51.omega,
                      "Section 5.1, feed-forward", s51.reference)  # fmt: skip
        paper = s52["paper_phi_table3"]
        _plot_triplet(plt, out, written, (15, 16, 17), paper.t, paper.states, paper.omega,
                      "Section 5.2, printed phi, Table 3", paper.reference)  # fmt: skip
        for name, title in (
            ("corrected_phi_table3", "Integrated PD, corrected phi, Table 3: y diverges (E12)"),
            ("corrected_phi_shipped", "Integrated PD, corrected phi, shipped gains"),
        ):
            _plot_positions(plt, out, written, s52[name], f"fig16_{name}.png", title)
    numbers["figures"] = [Path(p).name for p in written]
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n")
    return numbers


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="quadenv reproduce",
        description="Regenerate the paper's Figures 2-7, 10-13 and 15-17 (PNG) and write the key"
        " numbers to numbers.json.",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="write numbers.json only (no matplotlib)"
    )
    args = parser.parse_args(argv)
    numbers = run(args.out, figures=not args.no_figures)
    print(f"wrote {args.out / 'numbers.json'} and {len(numbers['figures'])} figures to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
