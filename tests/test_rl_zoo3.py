"""rl-zoo3 trains quadenv's envs, with the hyperparameters shipped in configs/rl_zoo3/ (tiny budgets).

Each run is rl-zoo3's own command line in a fresh process, as a user types it. rl-zoo3 is not
imported here: importing it replaces gymnasium's TimeLimit for the whole test session.
"""

from __future__ import annotations

import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

pytestmark = pytest.mark.skipif(
    find_spec("rl_zoo3") is None, reason="rl-zoo3 is not installed (pip install -e '.[zoo]')"
)

CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "rl_zoo3"
ENV_ID = "quadenv/Hover-v0"
# rl-zoo3 builds its evaluation env from the command line's env kwargs only (configs/rl_zoo3/ppo.yml)
EVAL_ENV_KWARGS = ["--eval-env-kwargs", "action_mode:'thrust_rates'", "include_last_action:True"]
# a few hundred steps on two envs; the off-policy algorithms learn from step 64 with a small buffer
TINY = {
    "ppo": ["n_envs:2", "n_steps:64", "batch_size:64"],
    "sac": ["n_envs:2", "learning_starts:64", "buffer_size:1000"],
    "td3": ["n_envs:2", "learning_starts:64", "buffer_size:1000"],
}


def train(algo: str, log_folder: Path, *args: str) -> Path:
    """Run ``python -m rl_zoo3.train`` for ``algo`` on Hover-v0; the run folder it wrote."""
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID,
               "--gym-packages", "quadenv", "-f", str(log_folder), "--seed", "0", "--device", "cpu",
               *args]  # fmt: skip
    out = subprocess.run(command, cwd=log_folder, capture_output=True, text=True, timeout=300,
                         check=False)  # fmt: skip
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    (run,) = (log_folder / algo).iterdir()
    return run


OFF_POLICY = [pytest.param(algo, marks=pytest.mark.slow) for algo in ("sac", "td3")]


@pytest.mark.parametrize("algo", ["ppo", *OFF_POLICY])
def test_shipped_hyperparameters_train_and_evaluate(algo, tmp_path):
    from stable_baselines3 import PPO, SAC, TD3

    conf = CONFIGS / f"{algo}.yml"
    run = train(algo, tmp_path, "--conf-file", str(conf), "-n", "256", "--eval-freq", "128",
                "--eval-episodes", "1", "--hyperparams", *TINY[algo], *EVAL_ENV_KWARGS)  # fmt: skip

    model = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo].load(run / "quadenv-Hover-v0.zip")
    assert (run / "best_model.zip").is_file()  # the evaluations ran
    assert (run / "quadenv-Hover-v0" / "vecnormalize.pkl").is_file()
    env_kwargs = yaml.safe_load(conf.read_text())[ENV_ID]["env_kwargs"]
    env = gym.make(ENV_ID, **env_kwargs)
    assert model.observation_space == env.observation_space  # the env kwargs of the conf file
    assert model.action_space == env.action_space


@pytest.mark.slow
def test_rl_zoo3_s_own_defaults_train_the_registered_env(tmp_path):
    run = train("ppo", tmp_path, "-n", "64", "--eval-freq", "-1", "--hyperparams", "n_steps:64",
                "batch_size:64")  # fmt: skip
    assert (run / "quadenv-Hover-v0.zip").is_file()
