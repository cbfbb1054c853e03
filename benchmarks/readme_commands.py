"""Runs every command the README documents, with tiny budgets, from a new folder outside the clone,
as a user of the installed quadenv types them; prints each one's result and time.

    python benchmarks/readme_commands.py          # 14 minutes on 2 busy cores; needs every extra
    python benchmarks/readme_commands.py --keep   # keep the folder with the runs and outputs

It uses the ``quadenv`` and ``python`` of the interpreter that runs it (an installed quadenv with
the train, plot, zoo and sweep extras: the README's second Quick-start command). The commands are
the README's own lines (its bash blocks after the Quick start and the inline ``quadenv section3``
and ``quadenv reproduce``) with options that shrink their budgets appended; the script fails when
a README command is not in :data:`COMMANDS` or a command there is no longer in the README. The
README's Python blocks run in order in one interpreter, as a reader runs them one after the other,
the SB3 block's ``model.learn(3_000_000)`` cut to one rollout. The rl-zoo3 command's
``--conf-file configs/rl_zoo3/ppo.yml`` names the clone's file. The Quick-start commands
themselves (install, ``quadenv benchmark``, ``pytest``) are what ``.ci/run`` runs.
"""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
README = REPOSITORY / "README.md"

# training with a few thousand steps (the tests' tiny budget)
TINY_TRAIN = [
    "timesteps=1024", "num_envs=4", "eval.freq=512", "eval.episodes=2", "checkpoint_freq=0",
    "progress_bar=false", "hyperparams.n_steps=128", "hyperparams.batch_size=256",
    "hyperparams.n_epochs=1",
]  # fmt: skip
TINY_SWEEP = ["--set", f"overrides=[{','.join(TINY_TRAIN)}]"]
# and its evolution strategies, where the config has them (train/ppo-hover)
TINY_FINETUNE = [
    "finetune.iterations=2", "finetune.pairs=2", "finetune.episodes=2", "finetune.eval_every=1",
]  # fmt: skip
# (the README's command, what is appended to shrink its budget); in the README's order
COMMANDS = (
    ("quadenv train --config train/ppo-hover",
     [a for kv in TINY_TRAIN + TINY_FINETUNE for a in ("--set", kv)]),
    ("quadenv eval runs/ppo-hover-s0 cascade", ["--episodes", "2"]),
    ("quadenv benchmark", ["--episodes", "2"]),
    ("quadenv record --policy ppo-hover --out hover.mp4", ["--steps", "50"]),
    ("quadenv train --config train/hover-fast", [a for kv in TINY_TRAIN for a in ("--set", kv)]),
    ("quadenv train --config train/checkpoint-fast",
     [a for kv in TINY_TRAIN for a in ("--set", kv)]),
    ("quadenv train --config train/track-fast", [a for kv in TINY_TRAIN for a in ("--set", kv)]),
    ("python benchmarks/training.py", ["--quick"]),
    ("quadenv sweep --config sweep/ppo-hover",
     [*TINY_SWEEP, "--set", "num_samples=2", "--set", "grace_period=512"]),
    ("quadenv sweep --config sweep/ppo-hover-seeds",
     [*TINY_SWEEP, "--set", "space={seed: {grid: [0, 1]}}"]),
    ("python -m rl_zoo3.train --algo ppo --env quadenv/Hover-v0 --gym-packages quadenv"
     " --conf-file configs/rl_zoo3/ppo.yml"
     " --eval-env-kwargs action_mode:\"'thrust_rates'\" include_last_action:True",
     ["-n", "256", "--eval-freq", "128", "--eval-episodes", "1", "--device", "cpu",
      "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64"]),
    ("quadenv section3", []),
    ("quadenv reproduce", []),
)  # fmt: skip
INLINE = ("quadenv section3", "quadenv reproduce")  # named in the README's text, not in a block
LEARN = ("model.learn(400_000)", "model.learn(8192)")  # one rollout (64 envs x 128 steps)

SESSION = r"""
import sys, traceback
blocks = [open(path).read() for path in sys.argv[1:]]
session = {"__name__": "__main__"}
failed = 0
for i, block in enumerate(blocks, 1):
    try:
        exec(compile(block, f"README python block {i}", "exec"), session)
        print(f"README python block {i}: ok")
    except Exception:
        failed += 1
        print(f"README python block {i}: FAIL")
        traceback.print_exc()
sys.exit(1 if failed else 0)
"""


def readme_blocks(language: str) -> list[str]:
    """The README's fenced blocks of ``language``, after its Quick start."""
    text = README.read_text()
    text = text[text.index("## Quick start") :]
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)


def readme_commands() -> list[str]:
    """The README's shell commands after its Quick start (continuations joined, comments and the
    Quick start's install lines dropped)."""
    commands = []
    for block in readme_blocks("bash"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line and "pip install" not in line:
                commands.append(" ".join(line.split()))
    return commands


def check_coverage() -> list[str]:
    """What the README and COMMANDS disagree on, in words."""
    documented = readme_commands()
    listed = [readme for readme, _ in COMMANDS if readme not in INLINE]
    text = README.read_text()
    problems = [f"README command not run here: {c}" for c in documented if c not in listed]
    problems += [f"no longer in the README: {c}" for c in listed if c not in documented]
    problems += [f"no longer in the README: {c}" for c in INLINE if f"`{c}`" not in text]
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", help="the folder to run in (default: a new temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the folder afterwards")
    args = parser.parse_args(argv)

    problems = check_coverage()
    for problem in problems:
        print(problem)
    if problems:
        return 1
    work = Path(args.work or tempfile.mkdtemp(prefix="quadenv-readme-")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    if work.is_relative_to(REPOSITORY):
        parser.error(f"--work must be outside the clone ({REPOSITORY})")
    bin_dir = Path(sys.executable).parent
    rows = []
    t_all = time.perf_counter()
    try:
        for readme, extra in COMMANDS:
            words = shlex.split(readme)
            if words[0] == "quadenv":
                words[0] = str(bin_dir / "quadenv")
            elif words[0] == "python":
                words[0] = sys.executable
            words = [str(REPOSITORY / w) if w.startswith(("configs/", "benchmarks/")) else w
                     for w in words]  # fmt: skip
            rows.append((readme, *run([*words, *extra], work)))

        blocks = readme_blocks("python")
        if not any(LEARN[0] in block for block in blocks):
            print(f"no README python block holds {LEARN[0]}: update LEARN")
            rows.append(("README python blocks", "FAIL", 0.0))
        paths = []
        for i, block in enumerate(blocks, 1):
            paths.append(work / f"readme_block_{i}.py")
            paths[-1].write_text(block.replace(*LEARN))
        rows.append((f"README python blocks 1-{len(blocks)}, one session",
                     *run([sys.executable, "-c", SESSION, *map(str, paths)], work)))  # fmt: skip
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)

    print(f"README commands from {work} ({'kept' if args.keep else 'removed'}), with {sys.executable}:")
    print()
    print("| command | result | s |")
    print("|---|---|---|")
    for command, result, seconds in rows:
        print(f"| `{command}` | {result} | {seconds:.0f} |")
    ok = sum(result == "ok" for _, result, _ in rows)
    print(f"\n{ok} of {len(rows)} ok in {time.perf_counter() - t_all:.0f} s")
    return 0 if ok == len(rows) else 1


def run(command: list[str], cwd: Path) -> tuple[str, float]:
    """Run ``command`` in ``cwd``: ("ok" or "FAIL", seconds); a failure's output is printed."""
    t0 = time.perf_counter()
    out = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=1200, check=False)
    seconds = time.perf_counter() - t0
    if out.returncode != 0:
        print(f"FAIL ({out.returncode}): {shlex.join(command)}")
        print(out.stdout[-3000:] + out.stderr[-5000:])
        return "FAIL", seconds
    return "ok", seconds


if __name__ == "__main__":
    sys.exit(main())
