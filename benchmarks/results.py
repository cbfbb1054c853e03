"""The published results: the README's figures, regenerated from the runs that measure them.

    python benchmarks/results.py                 # the benchmark and the throughput run, then the README
    python benchmarks/results.py --training      # and the fast configs' training runs (minutes)
    python benchmarks/results.py --readme        # only the README's tables, from docs/results/
    python benchmarks/results.py --check         # exit 1 where the README differs from docs/results/

writes to ``docs/results/``:

``benchmark.json``, ``benchmark.md``, ``*.png``
    ``quadenv benchmark`` with its default config (every shipped agent and baseline on every
    suite, 100 episodes per suite on seeds 100000-100099), ``out=docs/results``;
``throughput.txt``
    ``python benchmarks/throughput.py`` (its whole output);
``training.json``, ``training.txt``, ``training-*.png``
    ``python benchmarks/training.py`` over the fast configs (``--training``: 5 seeds of hover-fast,
    3 of the others; minutes);
``variants.json``
    ``python benchmarks/training.py`` over docs/training.md's variants (``--variants``);

and rewrites the README's generated blocks, between ``<!-- results:NAME -->`` and
``<!-- /results:NAME -->``, from those files: ``benchmark`` (the summary table of every suite,
:func:`quadenv.train.benchmark.summary_table`), ``losses`` (every suite where a shipped agent is
not the best, with both figures), ``agents`` (the shipped agents' training records, from their
``agent.json``), ``training`` (the fast configs' times per seed) and ``throughput`` (the vector
and single env rates). ``tests/test_results.py`` checks that the README's blocks are what the
committed files give, so a figure in them is never typed by hand. docs/training.md's
``variants`` block and docs/baselines.md's ``baselines`` block (the baselines' RMS errors on Table
1's vehicle, from ``benchmark.json``) are rebuilt and checked the same way. Run it on a quiet
machine: the files record the machine, the versions and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
README = ROOT / "README.md"
TRAINING_DOC = ROOT / "docs" / "training.md"
BASELINES_DOC = ROOT / "docs" / "baselines.md"


def block(text: str, name: str) -> str | None:
    """The content of the generated block ``name`` of ``text`` (None where it has none)."""
    match = re.search(rf"<!-- results:{name} -->\n(.*?)<!-- /results:{name} -->", text, re.S)
    return None if match is None else match.group(1)


def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with the block ``name`` holding ``content``; ValueError where it has no block."""
    if block(text, name) is None:
        raise ValueError(f"README.md has no <!-- results:{name} --> block")
    return re.sub(rf"(<!-- results:{name} -->\n).*?(<!-- /results:{name} -->)",
                  lambda m: m.group(1) + content + m.group(2), text, flags=re.S)  # fmt: skip


def benchmark_block(results: dict) -> str:
    """The README's benchmark block: where the figures come from, then the summary table."""
    from quadenv.train.benchmark import summary_table

    seeds = results["seeds"]
    machine = results["machine"]
    load = results.get("load") or {}
    shared = load.get("other_cores_busy")
    where = f"{machine['cpu']}, {machine['cores']} cores" + (
        "" if shared is None else f", other processes keeping {shared:.1f} cores busy meanwhile"
    )
    return (
        f"`quadenv benchmark`: {len(results['suites'])} suites, {results['config']['episodes']}"
        f" episodes each on seeds {seeds[0]}-{seeds[-1]} (no agent was trained or selected on"
        f" them); {results['env_steps'] / 1e6:.1f} M env steps in {results['wall_s']:.0f} s on"
        f" {where}. From `docs/results/benchmark.json` (`python benchmarks/results.py`).\n\n"
        + summary_table(results)
    )


def agents_block(root: Path = ROOT / "agents") -> str:
    """The README's shipped-agents block, from each agent's ``agent.json`` training record."""
    from quadenv.train.agents import shipped_agents

    lines = [
        "| agent | algorithm | task and interface | env steps | wall time (whole process) |"
        " machine, other processes' load | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, folder in shipped_agents().items():
        settings = json.loads((folder / "agent.json").read_text())
        record = settings.get("training") or {}
        kwargs = settings.get("env_kwargs") or {}
        interface = ", ".join(
            f"`{k}={v}`" for k, v in kwargs.items() if k in ("action_mode", "include_last_action")
        )
        extras = [k for k in kwargs if k not in ("action_mode", "include_last_action")]
        task = settings["env_id"].split("/")[-1] + (f" ({', '.join(extras)})" if extras else "")
        wall = record.get("process_wall_time_s") or record.get("wall_time_s")
        machine = (record.get("machine") or {}).get("cpu", "?")
        busy = (record.get("load") or {}).get("other_cores_busy")
        load = "" if busy is None else f", {busy:.1f} cores busy"
        command = record.get("command") or ""
        config = command.split("--config ")[1].split()[0] if "--config " in command else "?"
        steps = f"{record.get('env_steps', 0) / 1e6:.2f} M"
        cloned = record.get("pretrain")  # behaviour cloning's env steps, before the RL run's
        if cloned:
            steps += f" + {cloned['env_steps'] / 1e3:.0f} k cloning {cloned['teacher']}"
        evolved = record.get("finetune")  # evolution strategies' env steps, after the RL run's
        if evolved:
            steps += f" + {evolved['env_steps'] / 1e6:.0f} M evolution strategies"
        lines.append(
            f"| `{name}` | {record.get('algo', settings['algo'])} | {task}, {interface} |"
            f" {steps} | {'-' if wall is None else f'{wall:.0f} s'} |"
            f" {machine}{load} | `quadenv train --config {config}` |"
        )
    return "\n".join(lines) + "\n"


def losses_block(results: dict) -> str:
    """Every suite where a shipped agent is not the best policy by the headline score: the agent's
    figure against the best's, as a list (the README says where the agents lose)."""
    from quadenv.train.benchmark import HOVER_ID, SUMMARY_OMITS, describe_suite, headline_score

    lines = []
    for suite in results["suites"].values():
        ran = {
            p: m for p, m in suite["policies"].items() if "skipped" not in m and p not in SUMMARY_OMITS
        }
        agents = [p for p in ran if results["policies"][p]["kind"] == "agent"]
        if not agents:
            continue
        best = min(ran, key=lambda p: headline_score(ran[p], suite["headline"]))
        for agent in agents:
            if agent == best:
                continue
            lines.append(f"- {describe_suite(suite)}: `{agent}` {_figure(ran[agent], suite['headline'])}"
                         f" against `{best}`'s {_figure(ran[best], suite['headline'])}.")  # fmt: skip
        for agent in agents:
            m = ran[agent]
            if (
                suite["env_id"] == HOVER_ID
                and m["final_error_mean"] is not None
                and m["final_error_mean"] > 0.005
            ):
                off = 1000 * m["final_error_mean"]
                others = [ran[p]["final_error_mean"] for p in ran if p not in agents]
                least = min((f for f in others if f is not None), default=None)
                beside = "" if least is None else f"; the baselines' least: {1000 * least:.1f} mm"
                lines.append(f"- {describe_suite(suite)}: `{agent}` ends {off:.1f} mm off the target"
                             f" on average (the aim: under 5 mm{beside}).")  # fmt: skip
    if not lines:
        return "Every shipped agent is the best policy on every suite of its task.\n"
    return "\n".join(lines) + "\n"


def _figure(m: dict, headline: str) -> str:
    crashes = f", {100 * m['crash_rate']:.0f} % crashes" if m["crash_rate"] else ""
    if headline == "completion_time":
        time = m["completion_time_mean"]
        return (f"{100 * m['success_rate']:.0f} % success, completion"
                f" {'-' if time is None else f'{time:.2f} s'}{crashes}")  # fmt: skip
    return f"{m['rms_error_mean']:.4f} m RMS{crashes}"


def training_block(data: dict) -> str:
    """The README's training block: per fast config and seed, the whole-process wall time, when it
    first beat the reference and the exported agent on the benchmark's suite, as
    ``benchmarks/training.py`` recorded them (``docs/results/training.json``)."""
    machine = data["machine"]
    lines = [
        f"`python benchmarks/training.py --config ...` on {machine['cpu']}, {machine['cores']} cores"
        " (`docs/results/training.json`): each seed a fresh `quadenv train` process, timed from its"
        " start to the exported agent; the agent flown on the benchmark's plain suite of its task.",
        "",
        "| config | seed | whole process [s] | env steps | first beats the reference [s] / [env steps]"
        " | agent on the suite | reference there | crashes | others busy [cores] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for study in data["studies"]:
        unit = " s" if study["suite"].startswith("checkpoint") else " m"
        for run in study["runs"]:
            beat = "-"
            if run["beat_process_s"] is not None:
                beat = f"{run['beat_process_s']:.1f} / {run['beat_env_steps'] / 1e3:.0f} k"
            figure = run["agent_figure"]
            busy = (run["summary"].get("load") or {}).get("other_cores_busy")
            lines.append(
                f"| `{study['config']}` | {run['seed']} | {run['wall_s']:.1f} |"
                f" {run['summary']['env_steps'] / 1e3:.0f} k | {beat} |"
                f" {'-' if figure is None else f'{figure:.4f}{unit}'} |"
                f" {study['reference']} {study['reference_on_suite']:.4f}{unit} |"
                f" {100 * run['agent_metrics']['crash_rate']:.0f} % |"
                f" {'-' if busy is None else f'{busy:.2f}'} |"
            )
    return "\n".join(lines) + "\n"


# (README label, the throughput.txt line it reads, the column: env-steps/s or x CartPole)
THROUGHPUT_ROWS = (
    ("single env, `gymnasium.make`, thrust_rates", "Hover-v0 thrust_rates, gymnasium.make"),
    ("single env, `gymnasium.make`, Checkpoint-v0", "Checkpoint-v0, gymnasium.make"),
    ("CartPole-v1, `gymnasium.make` (reference)", "CartPole-v1, gymnasium.make"),
    ("vector env, N = 64", "vector env, N = 64"),
    ("vector env, N = 4096", "vector env, N = 4096"),
)


def throughput_block(text: str) -> str:
    """The README's throughput block: the rates of :data:`THROUGHPUT_ROWS` and the disturbance
    ratios, as ``benchmarks/throughput.py`` printed them."""
    machine = next((line.split(":", 1)[1].strip() for line in text.splitlines()
                    if line.startswith("machine:")), "?")  # fmt: skip
    lines = [
        f"`python benchmarks/throughput.py` on {machine} (`docs/results/throughput.txt`):",
        "",
        "| case | env-steps/s | x CartPole-v1 |",
        "|---|---|---|",
    ]
    for label, name in THROUGHPUT_ROWS:
        match = re.search(rf"^{re.escape(name)}\s+([\d,]+)\s+\d+%\s+([\d.]+)", text, re.M)
        if match is None:
            raise ValueError(f"throughput.txt has no line {name!r}")
        lines.append(f"| {label} | {match.group(1)} | {match.group(2)} |")
    lines += ["", "| with | time per step over the plain vector env's (N = 4096) |", "|---|---|"]
    for match in re.finditer(r"^  (\S.*?)\s{2,}[\d.e+]+ env-steps/s\s+([\d.]+)x the time of (.*?)\s{2}",
                             text, re.M):  # fmt: skip
        lines.append(f"| {match.group(1)} | {match.group(2)}x ({match.group(3)}) |")
    match = re.search(r"first step, cold: ([\d.]+) s", text)
    if match is not None:
        lines += ["", f"A fresh process's first single-env step: {match.group(1)} s."]
    return "\n".join(lines) + "\n"


# docs/baselines.md's results table: its suites of Table 1's vehicle and its policies, in order
BASELINE_SUITES = ("hover", "hover_wind", "hover_heavy", "hover_light", "track", "track_wind")
BASELINE_COLUMNS = ("cascade", "lqr", "mpc", "lqr_integral", "mpc_integral", "track_pd")


def baselines_block(data: dict) -> str:
    """docs/baselines.md's results table: the RMS error of each model-based baseline, the cascade,
    track_pd and the optimal-control bound on the suites of Table 1's vehicle, from
    ``benchmark.json`` ("-" where a policy does not fly a suite; the bound where it is cached)."""
    from quadenv.train.benchmark import describe_suite

    lines = [
        "| suite | " + " | ".join(BASELINE_COLUMNS) + " | bound |",
        "|---|" + "---|" * (len(BASELINE_COLUMNS) + 1),
    ]
    for name in BASELINE_SUITES:
        suite = data["suites"].get(name)
        if suite is None:
            continue
        cells = []
        for policy in BASELINE_COLUMNS:
            m = suite["policies"].get(policy)
            cells.append("-" if m is None or "skipped" in m else f"{m['rms_error_mean']:.4f}")
        bound = suite.get("bound")
        cells.append("-" if not bound else f"**{bound['rms_error_mean']:.4f}**")
        lines.append(f"| {describe_suite(suite)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def baselines_doc_text(text: str, results: Path = RESULTS) -> str:
    """docs/baselines.md with its results block rebuilt from ``results/benchmark.json``."""
    data = json.loads((results / "benchmark.json").read_text())
    return replace_block(text, "baselines", baselines_block(data))


def readme_text(readme: str, results: Path = RESULTS) -> str:
    """The README with its generated blocks rebuilt from the files in ``results``."""
    data = json.loads((results / "benchmark.json").read_text())
    readme = replace_block(readme, "benchmark", benchmark_block(data))
    readme = replace_block(readme, "losses", losses_block(data))
    readme = replace_block(readme, "agents", agents_block())
    training = results / "training.json"
    if training.is_file():
        readme = replace_block(readme, "training", training_block(json.loads(training.read_text())))
    throughput = results / "throughput.txt"
    if throughput.is_file():
        readme = replace_block(readme, "throughput", throughput_block(throughput.read_text()))
    return readme


def run_benchmark() -> None:
    from quadenv.train.benchmark import load_benchmark_config
    from quadenv.train.benchmark import run_benchmark as run

    run(load_benchmark_config(None, [f"out={RESULTS}"]))


def run_throughput(extra: Sequence[str]) -> None:
    command = [sys.executable, str(ROOT / "benchmarks" / "throughput.py"), *extra]
    out = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    (RESULTS / "throughput.txt").write_text(out.stdout)


# the fast configs and their training seeds: five on hover (the claim is about every seed), three
# on the others
FAST_CONFIGS = (
    ("train/hover-fast", (0, 1, 2, 3, 4)),
    ("train/checkpoint-fast", (0, 1, 2)),
    ("train/track-fast", (0, 1, 2)),
)


def run_training(only: Sequence[str] = ()) -> None:
    """``benchmarks/training.py`` per fast config (those named in ``only``, default all), one run
    each, merged into ``training.json`` (their studies, in FAST_CONFIGS' order, replacing those of
    the same configs) and ``training.txt`` (their outputs)."""
    path, text = RESULTS / "training.json", RESULTS / "training.txt"
    record = json.loads(path.read_text()) if path.is_file() else {"studies": []}
    outputs = dict(zip([st["config"] for st in record["studies"]],
                       text.read_text().split("\f\n"))) if text.is_file() else {}  # fmt: skip
    studies = {st["config"]: st for st in record["studies"]}
    for config, seeds in FAST_CONFIGS:
        if only and config not in only:
            continue
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, str(ROOT / "benchmarks" / "training.py"), "--out", out,
                       "--config", config, "--seeds", *map(str, seeds)]  # fmt: skip
            done = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
            data = json.loads((Path(out) / "training.json").read_text())
            shutil.copy(Path(out) / "training.png", RESULTS / f"training-{Path(config).name}.png")
        outputs[config] = done.stdout
        (study,) = data["studies"]
        studies[config] = {**study, "machine": data["machine"], "versions": data["versions"]}
        record["machine"], record["versions"] = data["machine"], data["versions"]
    order = [c for c, _ in FAST_CONFIGS if c in studies]
    record["studies"] = [studies[c] for c in order]
    path.write_text(json.dumps(record, indent=1, default=str) + "\n")
    text.write_text("\f\n".join(outputs[c] for c in order if c in outputs))


# docs/training.md's variants: (the config, its overrides, the seeds), each one training.py run,
# the whole budget whatever the machine's load (no time limit), so that the rows compare by steps
VARIANTS = (
    ("train/hover-fast", ("time_limit_s=null",), (0, 1, 2)),
    ("train/hover-fast", ("time_limit_s=null", "hyperparams.use_sde=false",
                          "hyperparams.policy_kwargs.log_std_init=-1"), (0, 1, 2)),
    ("train/hover-fast", ("time_limit_s=null", "hyperparams.learning_rate=lin_3e-4"), (0, 1, 2)),
    ("train/hover-fast", ("time_limit_s=null", "timesteps=1000000",
                          "hyperparams.learning_rate=lin_1e-3"), (0, 1, 2)),
)  # fmt: skip


def variants_block(studies: list[dict]) -> str:
    """docs/training.md's variants table: per training config and overrides, over its seeds, the
    whole-process wall time, the seeds that beat the reference on the benchmark's suite, and the
    agents' figures there."""
    lines = [
        "`python benchmarks/results.py --variants` (`benchmarks/training.py` per row;"
        " `docs/results/variants.json`): each seed a fresh `quadenv train` process, its exported"
        " agent on the benchmark's plain suite of its task (100 episodes), the reference on the"
        " same episodes.",
        "",
        "| config | overrides | seeds | whole process [s] | beat the reference | agent on the suite,"
        " per seed | reference | crashes | machine, others busy [cores] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for study in studies:
        runs = study["runs"]
        unit = " s" if study["suite"].startswith("checkpoint") else " m"
        walls = [r["wall_s"] for r in runs]
        figures = ", ".join(
            "-" if r["agent_figure"] is None else f"{r['agent_figure']:.3f}" for r in runs
        )
        crashes = max(r["agent_metrics"]["crash_rate"] for r in runs)
        busy = [(r["summary"].get("load") or {}).get("other_cores_busy") for r in runs]
        busy = [b for b in busy if b is not None]
        lines.append(
            f"| `{study['config']}` | {', '.join(f'`{o}`' for o in study['overrides']) or '-'} |"
            f" {len(runs)} | {min(walls):.0f}-{max(walls):.0f} |"
            f" {sum(r['beats_reference'] for r in runs)} of {len(runs)} | {figures}{unit} |"
            f" {study['reference']} {study['reference_on_suite']:.3f}{unit} |"
            f" up to {100 * crashes:.0f} % | {study['machine']['cpu']}"
            f"{f', {min(busy):.1f}-{max(busy):.1f}' if busy else ''} |"
        )
    return "\n".join(lines) + "\n"


def run_variants() -> None:
    studies = []
    for config, overrides, seeds in VARIANTS:
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, str(ROOT / "benchmarks" / "training.py"), "--out", out,
                       "--config", config, "--seeds", *map(str, seeds)]  # fmt: skip
            for override in overrides:
                command += ["--set", override]
            subprocess.run(command, check=True, cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
            data = json.loads((Path(out) / "training.json").read_text())
        for study in data["studies"]:
            studies.append({**study, "machine": data["machine"]})
    (RESULTS / "variants.json").write_text(json.dumps(studies, indent=1, default=str) + "\n")


def training_doc_text(text: str, results: Path = RESULTS) -> str:
    """docs/training.md with its variants block rebuilt from ``results/variants.json``."""
    variants = results / "variants.json"
    if not variants.is_file():
        return text
    return replace_block(text, "variants", variants_block(json.loads(variants.read_text())))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--readme", action="store_true", help="only rebuild the README from docs/results/")
    p.add_argument("--check", action="store_true", help="exit 1 where the README is not up to date")
    p.add_argument("--skip-throughput", action="store_true", help="no throughput run")
    p.add_argument("--training", action="store_true", help="run benchmarks/training.py too")
    p.add_argument("--skip-benchmark", action="store_true", help="no benchmark run")
    p.add_argument("--variants", action="store_true", help="run docs/training.md's variants too")
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="CONFIG",
        help="with --training: only this fast config (repeatable); the others' runs stay",
    )
    args, extra = p.parse_known_args(argv)
    if args.check:
        current, doc = README.read_text(), TRAINING_DOC.read_text()
        baselines = BASELINES_DOC.read_text()
        if (
            readme_text(current) != current
            or training_doc_text(doc) != doc
            or baselines_doc_text(baselines) != baselines
        ):
            print("README.md's, docs/training.md's or docs/baselines.md's generated blocks"
                  " differ from docs/results/: python benchmarks/results.py --readme",
                  file=sys.stderr)  # fmt: skip
            return 1
        print("README.md, docs/training.md and docs/baselines.md match docs/results/")
        return 0
    if not args.readme:
        RESULTS.mkdir(parents=True, exist_ok=True)
        if not args.skip_benchmark:
            run_benchmark()
        if args.training or args.only:
            run_training(args.only)
        if args.variants:
            run_variants()
        if not args.skip_throughput:
            run_throughput(extra)
    README.write_text(readme_text(README.read_text()))
    TRAINING_DOC.write_text(training_doc_text(TRAINING_DOC.read_text()))
    BASELINES_DOC.write_text(baselines_doc_text(BASELINES_DOC.read_text()))
    print(f"README.md, docs/training.md and docs/baselines.md rebuilt from {RESULTS.relative_to(ROOT)}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
