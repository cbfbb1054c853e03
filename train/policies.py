"""Policies by name for the benchmark and the recorder: the scripted baselines and trained agents.

A :class:`PolicySource` is what a policy needs to act in an env: which tasks it applies to, the
env keywords it was built for (an agent's interface, e.g. ``action_mode``), and how to build the
object whose ``predict(observation, state, episode_start, deterministic)`` acts (Stable-Baselines3's
interface, batched) once the env exists. Baselines and agents go through the same code path.

Names:

Which tasks a baseline flies follows from the task's declared evaluation
(:class:`quadenv.tasks.base.Evaluation`), not from a list of env ids:

* ``random``: actions sampled from the action space with a seeded generator, on every task;
* ``pd_stabiliser``, ``cascade``, ``tracker``: :class:`~quadenv.baselines.PDStabiliserPolicy`,
  :class:`~quadenv.baselines.HoverCascadePolicy`, :class:`~quadenv.baselines.CheckpointTrackerPolicy`,
  on every task whose goal holds still (they fly to its ``goal_error`` entry);
* ``track_pd``: :class:`~quadenv.baselines.TrackPolicy`, on every task whose goal is a moving
  reference (``error_to="reference"``);
* ``lqr``, ``mpc``: :class:`~quadenv.baselines.LQRPolicy` and :class:`~quadenv.baselines.MPCPolicy`
  (LQR and constrained linear MPC at hover; ``pip install "quadenv[optimal]"``), on every task
  that declares an evaluation; the optimal-control bound they are measured against is no policy
  but figures per episode, :func:`quadenv.baselines.optimal.optimal_bound`;
* ``lqr_integral``, ``mpc_integral``: the same with integral action, on every task with one goal
  that holds still (hover): each acts in an env whose observation ends with the goal error's
  integral (:data:`INTEGRAL_INTERFACE`), which cancels a steady force they do not model;
* ``reference``: each task's own reference policy (``Evaluation.reference_policy``), on the tasks
  that declare one;
* ``module:Class``: a scripted policy of one's own, a class taking ``(env, params=...)`` with
  ``predict``, on every task;
* ``agents``: every shipped agent (:func:`quadenv.train.agents.shipped_agents`);
* anything else: a shipped agent's name or an agent's path (:func:`quadenv.train.agents.load_agent`).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The env keywords that make an agent's interface: what it observes and how its actions are read.
# Only these of an agent's training keywords reach the envs it is evaluated in; the others
# (reward weights, disturbances, task settings) belong to the suite, the same for every policy.
# The vehicle (``params``) is part of it: an agent flies the vehicle it was trained for, and only
# the suites of that vehicle (PolicySource.flies_vehicle).
INTERFACE_KEYS = (
    "action_mode",
    "include_last_action",
    "action_history",
    "error_integral",
    "error_integral_radius",
    "rate_loop",
    "dt",
    "params",
)
BASELINES = (
    "random",
    "pd_stabiliser",
    "cascade",
    "tracker",
    "track_pd",
    "lqr",
    "mpc",
    "lqr_integral",
    "mpc_integral",
)
ALL_AGENTS = "agents"  # the entry that stands for every shipped agent
REFERENCE = "reference"  # the entry that stands for each task's own reference policy
_SCRIPTED_CLASS = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*")  # module:Class


def nominal_vehicle(params):
    """The vehicle an env keyword ``params`` names, as :class:`quadenv.QuadParams`
    (:meth:`~quadenv.sim.params.QuadParams.resolve`)."""
    from quadenv.sim.params import QuadParams

    return QuadParams.resolve(params)


def vehicle_name(params) -> str:
    """A vehicle in words: its preset's name, or "custom"."""
    return params.preset_name or "custom"


def task_evaluation(env_id: str):
    """The declared evaluation of the task registered as ``env_id`` (None: the task declares
    none, or the env is not a quadenv env)."""
    from quadenv.envs import task_class

    task = task_class(env_id)
    return None if task is None else task.evaluation


class RandomPolicy:
    """Uniform random actions from ``action_space.sample()`` of a batch space seeded once.

    The same seed gives the same actions for the same batch size; ``observation`` only sets the
    batch size."""

    def __init__(self, single_action_space, seed: int | None = None) -> None:
        self.single_action_space = single_action_space
        self.seed = seed
        self._space = None
        self._rng_seed = np.random.SeedSequence(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        from gymnasium.vector.utils import batch_space

        obs = np.asarray(observation)
        single = obs.ndim == 1
        n = 1 if single else obs.shape[0]
        if self._space is None or self._space.shape[0] != n:
            self._space = batch_space(self.single_action_space, n)
            self._space.seed(int(self._rng_seed.generate_state(1)[0]))
        action = self._space.sample()
        return (action[0] if single else action), state


@dataclass(frozen=True)
class PolicySource:
    """A policy by name, before it meets an env.

    ``tasks``: the env ids it applies to (an agent's: the one it was trained on), or () where
    ``flies`` says which tasks it flies, from a task's declared evaluation (the baselines');
    ``flies_what``: those tasks in words; ``env_kwargs``: the keywords its env is built with on
    top of a suite's (an agent's interface, :data:`INTERFACE_KEYS`; for a baseline what it
    observes beyond the suite's, :data:`INTEGRAL_INTERFACE`, or nothing);
    ``ignored_env_kwargs``: an agent's other training keywords, not applied; ``build(env, params,
    seed)``: the object that acts in ``env``, a controller assuming the vehicle ``params`` (None:
    the env's nominal ones; agents ignore it)."""

    name: str
    kind: str  # "baseline" or "agent"
    tasks: tuple[str, ...]
    build: Callable = field(repr=False, compare=False)
    env_kwargs: dict = field(default_factory=dict)
    ignored_env_kwargs: dict = field(default_factory=dict)
    flies: Callable | None = field(default=None, repr=False, compare=False)
    flies_what: str = ""
    vehicle: Any = None  # an agent's nominal vehicle (QuadParams); None: any vehicle (baselines)

    def flies_vehicle(self, params) -> bool:
        """Whether it flies a suite whose env keyword ``params`` is ``params`` (its nominal
        vehicle: a suite's ``vehicle`` factors change the simulated one alone)."""
        return self.vehicle is None or nominal_vehicle(params) == self.vehicle

    def vehicle_why_not(self, params) -> str:
        return (
            f"trained for the {vehicle_name(self.vehicle)} vehicle, not the suite's"
            f" {vehicle_name(nominal_vehicle(params))}"
        )

    def applies_to(self, env_id: str) -> bool:
        if self.flies is None:
            return env_id in self.tasks
        return bool(self.flies(task_evaluation(env_id)))

    def why_not(self, env_id: str) -> str:
        """Why it does not apply to ``env_id``, in words."""
        if self.flies is None:
            return f"applies to {list(self.tasks)}, not {env_id}"
        return f"flies {self.flies_what}; {env_id}'s task does not declare one"


@contextmanager
def one_torch_thread():
    """Run torch on one thread inside the block, where torch is loaded (agents are).

    An agent's small network gains nothing from intra-op threads on a batch of a few hundred
    observations, and on a machine whose cores are busy (the env's own threads, other runs) they
    cost: 24-43 ms per batch of 100 with 2 threads on a loaded 2-core machine, 0.45 ms with one."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _scripted(cls_name: str) -> Callable:
    def build(env, params=None, seed=None):
        from quadenv import baselines

        return getattr(baselines, cls_name)(env, params=params)

    return build


def _random(env, params=None, seed=None):
    space = env.single_action_space if hasattr(env, "single_action_space") else env.action_space
    return RandomPolicy(space, seed)


def _any_task(evaluation) -> bool:
    return True


def _still_goal(evaluation) -> bool:
    return evaluation is not None and not evaluation.moving_goal


def _moving_goal(evaluation) -> bool:
    return evaluation is not None and evaluation.moving_goal


def _declared(evaluation) -> bool:
    return evaluation is not None


def _held_goal(evaluation) -> bool:
    return _still_goal(evaluation) and evaluation.goal_switch is None


def _has_reference(evaluation) -> bool:
    return evaluation is not None and evaluation.reference_policy is not None


STILL = "to a goal that holds still (Evaluation.goal_error)"
HELD = "to a single goal that holds still (Evaluation.goal_error, no goal_switch)"
# The env keywords of the baselines with integral action (lqr_integral, mpc_integral): the goal
# error's integral in the observation, summed within 0.1 m of the goal (docs/baselines.md), as
# agents/ppo-hover observes it.
INTEGRAL_INTERFACE = {"error_integral": 0.2, "error_integral_radius": 0.1}
# name -> (which tasks it flies, in words, a predicate on their evaluation, its builder[, the env
# keywords it acts with, on top of a suite's])
_BASELINE_BUILDERS = {
    "random": ("every task", _any_task, _random),
    "pd_stabiliser": (STILL, _still_goal, _scripted("PDStabiliserPolicy")),
    "cascade": (STILL, _still_goal, _scripted("HoverCascadePolicy")),
    "tracker": (STILL, _still_goal, _scripted("CheckpointTrackerPolicy")),
    "track_pd": ("along a moving reference", _moving_goal, _scripted("TrackPolicy")),
    "lqr": ("a declared evaluation's goal", _declared, _scripted("LQRPolicy")),
    "mpc": ("a declared evaluation's goal", _declared, _scripted("MPCPolicy")),
    "lqr_integral": (HELD, _held_goal, _scripted("LQRPolicy"), INTEGRAL_INTERFACE),
    "mpc_integral": (HELD, _held_goal, _scripted("MPCPolicy"), INTEGRAL_INTERFACE),
}


def _reference(env, params=None, seed=None):
    """The reference policy the env's task declares, built for the env."""
    name = env.evaluation.reference_policy
    source = resolve(name)
    if source.name == REFERENCE:
        raise ValueError("a task's reference_policy names a policy, not 'reference'")
    return source.build(env, params, seed)


def _scripted_class(path: str) -> PolicySource:
    """``module:Class``: a scripted policy of one's own, built as ``Class(env, params=params)``."""
    module, _, name = path.partition(":")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"policy {path!r}: {error}") from None

    def build(env, params=None, seed=None):
        return cls(env, params=params)

    return PolicySource(path, "baseline", (), build, flies=_any_task, flies_what="every task")


def _agents_module():
    """``quadenv.train.agents`` or an error saying it is missing."""
    try:
        from quadenv.train import agents
    except ModuleNotFoundError as error:
        if error.name != "quadenv.train.agents":
            raise
        raise ValueError("trained agents are not available here (no quadenv.train.agents)") from None
    return agents


def shipped_agent_names() -> list[str]:
    """The names of the shipped agents ([] where this installation has no agents module)."""
    try:
        agents = _agents_module()
    except ValueError:
        return []
    return sorted(agents.shipped_agents())


def agent_source(agent) -> PolicySource:
    """A loaded agent (``predict``, ``name``, ``env_id``, ``env_kwargs``) as a policy source; of
    its env keywords only the interface (:data:`INTERFACE_KEYS`) is kept."""
    trained = dict(agent.env_kwargs or {})
    return PolicySource(
        name=str(agent.name),
        kind="agent",
        tasks=(str(agent.env_id),),
        build=lambda env, params=None, seed=None: agent,
        env_kwargs={k: v for k, v in trained.items() if k in INTERFACE_KEYS},
        ignored_env_kwargs={k: v for k, v in trained.items() if k not in INTERFACE_KEYS},
        vehicle=nominal_vehicle(trained.get("params")),
    )


def resolve(name: str) -> PolicySource:
    """The policy called ``name``: a baseline, a shipped agent or an agent's path; ``ValueError``
    listing the known names otherwise, or, for a path whose files do not load, naming the file
    and what is wrong with it (:func:`quadenv.train.agents.load_agent`)."""
    if name in _BASELINE_BUILDERS:
        what, flies, build, *interface = _BASELINE_BUILDERS[name]
        env_kwargs = dict(interface[0]) if interface else {}
        return PolicySource(
            name, "baseline", (), build, env_kwargs=env_kwargs, flies=flies, flies_what=what
        )
    if name == REFERENCE:
        what = "its task's declared reference policy"
        return PolicySource(name, "baseline", (), _reference, flies=_has_reference, flies_what=what)
    if _SCRIPTED_CLASS.fullmatch(name) and not os.path.lexists(name):
        return _scripted_class(name)
    try:
        agents = _agents_module()
    except ValueError as error:
        known = [*_BASELINE_BUILDERS, REFERENCE]
        raise ValueError(f"unknown policy {name!r}; known: {known} ({error})") from None
    try:
        agent = agents.load_agent(name)
    except (FileNotFoundError, KeyError, ValueError) as error:
        if os.path.lexists(name):  # an agent's files that do not load: what is wrong, by file
            raise ValueError(f"policy {name!r}: {error}") from None
        baselines = [*_BASELINE_BUILDERS, REFERENCE]
        raise ValueError(f"unknown policy {name!r}: not a baseline {baselines}, and {error}") from None
    return agent_source(agent)


def resolve_all(names: Sequence[str | PolicySource | object]) -> list[PolicySource]:
    """The policies of a list of names (``agents``: every shipped agent), loaded agents or
    sources, in order and without repeats."""
    sources: list[PolicySource] = []
    for entry in names:
        if isinstance(entry, PolicySource):
            found = [entry]
        elif not isinstance(entry, str):
            found = [agent_source(entry)]
        elif entry == ALL_AGENTS:
            found = [resolve(agent) for agent in shipped_agent_names()]
        else:
            found = [resolve(entry)]
        for source in found:
            if source.name not in {s.name for s in sources}:
                sources.append(source)
    return sources
