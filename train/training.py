"""Training Stable-Baselines3 agents on quadenv: ``quadenv train``.

One :class:`TrainConfig` (YAML in ``configs/train/``, ``--set`` overrides) says everything: the
task and its env keywords, the algorithm (PPO, SAC or TD3) and its hyperparameters, the number
of envs of the native vector env (:class:`~quadenv.train.sb3_vec_env.QuadSB3VecEnv`), the
``VecNormalize`` statistics, the budget in env steps and wall time, the evaluation and the
checkpoints. :func:`train` writes a run folder:

``config.yaml``
    the resolved config (``quadenv train --config RUN/config.yaml`` trains it again);
``environment.json``
    package versions and the machine;
``model.zip``, ``vecnormalize.pkl``
    the final model and its normalisation statistics (SB3's formats);
``best_model.zip``, ``best_vecnormalize.pkl``
    the model of the best evaluation so far (by the benchmark's headline score: no crash first,
    then the RMS position error, or, where the task ranks by completion time, success first,
    then completion time: the task's declared headline metric);
``agent/``
    the best model exported without pickles (:mod:`quadenv.train.agents`): what ships; with
    ``finetune``, the best model after evolution strategies (``best_model.zip`` stays the RL
    run's);
``checkpoints/``
    periodic checkpoints with their statistics (what ``--resume`` continues from);
``evaluations.npz``, ``evaluations.json``
    each evaluation's episode returns, lengths, success, RMS position error;
``tb/``
    TensorBoard logs (``tensorboard --logdir RUN/tb``);
``learning_curve.png``
    evaluation return and RMS position error against env steps and wall time;
``summary.json``
    wall time, env steps, steps per second, the best evaluation, and how the run ended.

Evaluation runs on its own native vector env, env i seeded ``eval.seed + i`` at every evaluation
(the same episodes each time, none of them a training episode: training envs are seeded ``seed``
to ``seed + num_envs - 1``), with the training's observation statistics and deterministic
actions, and is scored as the benchmark scores a suite, from the true state
(:mod:`quadenv.train.benchmark`): ``evaluations.json`` holds the same figures as a benchmark
table.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadenv.config import check_count, check_number
from quadenv.train.agents import check_env_id
from quadenv.train.backends import ALGORITHMS, activation, algorithm_class
from quadenv.train.config import check_mapping, load_config, rate, to_dict
from quadenv.train.finetune import FinetuneConfig, check_finetune
from quadenv.train.machine import MachineLoad, environment_info, process_age_s
from quadenv.train.pretrain import PretrainConfig, check_pretrain

EVAL_SEED = 10_000  # evaluation episodes during training: apart from training (0..) and the
# benchmark's seeds (quadenv.train.benchmark)


def check_non_negative_int(name: str, value) -> int:
    """An integer >= 0, or a float that is one (``3e6`` in YAML); ``ValueError`` naming ``name``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class NormalizeConfig:
    """``VecNormalize`` settings: running mean and variance of observations and returns. By
    default returns only: quadenv's raw observation is on a unit scale, and normalising it blows
    the rotation matrix's tiny variances up into large inputs (docs/training.md)."""

    obs: bool = False
    reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0

    def __post_init__(self) -> None:
        for name in ("obs", "reward"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"normalize.{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("clip_obs", "clip_reward"):
            value = check_number(f"normalize.{name}", getattr(self, name), low=0.0, low_open=True)
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation during training: every ``freq`` env steps (0: never), ``episodes`` episodes
    seeded ``seed`` to ``seed + episodes - 1``, one per env of a vector env of that size."""

    freq: int = 500_000
    episodes: int = 32
    seed: int = EVAL_SEED

    def __post_init__(self) -> None:
        object.__setattr__(self, "freq", check_non_negative_int("eval.freq", self.freq))
        object.__setattr__(self, "episodes", check_count("eval.episodes", self.episodes))
        check_non_negative_int("eval.seed", self.seed)


@dataclass(frozen=True)
class TrainConfig:
    """What ``quadenv train`` trains (module docstring; ``configs/train/*.yaml`` for examples).

    env_id, env_kwargs: the task (``gymnasium.make_vec(env_id, **env_kwargs)``); the agent's
    interface (``action_mode``, ``include_last_action``) is part of it.
    algo: ``"ppo"``, ``"sac"`` or ``"td3"`` (Stable-Baselines3, torch), or ``"sbx_ppo"``,
    ``"sbx_sac"``, ``"sbx_td3"`` (SBX, the same algorithms in JAX: :mod:`quadenv.train.backends`);
    hyperparams: the keyword arguments of the algorithm (``learning_rate: lin_3e-4`` is a linear
    decay to 0, as in rl-zoo3; ``policy_kwargs.activation_fn`` a name such as ``tanh`` or
    ``relu``; ``action_noise`` for TD3 ``{type: normal, sigma: 0.1}``).
    num_envs: envs of the training vector env; seed: training seed (torch, SB3, the envs).
    timesteps: env steps to train; time_limit_s: stop earlier once this much wall time has passed
    (None: no limit), checked after each rollout or gradient step.
    pretrain: behaviour cloning of a baseline before the RL run (:mod:`quadenv.train.pretrain`;
    off by default).
    finetune: evolution strategies on the task's headline metric after the RL run, on the model
    it would export (:mod:`quadenv.train.finetune`; off by default).
    checkpoint_freq: env steps between checkpoints (0: none).
    torch_threads: torch's intra-op threads (1 is fastest for small networks on a few cores, as
    the env steps in between).
    out, name: the run folder is ``out/name`` (default name: ``<algo>-<task>-s<seed>``).
    """

    env_id: str = "quadenv/Hover-v0"
    env_kwargs: dict = field(default_factory=dict)
    algo: str = "ppo"
    hyperparams: dict = field(default_factory=dict)
    num_envs: int = 64
    seed: int = 0
    timesteps: int = 3_000_000
    time_limit_s: float | None = None
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    finetune: FinetuneConfig = field(default_factory=FinetuneConfig)
    checkpoint_freq: int = 1_000_000
    torch_threads: int = 1
    progress_bar: bool = True
    out: str = "runs"
    name: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"env_id must be an env id such as quadenv/Hover-v0, got {self.env_id!r}")
        set_(self, "env_kwargs", check_mapping("env_kwargs", self.env_kwargs))
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {self.algo!r}")
        set_(self, "hyperparams", check_mapping("hyperparams", self.hyperparams))
        set_(self, "num_envs", check_count("num_envs", self.num_envs))
        check_non_negative_int("seed", self.seed)
        set_(self, "timesteps", check_non_negative_int("timesteps", self.timesteps))
        if self.timesteps < 1:
            raise ValueError(f"timesteps must be a positive integer, got {self.timesteps!r}")
        if self.time_limit_s is not None:
            limit = check_number("time_limit_s", self.time_limit_s, low=0.0, low_open=True)
            set_(self, "time_limit_s", limit)
        if (isinstance(self.checkpoint_freq, bool) or not isinstance(self.checkpoint_freq, int)
                or self.checkpoint_freq < 0):  # fmt: skip
            raise ValueError(
                f"checkpoint_freq must be a non-negative integer, got {self.checkpoint_freq!r}"
            )
        set_(self, "torch_threads", check_count("torch_threads", self.torch_threads))
        if not isinstance(self.progress_bar, bool):
            raise ValueError(f"progress_bar must be true or false, got {self.progress_bar!r}")
        if self.name is not None and (
            not isinstance(self.name, str) or "/" in self.name or not self.name
        ):
            raise ValueError(f"name must be a folder name, got {self.name!r}")
        check_pretrain(self)
        check_finetune(self)

    @property
    def run_name(self) -> str:
        task = self.env_id.split("/")[-1].split("-")[0].lower()
        return self.name or f"{self.algo}-{task}-s{self.seed}"


def load_train_config(path=None, overrides=()) -> TrainConfig:
    """A :class:`TrainConfig` from YAML and ``--set`` overrides (strict: unknown keys raise)."""
    return load_config(TrainConfig, path, overrides, "train config")


# Environments -------------------------------------------------------------------------------------
def make_env(config: TrainConfig, num_envs: int, seed: int, *, training: bool):
    """The SB3 vector env of a run: :class:`QuadSB3VecEnv` seeded ``seed`` (env i: ``seed + i``),
    in ``VecMonitor`` and ``VecNormalize`` (updating its statistics only where ``training``)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from quadenv.train.sb3_vec_env import QuadSB3VecEnv

    venv = VecMonitor(QuadSB3VecEnv(config.env_id, num_envs=num_envs, seed=seed, **config.env_kwargs))
    norm = config.normalize
    gamma = float(config.hyperparams.get("gamma", 0.99))
    return VecNormalize(
        venv, training=training, norm_obs=norm.obs, norm_reward=norm.reward and training,
        clip_obs=norm.clip_obs, clip_reward=norm.clip_reward, gamma=gamma,
    )  # fmt: skip


# Hyperparameters ----------------------------------------------------------------------------------
def algorithm_kwargs(config: TrainConfig, env) -> dict:
    """The algorithm constructor's keyword arguments from ``config.hyperparams``: schedules,
    activation functions (the backend's, :mod:`quadenv.train.backends`) and action noise written as
    data in YAML become their objects."""
    kwargs = dict(config.hyperparams)
    for name in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(name), str):
            kwargs[name] = rate(f"hyperparams.{name}", kwargs[name])
    policy_kwargs = check_mapping("hyperparams.policy_kwargs", kwargs.get("policy_kwargs"))
    if policy_kwargs.get("activation_fn") is not None:
        policy_kwargs["activation_fn"] = activation(config.algo, policy_kwargs["activation_fn"])
    if "net_arch" in policy_kwargs and isinstance(policy_kwargs["net_arch"], dict):
        policy_kwargs["net_arch"] = {k: list(v) for k, v in policy_kwargs["net_arch"].items()}
    elif "net_arch" in policy_kwargs:
        policy_kwargs["net_arch"] = list(policy_kwargs["net_arch"])
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    noise = kwargs.get("action_noise")
    if noise is not None:
        from stable_baselines3.common.noise import NormalActionNoise

        noise = check_mapping("hyperparams.action_noise", noise)
        if set(noise) != {"type", "sigma"} or noise["type"] != "normal":
            raise ValueError(
                f"hyperparams.action_noise must be {{type: normal, sigma: S}}, got {noise!r}"
            )
        size = env.action_space.shape[0]
        sigma = check_number("hyperparams.action_noise.sigma", noise["sigma"], low=0.0)
        kwargs["action_noise"] = NormalActionNoise(np.zeros(size), np.full(size, sigma))
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], (list, tuple)):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs


# Run folder ---------------------------------------------------------------------------------------
def write_yaml(path: Path, data: Any) -> None:
    import yaml

    with open(path, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)


def write_json(path: Path, data: Any) -> None:
    with open(path, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")


# Callbacks ----------------------------------------------------------------------------------------
def _callbacks(config: TrainConfig, run_dir: Path, eval_env, started: float, on_evaluation=None):
    """The run's callbacks: fixed-seed evaluation with the best model kept, checkpoints, the wall
    time limit. ``on_evaluation``: called with each evaluation's history entry."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    from quadenv.train import benchmark

    class TimeLimit(BaseCallback):
        """Stops training once ``limit`` seconds of wall time have passed since ``started``."""

        def __init__(self, limit: float | None) -> None:
            super().__init__()
            self.limit = limit
            self.reached = False

        def _on_step(self) -> bool:
            if self.limit is not None and time.perf_counter() - started >= self.limit:
                self.reached = True
                return False
            return True

    class Evaluation(BaseCallback):
        """Every ``freq`` env steps the model flies the evaluation episodes (env i of a native
        vector env seeded ``seed + i``, deterministic actions, the training's observation
        statistics) and they are scored as the benchmark scores a suite, from the true state
        (:func:`quadenv.train.benchmark.run_batch`, ``episode_metrics``); the model with the best
        headline score so far (``benchmark.headline_score`` by the task's declared headline
        metric: no crash first, then the RMS error, or success first, then the completion time)
        is kept with its statistics."""

        def __init__(self, freq: int, seed: int) -> None:
            super().__init__()
            self.freq, self.seed = freq, seed
            self.next_at = freq
            self.history: list[dict] = []
            self.best: tuple | None = None

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_at:
                self.next_at = (self.num_timesteps // self.freq + 1) * self.freq
                self.evaluate()
            return True

        def evaluate_now(self) -> None:
            """An evaluation of the model as it is (the end of training), unless one just ran."""
            if not self.history or self.history[-1]["timesteps"] != self.num_timesteps:
                self.evaluate()

        def evaluate(self) -> None:
            norm = self.model.get_vec_normalize_env()
            model = self.model

            class Acting:
                def predict(self, obs, state=None, episode_start=None, deterministic=True):
                    if norm is not None and norm.norm_obs:
                        obs = norm.normalize_obs(obs)
                    return model.predict(obs, deterministic=True)

            record = benchmark.run_batch(eval_env, Acting(), self.seed)
            metrics = benchmark.episode_metrics(
                record, dt=eval_env.dt, time_limit=eval_env.max_episode_steps, radius=0.1, window=1.0
            )
            timed = record.evaluation.time_metric
            age = process_age_s()
            entry = {
                "timesteps": int(self.num_timesteps),
                "wall_time_s": round(time.perf_counter() - started, 2),
                # the process's age: its imports and set-up included, as a user waits for it
                "process_time_s": None if age is None else round(age, 2),
                "mean_return": metrics["return_mean"],
                "rms_position_error_m": metrics["rms_error_mean"],
                "final_position_error_m": metrics["final_error_mean"],
                "success_rate": metrics["success_rate"],
                "crash_rate": metrics["crash_rate"],
                f"{timed}_s": metrics[f"{timed}_mean"],
            }
            self.history.append(entry)
            for key in ("mean_return", "rms_position_error_m", "success_rate", "crash_rate"):
                self.logger.record(f"eval/{key}", entry[key])
            returns, lengths = record.returns, record.lengths
            self._timesteps.append(entry["timesteps"])
            self._results.append(returns)
            self._lengths.append(lengths)
            np.savez(run_dir / "evaluations.npz", timesteps=np.array(self._timesteps),
                     results=np.array(self._results), ep_lengths=np.array(self._lengths))  # fmt: skip
            score = benchmark.headline_score(metrics, record.evaluation)
            entry["headline_score"] = list(score)
            if self.best is None or score < self.best:
                self.best = score
                self.model.save(str(run_dir / "best_model.zip"))
                if norm is not None:
                    norm.save(str(run_dir / "best_vecnormalize.pkl"))
            write_json(run_dir / "evaluations.json", self.history)
            if on_evaluation is not None:
                on_evaluation(dict(entry))

        def _init_callback(self) -> None:
            # a resumed run goes on from its checkpoint's step, with the evaluations before it
            done = self.model.num_timesteps
            self.next_at = (done // self.freq + 1) * self.freq
            self._timesteps, self._results, self._lengths = [], [], []
            if self.history and (run_dir / "evaluations.npz").is_file():
                with np.load(run_dir / "evaluations.npz") as saved:
                    keep = saved["timesteps"] <= done
                    self._timesteps = saved["timesteps"][keep].tolist()
                    self._results = list(saved["results"][keep])
                    self._lengths = list(saved["ep_lengths"][keep])

    per_call = max(1, config.num_envs)
    callbacks = []
    evaluation = None
    if config.eval.freq > 0:
        evaluation = Evaluation(config.eval.freq, config.eval.seed)
        callbacks.append(evaluation)
    if config.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, config.checkpoint_freq // per_call),
                save_path=str(run_dir / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=True,
            )
        )
    limit = TimeLimit(config.time_limit_s)
    callbacks.append(limit)
    return callbacks, evaluation, limit


# Training -----------------------------------------------------------------------------------------
@dataclass
class RunResult:
    """What :func:`train` returns: the run folder, the trained model, and its summary."""

    run_dir: Path
    model: Any
    summary: dict


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path] | None:
    """The newest checkpoint of a run (model, statistics), or None."""
    folder = run_dir / "checkpoints"
    models = sorted(folder.glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]))
    if not models:
        return None
    steps = models[-1].stem.split("_")[1]
    return models[-1], folder / f"model_vecnormalize_{steps}_steps.pkl"


def train(config: TrainConfig, *, resume: str | Path | None = None, verbose: int = 0,
          command: str | None = None, on_evaluation=None) -> RunResult:  # fmt: skip
    """Train as ``config`` says and write the run folder (module docstring). ``resume``: a run
    folder; training continues from its newest checkpoint to ``config.timesteps`` env steps
    (``config`` is then that run's own ``config.yaml``, with any overrides applied). ``command``:
    the command line that asked for it, kept in the summary. ``on_evaluation``: called with each
    evaluation's entry of ``evaluations.json`` as it is made (how a sweep reports to Ray Tune)."""
    called = time.perf_counter()
    load = MachineLoad()
    import gymnasium as gym
    import torch
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(config.torch_threads)
    set_random_seed(config.seed)
    if resume is not None:
        run_dir = Path(resume)
        checkpoint = latest_checkpoint(run_dir)
        if checkpoint is None:
            raise ValueError(f"--resume {resume}: no checkpoint in {run_dir / 'checkpoints'}")
    else:
        run_dir = Path(config.out) / config.run_name
        if (run_dir / "config.yaml").exists():
            raise ValueError(
                f"run folder {run_dir} exists; pass another name (--set name=...) or --resume {run_dir}"
            )
        checkpoint = None
    run_dir.mkdir(parents=True, exist_ok=True)
    write_yaml(run_dir / "config.yaml", to_dict(config))
    write_json(run_dir / "environment.json", environment_info())

    env = make_env(config, config.num_envs, config.seed, training=True)
    eval_env = gym.make_vec(config.env_id, num_envs=config.eval.episodes, **config.env_kwargs)
    cls = algorithm_class(config.algo)
    tensorboard = str(run_dir / "tb") if _has_tensorboard() else None
    done_before = 0
    if checkpoint is not None:
        model_path, stats_path = checkpoint
        env = VecNormalize.load(str(stats_path), env.venv)
        model = cls.load(str(model_path), env=env, device="cpu", tensorboard_log=tensorboard)
        done_before = model.num_timesteps
    else:
        model = cls("MlpPolicy", env, seed=config.seed, device="cpu", verbose=verbose,
                    tensorboard_log=tensorboard, **algorithm_kwargs(config, env))  # fmt: skip
    pretrained = None
    if config.pretrain.enabled and checkpoint is None:  # a resumed run's model has it already
        from quadenv.train.pretrain import clone_teacher

        pretrained = clone_teacher(model, env, config)
    started = time.perf_counter()
    callbacks, evaluation, limit = _callbacks(config, run_dir, eval_env, started, on_evaluation)
    if config.pretrain.enabled:
        from quadenv.train.pretrain import hold_callback

        callbacks.insert(0, hold_callback(config.pretrain))
    if checkpoint is not None and evaluation is not None:
        _restore_evaluations(evaluation, run_dir, done_before)
    remaining = max(0, config.timesteps - done_before)
    model.learn(
        total_timesteps=remaining, callback=callbacks, progress_bar=config.progress_bar,
        reset_num_timesteps=checkpoint is None, tb_log_name="run",
    )  # fmt: skip
    wall = time.perf_counter() - started
    if evaluation is not None:  # the final model is evaluated too (and kept if it is the best)
        evaluation.evaluate_now()
    model.save(str(run_dir / "model.zip"))
    env.save(str(run_dir / "vecnormalize.pkl"))

    from quadenv.train.agents import export_agent, record_training

    best = run_dir / "best_model.zip"
    best_stats = run_dir / "best_vecnormalize.pkl"
    if best.exists() and best_stats.exists():
        export_model = cls.load(str(best), device="cpu")
        export_stats = VecNormalize.load(str(best_stats), env.venv)
    else:
        export_model, export_stats = model, env
    finetuned = None
    if config.finetune.enabled:
        from quadenv.train.finetune import evolve

        finetuned = evolve(export_model, config, eval_env, log=print if verbose else None)
    steps = int(model.num_timesteps)
    history = evaluation.history if evaluation is not None else []
    best_entry = min(history, key=lambda e: tuple(e["headline_score"])) if history else None
    summary = {
        "command": command,
        "env_id": config.env_id,
        "algo": config.algo,
        "seed": config.seed,
        "env_steps": steps,
        "env_steps_this_run": steps - done_before,
        # from train()'s call to the exported agent: env and model built, training, the final
        # evaluation, saving and the export (the process's imports before it: process_wall_time_s)
        "wall_time_s": None,
        "learn_wall_time_s": round(wall, 2),
        "process_wall_time_s": None,
        "steps_per_second": round((steps - done_before) / wall, 1) if wall > 0 else None,
        "stopped_by": "time_limit" if limit.reached else "timesteps",
        "resumed_from_steps": done_before if checkpoint is not None else None,
        # behaviour cloning before the RL run: its env steps are not in env_steps
        "pretrain": pretrained,
        # evolution strategies after it, on the exported model: its env steps are not in env_steps
        "finetune": finetuned,
        "best_evaluation": best_entry,
        "last_evaluation": history[-1] if history else None,
        "machine": environment_info()["machine"],
        "load": None,
    }
    write_json(run_dir / "summary.json", summary)  # before the export, which checks the policy
    export_agent(
        export_model, export_stats, run_dir / "agent", env_id=config.env_id,
        env_kwargs=config.env_kwargs, training=summary, name=config.run_name,
    )  # fmt: skip
    age = process_age_s()
    summary["wall_time_s"] = round(time.perf_counter() - called, 2)
    summary["process_wall_time_s"] = None if age is None else round(age, 2)
    summary["load"] = load.report()
    record_training(run_dir / "agent", summary)
    write_json(run_dir / "summary.json", summary)
    if history:
        plot_learning_curve(history, run_dir / "learning_curve.png", title=config.run_name,
                            finetune=finetuned)  # fmt: skip
    env.close()
    eval_env.close()
    return RunResult(run_dir, model, summary)


def _restore_evaluations(evaluation, run_dir: Path, done: int) -> None:
    """A resumed run's evaluations up to its checkpoint, so that its history goes on and a new
    best model must beat the best so far."""
    path = run_dir / "evaluations.json"
    if not path.is_file():
        return
    history = [e for e in json.loads(path.read_text()) if e["timesteps"] <= done]
    evaluation.history = history
    if history and (run_dir / "best_model.zip").is_file():
        evaluation.best = min(tuple(e["headline_score"]) for e in history)


def _has_tensorboard() -> bool:
    import importlib.util

    return importlib.util.find_spec("tensorboard") is not None


def plot_learning_curve(history: list[dict], path: Path, title: str = "", finetune=None) -> None:
    """Evaluation return and RMS position error against env steps and wall time (PNG); with the
    record of a ``finetune`` stage, a third panel: its evaluations' RMS error per iteration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def rms(entries):
        return [np.nan if e["rms_position_error_m"] is None else e["rms_position_error_m"]
                for e in entries]  # fmt: skip

    steps = np.array([e["timesteps"] for e in history]) / 1e6
    wall = np.array([e["wall_time_s"] for e in history])
    panels = 3 if finetune else 2
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 3.6), constrained_layout=True)
    for ax, x, label in ((axes[0], steps, "env steps [millions]"), (axes[1], wall, "wall time [s]")):
        ax.plot(x, rms(history), "o-", color="C0")
        ax.set_xlabel(label)
        ax.set_ylabel("RMS position error [m]", color="C0")
        twin = ax.twinx()
        twin.plot(x, [e["mean_return"] for e in history], "s--", color="C1")
        twin.set_ylabel("mean return", color="C1")
        ax.grid(alpha=0.3)
    if finetune:
        entries = finetune["evaluations"]
        ax = axes[2]
        ax.plot([e["iteration"] for e in entries], rms(entries), "o-", color="C2", ms=3)
        chosen = next(e for e in entries if e["iteration"] == finetune["best_iteration"])
        ax.plot([chosen["iteration"]], rms([chosen]), "*", color="C3", ms=12, label="exported")
        ax.set_xlabel(f"evolution strategies: iteration (of {finetune['iterations']})")
        ax.set_ylabel("RMS position error [m]")
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title}: evaluation on fixed seeds")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def config_from_run(run_dir: str | Path, overrides=()) -> TrainConfig:
    """The config of an existing run folder, with ``overrides`` applied (for ``--resume``); its
    env id must be registered already, without a module prefix, as an agent's
    (:func:`quadenv.train.agents.check_env_id`): a run folder is read as data."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ValueError(f"{run_dir} is not a run folder (no config.yaml)")
    config = load_train_config(path, overrides)
    try:
        check_env_id(config.env_id)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    return config


__all__ = [
    "ALGORITHMS",
    "EvalConfig",
    "NormalizeConfig",
    "RunResult",
    "TrainConfig",
    "config_from_run",
    "load_train_config",
    "make_env",
    "train",
]
