"""The docs' figures against the committed outputs they come from (docs/results/README.md).

Each figure that docs/reliability.md, docs/integration.md, docs/paper-reproduction.md,
docs/model.md, docs/baselines.md and docs/export.md quote from a file of docs/results/ is
formatted here from that file, as the doc quotes it, inside its sentence or table row; the doc
must contain that phrase (whitespace aside).
A doc edited by hand, or a result regenerated without its doc, fails here, naming the phrase.
"""

from __future__ import annotations

import json
import math
import re
from functools import cache
from itertools import pairwise
from pathlib import Path

import pytest

from quadenv.sim.params import QuadParams

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
DOCS = ROOT / "docs"


# Reading ----------------------------------------------------------------------------------------
def normalised(text: str) -> str:
    return re.sub(r"\s+", " ", text)


@cache
def doc(name: str) -> str:
    return (DOCS / name).read_text()


@cache
def result_text(name: str) -> str:
    return (RESULTS / name).read_text()


@cache
def result_json(name: str) -> dict:
    return json.loads(result_text(name))


def missing(text: str, phrases: list[str]) -> list[str]:
    """The phrases that ``text`` does not contain, whitespace runs counted as one space."""
    body = normalised(text)
    return [p for p in phrases if normalised(p) not in body]


def sci(x: float, digits: int = 1) -> str:
    """``x`` as the docs write it in scientific notation: 1.1e-8, 4.5e-15."""
    mantissa, exponent = f"{x:.{digits}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def ceil_sci(x: float) -> str:
    """The bound the docs give for ``x``: its first two digits rounded up (1.35e-6 -> 1.4e-6)."""
    exponent = math.floor(math.log10(x)) - 1
    return sci(math.ceil(x / 10.0**exponent) * 10.0**exponent)


# The files' tables ------------------------------------------------------------------------------
def integration_table() -> dict[str, list[float]]:
    """integration_study.txt: integrator -> evals/s, us/call, us/env, (a), (b), (c) pos and att."""
    rows = {}
    for line in result_text("integration_study.txt").splitlines():
        m = re.match(r"^(RK4, .+?\)|Euler, [^ ]+ ms(?: \(paper\))?)\s{2,}(.+)$", line)
        if m:
            rows[m.group(1)] = [float(v) for v in m.group(2).split()]
    return rows


def section3_table(name: str) -> dict[str, list[str]]:
    """A ``quadenv section3`` table: the time as printed -> x, y, z, phi, theta, psi as printed."""
    rows = {}
    for line in result_text(name).splitlines():
        cells = line.split()
        if len(cells) == 7 and re.fullmatch(r"\d+\.\d\d", cells[0]):
            rows[cells[0]] = cells[1:]
    return rows


def tuning(name: str) -> dict[str, float]:
    """A gain search's result: the worst-case decay rate and the ten gains."""
    text = result_text(name)
    out = {"rate": float(re.search(r"worst-case decay rate ([\d.]+) 1/s", text).group(1))}
    for key, value in re.findall(r"^  (\w+)\s+([\d.]+)$", text, flags=re.M):
        out[key] = float(value)
    return out


def sb3_adapter() -> dict[str, float]:
    text = result_text("sb3_adapter.txt")

    def us(case):
        return float(re.search(rf"{re.escape(case)}\s+([\d.]+) us/step", text).group(1))

    extra = re.search(r"over the vector env: \+([\d.]+) us/step, ([\d.]+) us per env", text)
    return {
        "vector": us("vector env (same-step autoreset)"),
        "adapter": us("QuadSB3VecEnv"),
        "dummy": us("DummyVecEnv over gymnasium.make envs"),
        "extra": float(extra.group(1)),
        "per_env": float(extra.group(2)),
        "ratio": float(re.search(r"over QuadSB3VecEnv's: ([\d.]+)x", text).group(1)),
        "num_envs": int(re.search(r"^N = (\d+)$", text, flags=re.M).group(1)),
    }


# The phrases of each doc ------------------------------------------------------------------------
def reliability_phrases() -> list[str]:
    sb3 = sb3_adapter()
    model = result_json("model_study.json")["luukkonen2011"]
    return [
        f"the info dicts cost {sb3['per_env']:.2f} us per env and step in"
        f" docs/results/sb3_adapter.txt (at {sb3['num_envs']} envs {sb3['extra']:.1f} us over the"
        f" vector env's {sb3['vector']:.1f} us per step; `DummyVecEnv` {sb3['dummy']:.1f} us,"
        f" {sb3['ratio']:.1f}x the adapter's time)",
        f"(T_max + m g) / A = {model['speed_bound_still_air_m_s']:.1f} m/s"
        " (docs/results/model_study.json)",
    ]


def integration_phrases() -> list[str]:
    rows = integration_table()
    rk4 = [rows[f"RK4, {n}"] for n in ("1 step (10 ms)", "2 steps (5 ms)", "4 steps (2.5 ms)")]
    rk4_10, euler_1, euler_paper = (
        rows["RK4, 10 steps (1 ms)"],
        rows["Euler, 1 ms"],
        rows["Euler, 0.1 ms (paper)"],
    )
    one = rk4[0]
    text = result_text("integration_study.txt")
    reference = re.search(r"\(a\) ([\d.e+-]+) m, .*\(b\) ([\d.e+-]+) m, .*\(c\) ([\d.e+-]+) m", text)
    sizes = re.search(r"random flights reach ([\d.]+) m and (\d+) deg of tilt", text)
    halving = [coarse[i] / fine[i] for coarse, fine in pairwise(rk4) for i in (3, 5)]
    lag_halving = {f"{coarse[7] / fine[7]:.1f}" for coarse, fine in pairwise(rk4)}
    assert len(lag_halving) == 1, lag_halving  # the doc quotes one ratio for (c)
    euler_ratio = euler_1[3] / euler_paper[3]
    assert f"{euler_ratio:.0f}" == "10"  # "falls tenfold"
    worse = min(euler_paper[i] / one[i] for i in (3, 5))
    s3 = section3_table("section3.txt")
    s3_rk4 = section3_table("section3-rk4.txt")
    position_mm = 1e3 * max(
        abs(float(a) - float(b)) for t in s3 for a, b in zip(s3[t][:3], s3_rk4[t][:3])
    )
    angle_deg = max(abs(float(a) - float(b)) for t in s3 for a, b in zip(s3[t][3:], s3_rk4[t][3:]))
    model = result_json("model_study.json")
    slow, fast = model["rk4_tumbling"]
    return [
        "```\n" + text + "```",  # the output, verbatim
        f"accurate to {sci(max(one[3], one[5]))} m and {sci(max(one[4], one[6]))} degrees after 5 s",
        f"explicit Euler at 0.1 ms is off by {sci(max(euler_paper[3], euler_paper[5]))} m, with"
        f" 1/{euler_paper[0] / one[0]:g} of its derivative evaluations",
        f"motor lag switched on ({sci(one[7])} m after 5 s",
        f"travel up to {sizes.group(1)} m and tilt up to {sizes.group(2)} degrees",
        f"at 5 us to {sci(max(float(reference.group(1)), float(reference.group(2))))} m ((a), (b))"
        f" and {sci(float(reference.group(3)))} m ((c))",
        f"divides the position error by {min(halving):.1f} to {max(halving):.1f} ((a), (b), down to"
        f" 2.5 ms), down to the rounding floor of {sci(max(rk4_10[3], rk4_10[5]))} m at 1 ms",
        f"drag time m / A = {model['luukkonen2011']['drag_time_m_over_A_s']:.2f} s",
        f"Its error falls tenfold from 1 ms to 0.1 ms, with the step; the paper's 0.1 ms step costs"
        f" {euler_paper[0] / one[0]:g} times the derivative evaluations",
        f"is still at least 1e{math.floor(math.log10(worse))} times less accurate",
        f"within {position_mm:.1f} mm and {angle_deg:.2f} degree of RK4 at 1 ms",
        f"costs {one[2]:.2f} us per vehicle",
        f"as much for one RK4 step ({one[1]:.1f} us) as for ten ({rk4_10[1]:.1f} us),"
        f" {rk4_10[0] / one[0]:g} times the derivative evaluations",
        f"at a spin of {slow['spin_rad_s']:.1f} rad/s conserves the inertial angular momentum to"
        f" {sci(slow['momentum_relative_change'])} and tracks the attitude to"
        f" {sci(slow['attitude_error_deg'])} degrees; at {fast['spin_rad_s']:.0f} rad/s, to"
        f" {sci(fast['momentum_relative_change'])} and {fast['attitude_error_deg']:.3f} degrees",
        f"converges at fourth order too ({lag_halving.pop()} per halving), {sci(one[7])} m and"
        f" {sci(one[8])} degrees with one step",
    ]


def paper_reproduction_phrases() -> list[str]:
    n = result_json("reproduction/numbers.json")
    c = result_json("controller_study.json")
    m = result_json("model_study.json")
    s3, s4, s51 = n["section3"], n["section4"], n["section5_1"]
    p52 = n["section5_2"]["paper_phi_table3"]
    sh52 = n["section5_2"]["corrected_phi_shipped"]
    rates = n["hover_decay_rates_1_per_s_at_100Hz"]

    def rate_row(name):
        r = rates[name]
        return " | ".join(f"{r[k]:.2f} /s" for k in ("x", "y", "z", "psi"))

    profile_error = max(
        abs(v["closed_form"] - v["sampled"])
        for v in s51.values()
        if isinstance(v, dict) and "sampled" in v
    )
    params = QuadParams()
    coasting = math.degrees(
        math.atan(params.Ax * s51["plateau_velocity_m_s"]["closed_form"] / (params.m * params.g))
    )
    closed = {
        k: s51[k]["closed_form"]
        for k in ("peak_jerk_m_s3", "peak_acceleration_m_s2", "plateau_velocity_m_s", "leg_length_m")
    }
    hz = c["rate_100hz"]
    c52 = c["section5_2"]
    over = c52["corrected_phi_table3_error_first_over_s"]
    t1, t3, cf, env = c["table1"], c["table3"], c["crazyflie21"], c["crazyflie21_env"]
    growth = {f"{v:.2f}" for v in t3["z_growth_rate_1_per_s"].values()}
    assert len(growth) == 1 and set(t3["z_growth_rate_1_per_s"]) >= {"1 ms", "20 ms"}
    assert (t1["plant_variants"]["worst_plant"], t1["plant_variants"]["worst_block"]) == (
        "mass x1.2",
        "z",
    )
    assert (cf["plant_variants"]["worst_plant"], cf["plant_variants"]["worst_block"]) == (
        "motor lag 102 ms",
        "x",
    )
    shipped_cf = cf["shipped_gains_plant_variants"]
    assert (shipped_cf["worst_plant"], shipped_cf["worst_block"]) == ("inertia x2", "x")
    assert f"{coasting:.2f}" == f"{c['section5_1']['theta_at_3s_deg']:.2f}"  # "= atan(A_x V / m g)"
    tracker = c["checkpoint_tracker"]
    course = {f"{v:.2f}" for v in tracker["default_course_s"].values()}
    assert len(course) == 1  # "in every action mode"
    in_wind = tracker["in_wind_s"].values()
    cf_nominal = cf["nominal_decay_rates_1_per_s"]

    def gains(t):
        return (
            f"{t['k_p']:.2f} / {t['k_d']:.2f} / {t['k_dd']:.2f}, attitude {t['att_p']:.1f} /"
            f" {t['att_d']:.1f}, z {t['z_p']:.2f} / {t['z_d']:.2f} / {t['z_dd']:.2f}, yaw"
            f" {t['yaw_p']:.1f} / {t['yaw_d']:.1f}"
        )

    a0, a1 = tuning("tuning-luukkonen2011-seed0.txt"), tuning("tuning-luukkonen2011-seed1.txt")
    b0, b1 = tuning("tuning-crazyflie21-seed0.txt"), tuning("tuning-crazyflie21-seed1.txt")
    return [
        # Section 3
        f"about 0.083 m in Figure 3 (E11) | {s3['climb_0_to_0.5s_m']:.4f} m |",
        f"| about 25 deg | {s3['phi_at_1.0s_deg']:.1f} deg |",
        f"| about 22 deg | {s3['theta_at_1.5s_deg']:.1f} deg |",
        f"| +10.6 deg (E3) | {s3['psi_change_during_pitch_deg']:+.2f} deg |",
        f"(E3; the text says +10 deg) | {s3['psi_change_during_yaw_deg']:.2f} deg |",
        "| ({:.2f}, {:.2f}, {:.2f}) m at 2 s |".format(*s3["position_at_2s_m"]),
        # Section 4
        f"z(5 s) = {s4['z_at_5s_m']:.3f} m, z(10 s) = {s4['final_position_m'][2]:.3f} m; every angle"
        f" within {s4['max_abs_angle_after_5s_deg']:.2f} deg after 5 s",
        f"| {s4['x_at_5s_m']:.3f} m at 5 s, {s4['final_position_m'][0]:.3f} m at 10 s |",
        f"| {s4['y_at_5s_m']:.3f} m at 5 s, {s4['final_position_m'][1]:.3f} m at 10 s |",
        # Section 5.1
        f"all matched by the sampled profile to {ceil_sci(profile_error)} or better",
        f"| 2ab/pi | {closed['peak_jerk_m_s3']:.4f} m/s^3 |",
        f"| {closed['peak_acceleration_m_s2']:.4f} m/s^2 |",
        f"| {closed['plateau_velocity_m_s']:.4f} m/s |",
        f"| D = 3ab^3 (pi^2 + 4)(4b + c)/pi^3 | {closed['leg_length_m']:.4f} m |",
        f"| about 0.67 m | {s51['open_loop_final_x_m']:.4f} m |",
        f"below {ceil_sci(max(s51['open_loop_max_abs_y_m'], s51['open_loop_max_abs_z_m']))} m"
        " (the rotor",
        f"within {s51['omega_1_3_max_deviation_from_hover_rad_s']:.2f} rad/s of hover"
        f" ({m['luukkonen2011']['hover_omega_rad_s']:.2f} rad/s)",
        f"equal, within {s51['omega_2_4_max_deviation_from_hover_rad_s']:.2f} rad/s of hover",
        f"peak {s51['max_theta_deg']:.2f} deg; {c['section5_1']['theta_at_3s_deg']:.2f} deg while"
        f" coasting (at 3 s, `section5_1` of `controller_study.json`) = atan(A_x V / m g)",
        # Section 5.2
        f"| {p52['x_peak_m']:.3f} m at {p52['x_peak_time_s']:.2f} s | "
        + ", ".join(f"{v:.3f}" for v in p52["max_abs_error_m"])
        + " m | "
        + ", ".join(f"{v:.3f}" for v in p52["max_abs_error_after_10s_m"])
        + f" m | x and z follow; y overshoots to {c52['paper_phi_table3_y_peak_m']:.2f} m",
        f"y error 0.5 m at {over['0.5 m']['y']:.1f} s, 1 m at {over['1 m']['y']:.1f} s; x and z follow"
        f" until y drags them off (errors of 1 m at {over['1 m']['z']:.1f} s in z,"
        f" {over['1 m']['x']:.1f} s in x); 20 m off at {c52['corrected_phi_table3_stops_at_s']:.1f} s",
        f"| {sh52['x_peak_m']:.3f} m at {sh52['x_peak_time_s']:.2f} s | "
        + ", ".join(f"{v:.3f}" for v in sh52["max_abs_error_m"])
        + " m | "
        + ", ".join(sci(v) for v in sh52["max_abs_error_after_10s_m"])
        + " m | all three follow |",
        # 100 Hz
        f"moves by more than {100 * hz['largest_change_of_a_position_figure_m']:.1f} cm",
        f"x(5 s) = {hz['section4']['x_at_5s_m']:.3f} m, y(5 s) = {hz['section4']['y_at_5s_m']:.3f} m;"
        f" Section 5.2: x peaks at {hz['section5_2']['paper_phi_table3']['x_peak_m']:.3f} m at"
        f" {hz['section5_2']['paper_phi_table3']['x_peak_time_s']:.2f} s",
        # E12 and K_z,DD
        f"| printed phi, Table 3 | {rate_row('paper_phi_table3')} |",
        "| corrected phi, Table 3 | {:.2f} /s | **{:.2f} /s** | {:.2f} /s | {:.2f} /s |".format(
            *(rates["corrected_phi_table3"][k] for k in ("x", "y", "z", "psi"))
        ),
        f"| corrected phi, shipped | {rate_row('corrected_phi_shipped')} |",
        f"stable for K_y,P below {t3['largest_stable_k_y_p']['corrected_phi']:.2f} with Table 3's other"
        f" gains; with the printed phi, below {t3['largest_stable_k_y_p']['paper_phi']:.1f}",
        f"has a pole at {t3['z_pole_100Hz']:.4f} at 100 Hz (and the same growth rate,"
        f" {growth.pop()} /s, at controller periods from 1 to 20 ms)",
        f"grows by a factor e every {t3['z_e_folding_time_s']:.1f} s from whatever seeds it",
        f"the pole moves to {t3['z_pole_100Hz_mass_x0.8']:.2f} and the mode grows by a factor e every"
        f" {t3['z_e_folding_time_mass_x0.8_s']:.3f} s",
        f"K_z,DD below {t3['largest_stable_k_z_dd']['nominal']:.3f} removes it on the nominal vehicle,"
        f" below {t3['largest_stable_k_z_dd']['mass x0.8']:.3f} also",
        # the searches and the shipped gains
        f"ends at K_P = {a0['k_p']:.2f}, K_D = {a0['k_d']:.2f}, K_DD = {a0['k_dd']:.2f} (x, y), attitude"
        f" {a0['att_p']:.1f} / {a0['att_d']:.1f}, z {a0['z_p']:.2f} / {a0['z_d']:.2f} /"
        f" {a0['z_dd']:.2f}, yaw {a0['yaw_p']:.1f} / {a0['yaw_d']:.1f}, with a worst-case decay rate"
        f" of {a0['rate']:.2f} /s",
        f"at K_P = {a1['k_p']:.2f}, K_D = {a1['k_d']:.2f}, K_DD = {a1['k_dd']:.2f}, attitude"
        f" {a1['att_p']:.1f} / {a1['att_d']:.1f}, z {a1['z_p']:.2f} / {a1['z_d']:.2f} /"
        f" {a1['z_dd']:.2f}, yaw {a1['yaw_p']:.1f} / {a1['yaw_d']:.1f}, {a1['rate']:.2f} /s",
        f"worst-case decay rate of {t1['plant_variants']['worst']:.2f} /s (z on the heavier vehicle)"
        f" instead of {a0['rate']:.2f}",
        f"damping ratios of {t1['damping_ratio_nominal']['x']:.2f} (x, y) and"
        f" {t1['damping_ratio_nominal']['z']:.2f} (z)",
        f"up to a motor lag of {t1['longest_stable_motor_lag_s']:.2f} s, and the steady offset",
        f"{100 * t1['wind_1m_s_offset_m']:.1f} cm at a 1 m/s wind ({t1['wind_1m_s_force_N']:.2f} N)"
        f" instead of Table 3's {100 * t3['wind_1m_s_offset_x_m']:.1f} cm",
        # the Crazyflie
        f"A / m = {m['crazyflie21']['drag_per_mass_1_per_s']:.2f} /s on the Crazyflie,"
        f" {m['luukkonen2011']['drag_per_mass_1_per_s']:.2f} /s on Table 1",
        f"the altitude is within {100 * env['stabiliser']['max_abs_z_m']:.1f} cm and the angles within"
        f" {env['stabiliser']['max_abs_angle_deg']:.2f} degrees after 5 s"
        f" ({env['stabiliser_without_motor_lag']['max_abs_angle_deg']:.2f} degrees without the lag",
        f"x drifts {env['stabiliser']['x_at_10s_m']:.2f} m in 10 s where Table 1's drifts"
        f" {env['stabiliser_table1']['x_at_10s_m']:.2f} m",
        f"ends at K_P = {b0['k_p']:.2f}, K_D = {b0['k_d']:.2f}, K_DD = {b0['k_dd']:.2f} (x, y), attitude"
        f" {b0['att_p']:.1f} / {b0['att_d']:.1f}, z {b0['z_p']:.2f} / {b0['z_d']:.2f} /"
        f" {b0['z_dd']:.2f}, yaw {b0['yaw_p']:.1f} / {b0['yaw_d']:.1f}, a worst-case decay rate of"
        f" {b0['rate']:.2f} /s",
        f"at {gains(b1)}, {b1['rate']:.2f} /s",
        f"Worst-case decay rate {cf['plant_variants']['worst']:.2f} /s (x with the 102 ms lag), nominal"
        f" {cf_nominal['x']:.2f} /s (x, y), {cf_nominal['z']:.2f} /s (z), {cf_nominal['psi']:.2f} /s"
        f" (yaw), damping ratios of the slowest modes {cf['damping_ratio_nominal']['x']:.2f} (x, y)"
        f" and {cf['damping_ratio_nominal']['z']:.2f} (z)",
        f"up to a motor lag of {cf['longest_stable_motor_lag_s']:.2f} s. `SHIPPED` on the Crazyflie"
        f" would give {shipped_cf['worst']:.2f} /s (x with twice the inertia)",
        f"holds the position within {sci(env['cascade']['max_abs_position_m'])} m and the angles"
        f" within {env['cascade']['max_abs_angle_deg']:.4f} degrees after 5 s",
        # the checkpoint tracker
        f"reaches the last checkpoint in {course.pop()} s in every action mode, and in"
        f" {min(in_wind):.2f} to {max(in_wind):.2f} s with a {tracker['wind_speed_m_s']:.1f} m/s wind"
        f" and {tracker['wind']['gust_std']:.1f} m/s gusts on seeds 0-2",
        f"r m K_P / A = {tracker['steady_wind_limit_m_s']:.2f} m/s keeps it out of the checkpoints'"
        f" reach radius r = {tracker['reach_radius_m']:.1f} m",
    ]


def model_phrases() -> list[str]:
    m = result_json("model_study.json")
    cf, t1 = m["crazyflie21"], m["luukkonen2011"]
    agreement = m["newton_euler_vs_euler_lagrange"]
    s3, sine = section3_table("section3.txt"), section3_table("section3-sine.txt")
    psi = result_json("reproduction/numbers.json")["section3"]
    pitch, yaw = psi["psi_change_during_pitch_deg"], psi["psi_change_during_yaw_deg"]
    x, y, z = (float(v) for v in s3["2.00"][:3])
    return [
        f"{sci(max(agreement['table1'], agreement['asymmetric']))} relative at most"
        " (docs/results/model_study.json",
        f"thrust-to-weight {t1['thrust_to_weight']:.2f}: docs/results/model_study.json",
        f"l / sqrt(2) = {cf['x_mixer_arm_mm']:.1f} mm about body x and y",
        f"omega_min^2) = {cf['max_roll_torque_mNm']:.1f} mN m)",
        f"sqrt(2) times that ({cf['diagonal_roll_torque_mNm']:.1f} mN m",
        f"Ixx and Iyy {cf['Iyy_over_Ixx_minus_1_percent']:.2f} % apart the 45-degree turn changes the"
        f" diagonal by {cf['turned_45deg_inertia_change_percent']:.2f} %",
        f"| {cf['hover_omega_rad_s']:.1f} rad/s, {cf['hover_omega_rpm']:,.0f} rpm;"
        f" {100 * cf['hover_pwm_fraction']:.0f} % PWM on Foerster's map |",
        f"| {cf['thrust_to_weight']:.2f} ({cf['max_thrust_N']:.3f} N against {cf['weight_N']:.3f} N) |",
        f"| b/k | {cf['b_over_k_mm']:.3f} mm |",
        f"at 15,924 rpm it predicts {cf['thrust_at_bitcraze_table_rpm_g']:.1f} g",
        f"| {s3['0.50'][2]} m (Figure 2 schedule), {sine['0.50'][2]} m (pure sine) |",
        f"| approx. 25 deg | {s3['1.00'][3]} deg |",
        f"| approx. 22 deg | {s3['1.50'][4]} deg |",
        f"| +10.6 deg (E3) | {pitch:+.2f} deg |",
        f"| -4.5 deg (E3) | {yaw:.2f} deg |",
        f"at 2 s: x = {x:.2f} m, y = {y:.2f} m, z = {z:.2f} m |",
        f"(simulated: {pitch:+.2f}, {yaw:.2f})",
        f"climbs {s3['0.50'][2]} m with the Figure 2 schedule ({sine['0.50'][2]} m with a pure sine)",
    ]


def integral_study() -> dict:
    """(suite, variant) -> (RMS error [m], crash rate [%], final error [mm]) of
    ``integral_study.txt`` (fixed-width columns: suite, variant, then the figures)."""
    rows = {}
    for line in result_text("integral_study.txt").splitlines():
        if not line.startswith("hover"):
            continue
        rms, crashes, final = line[43:].split()
        rows[line[:13].strip(), line[13:43].strip()] = (rms, crashes.rstrip("%"), final)
    return rows


def baselines_phrases() -> list[str]:
    study = integral_study()
    suites = ("hover", "hover_wind", "hover_heavy", "hover_light")

    def row(label: str, variant: str) -> str:
        cells = []
        for suite in suites:
            rms, crashes, _ = study[suite, variant]
            cells.append(rms if crashes == "0" else f"{rms} ({crashes} % crash)")
        return f"| {label} | " + " | ".join(cells) + " |"

    bench = result_json("benchmark.json")["suites"]

    def span(policies, suites_, key, digits=2):
        values = [bench[x]["policies"][p][key] for p in policies for x in suites_]
        return f"{min(values):.{digits}f}-{max(values):.{digits}f}"

    masses = ("hover_heavy", "hover_light")
    checkpoints = ("checkpoint_L", "checkpoint_random", "checkpoint_wind")
    final = {p: span([p], masses, "final_error_mean", 4) for p in
             ("lqr", "mpc", "cascade", "lqr_integral", "mpc_integral")}  # fmt: skip
    assert final["lqr"] == final["mpc"] and final["lqr_integral"] == final["mpc_integral"]
    one = {p: 1000 * float(final[p].split("-")[0]) for p in final}
    hover = bench["hover"]["policies"]
    quoted = [
        f"they end {one['lqr']:.1f} mm off the target where the cascade ends {one['cascade']:.1f} mm"
        f" off, and with integral action (`lqr_integral`, `mpc_integral`) {one['lqr_integral']:.1f}"
        " mm off",
        f"complete every course in {span(['lqr', 'mpc'], checkpoints, 'completion_time_mean')} s,"
        f" against the cascade's {span(['cascade'], checkpoints, 'completion_time_mean')} s and"
        f" ppo-checkpoint's {span(['ppo-checkpoint'], checkpoints, 'completion_time_mean')} s",
        f"({hover['lqr']['effort_mean']:.1f} against {hover['cascade']['effort_mean']:.1f} rad/s on"
        " hover)",
    ]
    mpc = [study[suite, "mpc, L 0.2, r 0.1 (shipped)"][0] for suite in suites]
    plain = [study[suite, "mpc, none"][0] for suite in suites]
    shipped = "L 0.2, r 0.1 (shipped)"
    wind = float(study["hover_wind", shipped][0]) / float(study["hover_wind", "none"][0]) - 1
    wind_final = [float(study["hover_wind", v][2]) for v in ("none", shipped)]
    return [
        row("none", "none"),
        row("L 0.2 m s, everywhere", "L 0.2, everywhere"),
        row("L 0.2 m s, within 0.1 m (shipped)", shipped),
        f"| the same, the MPC | {mpc[0]} (none: {plain[0]}) | {mpc[1]} (none: {plain[1]}) |"
        f" {mpc[2]} ({plain[2]}) | {mpc[3]} ({plain[3]}) |",
        f"removes the mass offset ({study['hover_heavy', 'none'][2]} mm to"
        f" {study['hover_heavy', shipped][2]} mm)",
        f"cuts the RMS error by {-100 * wind:.0f} % and the final error from"
        f" {wind_final[0]:.0f} to {wind_final[1]:.0f} mm",
        f"({study['hover_wind', 'L 0.2, r 0.05'][0]} m in wind)",
        *quoted,
    ]


def export_table() -> dict:
    """export.txt (benchmarks/export.py): the agreement line, the sizes [bytes] and the times,
    (case, batch) -> (us/call, us/obs, x torch), as printed."""
    text = result_text("export.txt")
    agreement = re.search(r"^max \|action - torch's\| on \d+ observations: (.+)$", text, re.M)
    sizes = {name.strip(): value for name, value in
             re.findall(r"^(\S.*?\))\s+([\d,]+)$", text, flags=re.M)}  # fmt: skip
    times = {}
    for name, batch, call, per, ratio in re.findall(
        r"^(\S.*?)\s+(1|1000)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$", text, flags=re.M
    ):
        times[name.strip(), int(batch)] = (float(call), float(per), ratio)  # x torch as printed
    actor = re.search(r"^ppo-hover: .*, actor (.+) \((\d+) parameters\)$", text, re.M)
    return {"agreement": agreement.group(1), "sizes": sizes, "times": times,
            "actor": actor.group(1), "parameters": actor.group(2)}  # fmt: skip


def export_phrases() -> list[str]:
    table = export_table()
    sizes, times = table["sizes"], table["times"]

    def cells(case: str) -> str:
        (call, _, one), (_, per, many) = times[case, 1], times[case, 1000]
        first = f"{call:.0f}" if call >= 10 else f"{call:.1f}"  # two or three digits, as the doc
        second = f"{per:.2f}" if per < 1 else f"{per:.1f}"
        return f"{first} | {one} | {second} | {many}"

    c_time = times["C, timed in C", 1]
    ratios = [float(times[case, 1][2]) for case in ("numpy", "onnx (onnxruntime)", "C, timed in C")]
    return [
        f"`ppo-hover` ({table['actor']}, {table['parameters']} parameters) on this project's",
        f"the largest differences from the torch agent's actions are {table['agreement']}",
        f"| torch (SB3 `predict`), `policy.safetensors` | {sizes['torch (policy.safetensors)']}"
        f" (with the value network) | {cells('torch (SB3 predict)')} |",
        f"| numpy, `policy.npz` | {sizes['numpy (policy.npz)']} | {cells('numpy')} |",
        f"| ONNX (onnxruntime), `policy.onnx` | {sizes['onnx (policy.onnx)']} |"
        f" {cells('onnx (onnxruntime)')} |",
        f"| C, through ctypes | {sizes['C object (-O2)']} (object, `-O2`; source"
        f" {sizes['C source (.h + .c)']}) | {cells('C, ctypes')} |",
        f"| C, timed in C | | {c_time[0]:.1f} | {c_time[2]} | {times['C, timed in C', 1000][1]:.1f}"
        f" | {times['C, timed in C', 1000][2]} |",
        f"every export is {math.floor(min(ratios) + 0.5)}-{math.floor(max(ratios) + 0.5)} times"
        " faster than SB3's `predict`",
    ]


PHRASES = {
    "baselines.md": baselines_phrases,
    "reliability.md": reliability_phrases,
    "integration.md": integration_phrases,
    "paper-reproduction.md": paper_reproduction_phrases,
    "model.md": model_phrases,
    "export.md": export_phrases,
}


@pytest.mark.parametrize("name", PHRASES)
def test_the_docs_quote_their_results(name):
    assert missing(doc(name), PHRASES[name]()) == []


def test_the_soak_output_is_quoted_verbatim():
    assert "```\n" + result_text("soak.txt") + "```" in doc("reliability.md")


@pytest.mark.parametrize("name", PHRASES)
def test_an_edited_figure_is_caught(name):
    # each phrase quotes a figure: with one digit of it changed in the doc, the phrase goes missing
    body = normalised(doc(name))
    for phrase in PHRASES[name]():
        quoted = normalised(phrase)
        digit = re.search(r"\d", quoted)
        assert digit, f"no figure in {phrase!r}"
        at = body.index(quoted) + digit.start()
        edited = body[:at] + str((int(body[at]) + 1) % 10) + body[at + 1 :]
        assert missing(edited, [phrase]) == [phrase], phrase


def test_every_result_file_the_readme_lists_is_there():
    table = (RESULTS / "README.md").read_text().split("| file |")[1].split("\n\n")[0]
    listed = re.findall(r"^\| `([^`]+)` \|", table, flags=re.M)
    assert len(listed) >= 10
    assert [name for name in listed if not (RESULTS / name).is_file()] == []
