"""Evolution strategies after the RL run: the deterministic policy tuned on the task's own metric.

A policy cloned from a baseline and fine-tuned by PPO flies as well as its teacher, not better
(docs/training.md): PPO's gradient is that of its shaped reward under Gaussian exploration, and
at the exploration scale that keeps the clone intact it does not move the transient that the
benchmark's RMS error is made of. ``finetune:`` in a training config tunes the deterministic
policy that ships on the metric it is benchmarked on, after ``model.learn`` and on the model that
the run would export (its best evaluation): OpenAI's evolution strategies (Salimans, Ho, Chen,
Sidor and Sutskever, 2017).

Each of ``iterations`` iterations:

1. draws ``pairs`` directions ``eps_j ~ N(0, I)`` in the actor's parameters ``theta`` (its layers
   and its action layer, float64; the log standard deviation is not part of the deterministic
   action);
2. flies the ``2 pairs`` policies ``theta +- sigma eps_j`` on the same ``episodes`` episode starts
   (common random numbers: the envs of every policy are seeded alike, so the policies are ranked
   on the same flights), in one native vector env of ``2 pairs episodes`` envs with the run's env
   keywords (its disturbances and randomised vehicles) and ``tilt_limit_deg`` where it is set;
3. scores each episode by the task's headline metric, as the benchmark scores a suite
   (:func:`quadenv.train.benchmark.episode_metrics`, from the true state): the RMS position error
   [m], or for a task ranked by completion time its completion time [s] (the episode's time limit
   where it fails); each episode that crashes adds ``crash_penalty``;
4. ranks the ``2 pairs`` mean scores (centred ranks in [-0.5, 0.5]: the step does not depend on
   the scores' scale, and one crash does not dominate it) and steps ``theta`` by Adam
   (``learning_rate``) down the estimate of the gradient of the expected score,
   ``g = sum_j (rank(theta + sigma eps_j) - rank(theta - sigma eps_j)) eps_j / (2 pairs sigma)``.

``tilt_limit_deg`` ends the scoring episodes at a tilt below the task's own limit, so that a
policy that flies close to the task's limit is scored as crashing: the margin that the MPC keeps
with its tilt constraint, learned.

Every ``eval_every`` iterations, before the first and after the last, ``theta`` flies the run's
evaluation episodes (the evaluation env: seeds ``eval.seed + i``, the task's own limits), scored
by the benchmark's headline score (no crash first, then the headline metric); the best parameters
are kept and are what the run exports. What the run would have exported without this stage is
iteration 0, so the stage never exports a policy that flies the evaluation episodes worse.

Seeds: the episodes of iteration ``k`` (1, 2, ..) are seeded ``FINETUNE_SEED + seed *
SEEDS_PER_RUN + (k - 1) * episodes + i`` (``i < episodes``), apart from the training envs
(``seed`` ..), the evaluation (10000 ..) and the benchmark (100000 ..); the directions come
from ``numpy.random.default_rng([seed, FINETUNE_SEED])``. All policies act at once: each env's
action comes from its own policy's parameters, one batched matrix product per layer (numpy,
float32 as the exported network acts). Only PPO (SB3's actor-critic MLP policies) on the raw observation
(``normalize.obs: false``) is supported, as for :mod:`quadenv.train.pretrain`; anything else is
refused when the config is read.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from quadenv.config import check_count, check_number
from quadenv.train.config import rate

FINETUNE_SEED = 1_000_000
SEEDS_PER_RUN = 10_000_000  # episode seeds per training seed: the runs of two seeds never share one
ADAM_BETAS = (0.9, 0.999)
ADAM_EPSILON = 1e-8


@dataclass(frozen=True)
class FinetuneConfig:
    """Evolution strategies after the RL run (module docstring); off while ``iterations`` is 0."""

    iterations: int = 0
    pairs: int = 32
    episodes: int = 32
    sigma: float = 0.003
    learning_rate: float | str = 3e-4
    crash_penalty: float = 1.0
    tilt_limit_deg: float | None = None
    eval_every: int = 10

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        iterations = self.iterations
        if isinstance(iterations, float) and iterations.is_integer():
            iterations = int(iterations)
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 0:
            raise ValueError(
                f"finetune.iterations must be a non-negative integer, got {self.iterations!r}"
            )
        set_(self, "iterations", iterations)
        for name in ("pairs", "episodes", "eval_every"):
            set_(self, name, check_count(f"finetune.{name}", getattr(self, name)))
        set_(self, "sigma", check_number("finetune.sigma", self.sigma, low=0.0, low_open=True))
        rate("finetune.learning_rate", self.learning_rate)  # a number or lin_<number>
        if not isinstance(self.learning_rate, str):
            set_(self, "learning_rate", float(self.learning_rate))
        set_(self, "crash_penalty", check_number("finetune.crash_penalty", self.crash_penalty,
                                                 low=0.0))  # fmt: skip
        if self.iterations * self.episodes > SEEDS_PER_RUN:
            raise ValueError(
                f"finetune.iterations: {self.iterations} iterations of {self.episodes} episodes"
                f" need more than the {SEEDS_PER_RUN} seeds of a run"
            )
        if self.tilt_limit_deg is not None:  # the task's own rule is checked with the env id
            limit = check_number("finetune.tilt_limit_deg", self.tilt_limit_deg, low=0.0, low_open=True)
            set_(self, "tilt_limit_deg", limit)

    @property
    def enabled(self) -> bool:
        return self.iterations > 0

    def step_size(self, iteration: int) -> float:
        """Adam's step size at ``iteration`` (1, 2, ..): ``learning_rate``, or its linear decay
        to 0 over the iterations where it is written ``lin_<number>``."""
        schedule = rate("finetune.learning_rate", self.learning_rate)
        if callable(schedule):
            return schedule(1.0 - (iteration - 1) / self.iterations)
        return schedule


def check_finetune(config) -> None:
    """``ValueError`` where a train config's fine-tuning cannot run: another algorithm than PPO,
    a normalised observation, or a tilt limit that the task refuses (by the task's own check)."""
    if not config.finetune.enabled:
        return
    if config.algo != "ppo":
        raise ValueError(
            f"finetune.iterations: evolution strategies support algo ppo, not {config.algo!r}"
        )
    if config.normalize.obs:
        raise ValueError(
            "finetune.iterations needs normalize.obs: false (the policies act on the raw observation)"
        )
    from gymnasium.envs.registration import registry

    from quadenv.envs import task_class

    if config.env_id not in registry:  # the env id's own check reports it (nothing is imported)
        return
    task = task_class(config.env_id)  # None where the env is not a quadenv env
    if config.finetune.tilt_limit_deg is not None and task is not None:
        try:
            task(tilt_limit_deg=config.finetune.tilt_limit_deg)
        except ValueError as error:
            raise ValueError(f"finetune.{error}") from None


# The actor's parameters as one vector ------------------------------------------------------------
def actor_modules(policy) -> list:
    """The Linear layers of an SB3 actor-critic policy's deterministic action, in order: its
    policy network's, then its action layer."""
    layers = [m for m in policy.mlp_extractor.policy_net if type(m).__name__ == "Linear"]
    return [*layers, policy.action_net]


def get_parameters(policy) -> np.ndarray:
    """The actor's weights and biases (:func:`actor_modules`) as one float64 vector."""
    parts = []
    for layer in actor_modules(policy):
        parts += [layer.weight.detach().cpu().numpy().ravel(), layer.bias.detach().cpu().numpy()]
    return np.concatenate(parts).astype(np.float64)


def set_parameters(policy, theta: np.ndarray) -> None:
    """Write a vector of :func:`get_parameters` back into the actor."""
    import torch

    tensors = [t for layer in actor_modules(policy) for t in (layer.weight, layer.bias)]
    size = sum(t.numel() for t in tensors)
    theta = np.asarray(theta)
    if theta.shape != (size,):  # checked first: nothing is written by a call that raises
        raise ValueError(f"theta must have the actor's {size} entries, got shape {theta.shape}")
    k = 0
    with torch.no_grad():
        for tensor in tensors:
            n = tensor.numel()
            tensor.copy_(torch.as_tensor(theta[k : k + n].reshape(tensor.shape)))
            k += n


class Population:
    """Policies of one network shape, ``members`` parameter vectors, acting at once: the envs of a
    vector env of ``members * E`` envs in blocks of ``E``, env ``i`` flown by member ``i // E``.
    ``predict`` has the signature of an SB3 policy's, deterministic."""

    def __init__(self, policy, thetas: np.ndarray, action_space) -> None:
        from quadenv.train.export import _actor

        # the actor's layers and activations as the export reads them (one home for both)
        layers, squash = _actor(policy)
        if squash:
            raise ValueError(
                "finetune: a squashed gSDE policy (use_sde with squash_output) is not supported"
            )
        self.activations = layers  # each Layer's activation and its parameters
        thetas = np.atleast_2d(thetas)
        self.members = thetas.shape[0]
        self.layers = []  # (W (members, in, out), b (members, 1, out)) float32
        k = 0
        for layer in layers:
            out, inp = layer.weight.shape
            w = thetas[:, k : k + out * inp].reshape(-1, out, inp).transpose(0, 2, 1)
            k += out * inp
            b = thetas[:, k : k + out].reshape(-1, 1, out)
            k += out
            self.layers.append((np.ascontiguousarray(w, dtype=np.float32), b.astype(np.float32)))
        self.low = np.asarray(action_space.low, dtype=np.float32)
        self.high = np.asarray(action_space.high, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        from quadenv.train.export import _activate

        obs = np.asarray(observation, dtype=np.float32)
        x = obs.reshape(self.members, -1, obs.shape[-1])
        for (w, b), layer in zip(self.layers, self.activations):
            x = _activate(np.matmul(x, w) + b, layer)
        return np.clip(x.reshape(obs.shape[0], -1), self.low, self.high), state


# The scores -------------------------------------------------------------------------------------
def episode_scores(env, population: Population, seeds, crash_penalty: float) -> tuple[np.ndarray, dict]:
    """Each episode's score (lower is better: module docstring, step 3) of ``population`` flying
    ``env`` from ``seeds`` (one per env), and the batch's metrics."""
    from quadenv.train import benchmark

    record = benchmark.run_batch(env, population, list(seeds))
    metrics = benchmark.episode_metrics(
        record, dt=env.dt, time_limit=env.max_episode_steps, radius=0.1, window=1.0
    )
    per = metrics["per_episode"]
    crashed = np.array([r not in ("success", "truncated") for r in per["termination_reason"]])
    if record.evaluation.headline == "completion_time":
        limit = (env.max_episode_steps or int(np.max(per["length"]))) * env.dt
        times = np.array([limit if t is None else t for t in per["completion_time"]], dtype=float)
        score = times
    else:
        score = np.asarray(per["rms_error"], dtype=float)
    return score + crash_penalty * crashed, metrics


def centred_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks of ``values`` scaled to [-0.5, 0.5] (ties broken by position)."""
    ranks = np.empty(values.size)
    ranks[np.argsort(values, kind="stable")] = np.arange(values.size)
    return ranks / max(values.size - 1, 1) - 0.5


def es_gradient(scores: np.ndarray, directions: np.ndarray, sigma: float) -> np.ndarray:
    """The ascent direction of the fitness ``-score`` from the mean scores of the ``2 pairs``
    policies ``theta + sigma eps_j`` (first ``pairs``) and ``theta - sigma eps_j`` (the others),
    ``directions`` the ``eps_j`` (pairs, dim): module docstring, step 4."""
    pairs = directions.shape[0]
    ranks = centred_ranks(np.asarray(scores, dtype=float))
    return -(ranks[:pairs] - ranks[pairs:]) @ directions / (2 * pairs * sigma)


def episode_seeds(run_seed: int, iteration: int, episodes: int) -> np.ndarray:
    """The seeds of the scoring episodes of ``iteration`` (1, 2, ..) of a run seeded ``run_seed``."""
    first = FINETUNE_SEED + run_seed * SEEDS_PER_RUN + (iteration - 1) * episodes
    return first + np.arange(episodes)


def evolve(model, config, eval_env, log=None) -> dict:
    """Evolution strategies (module docstring) on ``model``'s actor, in place: the best parameters
    on the evaluation episodes are written back. Returns what it did, for the run's summary."""
    import gymnasium as gym

    from quadenv.train import benchmark

    fine = config.finetune
    started = time.perf_counter()
    policy = model.policy
    theta = get_parameters(policy)
    kwargs = dict(config.env_kwargs)
    if fine.tilt_limit_deg is not None:
        kwargs["tilt_limit_deg"] = fine.tilt_limit_deg
    members = 2 * fine.pairs
    env = gym.make_vec(config.env_id, num_envs=members * fine.episodes, **kwargs)
    action_space = env.single_action_space
    rng = np.random.default_rng([config.seed, FINETUNE_SEED])
    m = np.zeros_like(theta)
    v = np.zeros_like(theta)
    beta1, beta2 = ADAM_BETAS
    evaluations: list[dict] = []
    best: tuple | None = None
    best_theta = theta.copy()
    env_steps = eval_steps = 0

    def evaluate(iteration: int) -> None:
        nonlocal best, best_theta, eval_steps
        record = benchmark.run_batch(eval_env, Population(policy, theta, action_space), config.eval.seed)
        metrics = benchmark.episode_metrics(
            record, dt=eval_env.dt, time_limit=eval_env.max_episode_steps, radius=0.1, window=1.0
        )
        eval_steps += metrics["env_steps"]
        score = benchmark.headline_score(metrics, record.evaluation)
        timed = record.evaluation.time_metric
        entry = {
            "iteration": iteration,
            "wall_time_s": round(time.perf_counter() - started, 2),
            "rms_position_error_m": metrics["rms_error_mean"],
            "final_position_error_m": metrics["final_error_mean"],
            "success_rate": metrics["success_rate"],
            "crash_rate": metrics["crash_rate"],
            f"{timed}_s": metrics[f"{timed}_mean"],
            "headline_score": list(score),
        }
        evaluations.append(entry)
        if best is None or score < best:
            best, best_theta = score, theta.copy()
        if log is not None:
            log(f"finetune iteration {iteration}: evaluation {entry}")

    evaluate(0)
    mean_scores = []
    for k in range(1, fine.iterations + 1):
        directions = rng.standard_normal((fine.pairs, theta.size))
        thetas = np.concatenate([theta + fine.sigma * directions, theta - fine.sigma * directions])
        seeds = episode_seeds(config.seed, k, fine.episodes)
        scores, metrics = episode_scores(
            env, Population(policy, thetas, action_space), np.tile(seeds, members), fine.crash_penalty
        )
        env_steps += metrics["env_steps"]
        score = scores.reshape(members, fine.episodes).mean(axis=1)
        mean_scores.append(round(float(score.mean()), 6))
        gradient = es_gradient(score, directions, fine.sigma)
        m = beta1 * m + (1.0 - beta1) * gradient
        v = beta2 * v + (1.0 - beta2) * gradient**2
        step = m / (1.0 - beta1**k) / (np.sqrt(v / (1.0 - beta2**k)) + ADAM_EPSILON)
        theta = theta + fine.step_size(k) * step
        if k % fine.eval_every == 0 or k == fine.iterations:
            evaluate(k)
    env.close()
    set_parameters(policy, best_theta)
    chosen = min(evaluations, key=lambda e: tuple(e["headline_score"]))
    return {
        "method": "evolution strategies (OpenAI-ES, antithetic, centred ranks, Adam)",
        "iterations": fine.iterations,
        "env_steps": int(env_steps),
        "eval_env_steps": int(eval_steps),
        "best_iteration": chosen["iteration"],
        "mean_score_per_iteration": mean_scores,
        "evaluations": evaluations,
        "wall_time_s": round(time.perf_counter() - started, 2),
    }
