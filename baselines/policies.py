"""The scripted baselines as policies with Stable-Baselines3's interface.

``policy.predict(observation, state=None, episode_start=None, deterministic=True) -> (action,
state)``, for one observation (obs_dim,) or a batch (N, obs_dim), so that the benchmark runs agents
and baselines alike (SB3's ``evaluate_policy`` included). Each policy is built from an env
(``gymnasium.make``, ``gymnasium.make_vec``, or an SB3 ``VecEnv`` over them) and reads from it only
the configuration a flight controller knows: the nominal ``params``, ``action_mode``,
``rate_loop``, ``dt``, ``observation_layout`` and the task's declared ``evaluation``
(:class:`quadenv.tasks.base.Evaluation`), which names the observation entries it reads. Every
decision uses the observation alone:

* position relative to the goal: minus the entry ``evaluation.goal_error`` (``target_error`` on
  Hover, ``checkpoint_error`` on Checkpoint, ``position_error`` on Track: relative to the
  reference's present point, whose velocity and acceleration the entries
  ``evaluation.reference_entries`` give, ``velocity_error + velocity`` and
  ``reference_acceleration``);
* Euler angles from ``rotation`` exactly (Z-Y-X); Euler rates ``W_eta^-1 nu`` from ``rates``;
* the present acceleration (Eq. 29) as the difference quotient of the observed velocity;
* where the env was made with ``error_integral``, the goal error's integral (the entry
  ``error_integral``), which the LQR and the MPC use for integral action.

Each controller produces a wrench ``[T, tau_phi, tau_theta, tau_psi]``, which
:func:`quadenv.sim.actions.encode_wrench` turns into the action of the env's mode (through the mixer
for ``rotor_speeds``, through the inverse rate loop for ``thrust_rates``).

Policies with memory keep it per env inside the policy and return ``state`` unchanged (``None``):
pass ``episode_start`` (the previous step's ``terminated | truncated``, as ``evaluate_policy``
does) so that an env's memory is cleared when its episode restarts. The checkpoint tracker also
replans by itself whenever the entry ``evaluation.goal_switch`` changes (``checkpoint_progress``),
a new episode included. A batch of
another size than the last call's starts every env afresh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadenv.baselines.controllers import (
    IntegratedPD,
    IntegratedPDGains,
    StabiliserGains,
    integrated_pd_gains,
    pd_stabiliser,
    stabiliser_gains,
)
from quadenv.baselines.inversion import check_phi_formula, drag_compensated
from quadenv.baselines.trajectory import TrajectorySample, leg_reference
from quadenv.sim.actions import RateLoop, check_mode, encode_wrench
from quadenv.sim.lagrange import W_eta_inv
from quadenv.sim.params import QuadParams

SPEC_NAMES = ("params", "action_mode", "rate_loop", "dt", "observation_layout", "evaluation")


def env_spec(env) -> dict:
    """The controller-side configuration of an env: ``params``, ``action_mode``, ``rate_loop``,
    ``dt``, ``observation_layout`` and ``evaluation``.

    Works with a single env (read from ``env.unwrapped``), quadenv's native vector env and vector
    envs that offer ``get_attr`` (Gymnasium's ``SyncVectorEnv``, SB3's ``VecEnv``).
    """
    base = getattr(env, "unwrapped", env)
    spec = {}
    for name in SPEC_NAMES:
        if hasattr(base, name):
            spec[name] = getattr(base, name)
        elif hasattr(env, "get_attr"):
            spec[name] = env.get_attr(name)[0]
        else:
            raise ValueError(f"env has no attribute {name!r}; is it a quadenv environment?")
    return spec


def euler_from_rotation(rotation) -> np.ndarray:
    """Z-Y-X Euler angles (phi, theta, psi) (..., 3) of R_IB flattened row-major (..., 9)."""
    R = np.asarray(rotation, dtype=np.float64)
    theta = -np.arcsin(np.clip(R[..., 6], -1.0, 1.0))
    phi = np.arctan2(R[..., 7], R[..., 8])
    psi = np.arctan2(R[..., 3], R[..., 0])
    return np.stack([phi, theta, psi], axis=-1)


@dataclass(frozen=True)
class Estimate:
    """What a controller knows of N vehicles, from their observations (each (N, 3) unless said)."""

    position: np.ndarray  # relative to the goal (target or current checkpoint) [m]
    velocity: np.ndarray  # inertial [m/s]
    eta: np.ndarray  # Euler angles [rad]
    eta_dot: np.ndarray  # Euler-angle rates [rad/s]
    rates: np.ndarray  # body rates nu [rad/s]
    progress: np.ndarray | None  # the goal switch entry (N,) (checkpoint_progress), or None
    reference_velocity: np.ndarray | None = None  # v_ref [m/s] (a moving reference only)
    reference_acceleration: np.ndarray | None = None  # a_ref [m/s^2] (a moving reference only)
    error_integral: np.ndarray | None = None  # the entry error_integral [m s], where observed


def check_entries(layout: dict, evaluation) -> None:
    """``ValueError`` unless the observation ``layout`` has every entry the task's ``evaluation``
    names and the body entries (velocity, rotation, rates)."""
    if evaluation is None:
        raise ValueError(
            "a scripted policy reads the observation entries the task's evaluation names; the"
            " task declares none (Task.evaluation), and none was given (evaluation=)"
        )
    for name in evaluation.entries():
        if name not in layout:
            raise ValueError(
                f"observation_layout has no {name!r} entry (named by the task's evaluation):"
                f" {sorted(layout)}"
            )
    for name in ("velocity", "rotation", "rates"):
        if name not in layout:
            raise ValueError(
                f"observation_layout has no {name!r} entry: a scripted policy flies on the state's"
                " body entries (velocity, rotation, rates), which an env made with"
                f" observation_mode='imu' does not give (it would need a state estimator):"
                f" {sorted(layout)}"
            )


def estimate(observation: np.ndarray, layout: dict, evaluation) -> Estimate:
    """The :class:`Estimate` of a batch of observations (N, obs_dim), reading the entries the
    task's ``evaluation`` names (:class:`quadenv.tasks.base.Evaluation`)."""
    check_entries(layout, evaluation)
    obs = np.asarray(observation, dtype=np.float64)
    eta = euler_from_rotation(obs[:, layout["rotation"]])
    rates = obs[:, layout["rates"]]
    switch = evaluation.goal_switch
    progress = obs[:, layout[switch]][:, 0] if switch is not None else None
    velocity = obs[:, layout["velocity"]]
    reference_velocity = reference_acceleration = None
    if evaluation.reference_entries is not None:
        velocity_error, acceleration = evaluation.reference_entries
        reference_velocity = obs[:, layout[velocity_error]] + velocity
        reference_acceleration = obs[:, layout[acceleration]]
    integral = obs[:, layout["error_integral"]] if "error_integral" in layout else None
    return Estimate(
        position=-obs[:, layout[evaluation.goal_error]],
        velocity=velocity,
        eta=eta,
        eta_dot=np.einsum("nij,nj->ni", W_eta_inv(eta), rates),
        rates=rates,
        progress=progress,
        reference_velocity=reference_velocity,
        reference_acceleration=reference_acceleration,
        error_integral=integral,
    )


class ScriptedPolicy:
    """Shared machinery: configuration, observation parsing, batching, action encoding.

    ``env`` supplies the configuration (:func:`env_spec`); keywords override it or, without an
    env, give it (``params``, ``action_mode``, ``rate_loop``, ``dt``, ``observation_layout``,
    ``evaluation``: the task's declared :class:`~quadenv.tasks.base.Evaluation`, e.g.
    ``HoverTask.evaluation``).
    """

    def __init__(self, env=None, **spec) -> None:
        unknown = set(spec) - set(SPEC_NAMES)
        if unknown:
            raise ValueError(f"unknown argument(s) {sorted(unknown)}; known: {SPEC_NAMES}")
        merged = env_spec(env) if env is not None else {}
        merged.update({k: v for k, v in spec.items() if v is not None})
        missing = [name for name in SPEC_NAMES if name not in merged]
        if missing and set(missing) - {"params", "rate_loop", "action_mode", "evaluation"}:
            raise ValueError(f"without an env, pass {missing}")
        self.params: QuadParams = QuadParams.resolve(merged.get("params"))
        self.action_mode: str = merged.get("action_mode", "thrust_torque")
        check_mode(self.action_mode)
        self.rate_loop: RateLoop = merged.get("rate_loop") or RateLoop()
        self.dt = float(merged["dt"])
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be a positive number of seconds, got {merged['dt']!r}")
        self.observation_layout = dict(merged["observation_layout"])
        self.evaluation = merged.get("evaluation")
        check_entries(self.observation_layout, self.evaluation)
        self.obs_dim = max(s.stop for s in self.observation_layout.values())
        self.num_envs = 0

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action(s) for ``observation`` (obs_dim,) or (N, obs_dim); returns (action, state)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = obs.reshape(1, -1) if single else obs
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(
                f"observation must have shape ({self.obs_dim},) or (N, {self.obs_dim}),"
                f" got {np.shape(observation)}"
            )
        n = obs.shape[0]
        if n != self.num_envs:
            self.num_envs = n
            self._allocate(n)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (n,):
                raise ValueError(f"episode_start must have {n} entries, got {np.shape(episode_start)}")
            if starts.any():
                self._restart(starts)
        est = estimate(obs, self.observation_layout, self.evaluation)
        wrench = self._wrench(est)
        action = encode_wrench(wrench, self.action_mode, self.params, self.rate_loop, est.rates)
        return (action[0] if single else action), state

    def reset(self) -> None:
        """Forget everything (every env starts afresh at the next call)."""
        self.num_envs = 0

    # Subclasses ------------------------------------------------------------------------------
    def _allocate(self, n: int) -> None:
        """Fresh memory for n envs."""

    def _restart(self, mask: np.ndarray) -> None:
        """Clear the memory of the envs where mask (N,) is True."""

    def _wrench(self, est: Estimate) -> np.ndarray:
        raise NotImplementedError


class PDStabiliserPolicy(ScriptedPolicy):
    """The PD stabiliser of Section 4 (Eq. 23, :data:`~quadenv.baselines.controllers.TABLE2`).

    Holds the goal's altitude, level and at yaw 0; by design it does not control x and y, which
    drift while the angles settle (the paper's Figure 6). Memoryless. ``gains`` default to the
    vehicle's (:func:`~quadenv.baselines.controllers.stabiliser_gains` of ``params``).
    """

    def __init__(self, env=None, *, gains: StabiliserGains | None = None, **spec) -> None:
        super().__init__(env, **spec)
        gains = stabiliser_gains(self.params) if gains is None else gains
        if not isinstance(gains, StabiliserGains):
            raise ValueError(f"gains must be a StabiliserGains, got {gains!r}")
        self.gains = gains

    def _wrench(self, est: Estimate) -> np.ndarray:
        return pd_stabiliser(
            est.position[:, 2], est.velocity[:, 2], est.eta, est.eta_dot, self.params, self.gains
        )


class _IntegratedPDPolicy(ScriptedPolicy):
    def __init__(self, env=None, *, gains: IntegratedPDGains | None = None,
                 phi_formula: str = "corrected", **spec) -> None:  # fmt: skip
        super().__init__(env, **spec)
        gains = integrated_pd_gains(self.params) if gains is None else gains
        if not isinstance(gains, IntegratedPDGains):
            raise ValueError(f"gains must be an IntegratedPDGains, got {gains!r}")
        check_phi_formula(phi_formula)
        self.gains = gains
        self.phi_formula = phi_formula

    def _allocate(self, n: int) -> None:
        self.controller = IntegratedPD(
            self.params, self.gains, dt=self.dt, phi_formula=self.phi_formula, num_envs=n
        )

    def _restart(self, mask: np.ndarray) -> None:
        self.controller.reset(mask)


class HoverCascadePolicy(_IntegratedPDPolicy):
    """Position hold: the integrated PD of Section 5.2 with a constant reference at the goal.

    The fair strong baseline on Hover (the stabiliser of Section 4 lets x and y drift). Gains:
    the vehicle's (:func:`~quadenv.baselines.controllers.integrated_pd_gains`: ``SHIPPED`` on
    Table 1, ``CRAZYFLIE21`` on the Crazyflie preset), with the corrected phi formula (E8) by
    default.
    """

    def _wrench(self, est: Estimate) -> np.ndarray:
        zero = np.zeros_like(est.position)
        reference = TrajectorySample(zero, zero, zero, zero, zero)
        return self.controller(est.position, est.velocity, est.eta, est.eta_dot, reference)


class CheckpointTrackerPolicy(_IntegratedPDPolicy):
    """The checkpoint flight of Section 5.1 made robust as Section 5.2 suggests.

    Whenever the checkpoint switches (``checkpoint_progress`` changes) and at the start of an
    episode, a jounce leg (Eq. 28 with E9) is planned from the vehicle's actual position to the
    current checkpoint; the integrated PD tracks it. Each leg has lobe length ``b`` [s] and the
    coast that keeps its plateau speed at most ``max_speed`` [m/s]: ``c = max(0, D / max_speed -
    4 b)``. On Hover, one leg from the start to the target. Gains: the vehicle's
    (:func:`~quadenv.baselines.controllers.integrated_pd_gains`).
    """

    def __init__(self, env=None, *, gains: IntegratedPDGains | None = None,
                 phi_formula: str = "corrected", b: float = 0.4, max_speed: float = 1.0,
                 **spec) -> None:  # fmt: skip
        super().__init__(env, gains=gains, phi_formula=phi_formula, **spec)
        for name, value in (("b", b), ("max_speed", max_speed)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        self.b = float(b)
        self.max_speed = float(max_speed)

    def _allocate(self, n: int) -> None:
        super()._allocate(n)
        self._leg_start = np.zeros((n, 3))  # relative to the checkpoint it flies to [m]
        self._leg_coast = np.zeros(n)  # c [s]
        self._leg_time = np.zeros(n)  # time since the leg began [s]
        self._progress = np.full(n, np.nan)  # checkpoint_progress when the leg was planned
        self._replan = np.ones(n, dtype=bool)

    def _restart(self, mask: np.ndarray) -> None:
        super()._restart(mask)
        self._replan |= mask

    def _wrench(self, est: Estimate) -> np.ndarray:
        replan = self._replan.copy()
        if est.progress is not None:
            replan |= est.progress != self._progress
            self._progress = est.progress.copy()
        if replan.any():
            start = est.position[replan]
            distance = np.linalg.norm(start, axis=-1)
            self._leg_start[replan] = start
            self._leg_coast[replan] = np.maximum(0.0, distance / self.max_speed - 4.0 * self.b)
            self._leg_time[replan] = 0.0
            self._replan[:] = False
        goal = np.zeros_like(self._leg_start)
        reference = leg_reference(self._leg_start, goal, self._leg_time, self.b, self._leg_coast)
        self._leg_time += self.dt
        return self.controller(est.position, est.velocity, est.eta, est.eta_dot, reference)


class TrackPolicy(_IntegratedPDPolicy):
    """Reference tracking on Track: the integrated PD of Section 5.2 (Eqs. 29-30) fed the
    observed reference, with the feed-forward of Eqs. 25-27.

    The observation gives the reference's present point relative to the vehicle
    (``position_error``), its velocity (``velocity_error + velocity``) and acceleration
    (``reference_acceleration``). Eq. 29 acts on the errors; the feed-forward adds the demand that
    flies the reference itself, Eq. 27's ``d_ref = a_ref + A v_ref / m``, so that the closed loop's
    error obeys ``(1 + K_DD) e'' + (K_D + A / m) e' + K_P e = 0`` whatever the reference does.
    Eq. 29 is linear in the reference position, so the feed-forward enters as the offset
    ``d_ref / K_P`` of the position the controller tracks (``feedforward=False``: Eq. 29 alone,
    where the reference acceleration enters through ``K_DD`` only). Gains: the vehicle's
    (:func:`~quadenv.baselines.controllers.integrated_pd_gains`), corrected phi formula (E8) by
    default; the look-ahead entries are not used.
    """

    def __init__(self, env=None, *, gains: IntegratedPDGains | None = None,
                 phi_formula: str = "corrected", feedforward: bool = True, **spec) -> None:  # fmt: skip
        super().__init__(env, gains=gains, phi_formula=phi_formula, **spec)
        if not self.evaluation.moving_goal:
            raise ValueError(
                "TrackPolicy flies a moving reference; the task's evaluation declares a goal that"
                " holds still (no reference_entries)"
            )
        if not isinstance(feedforward, (bool, np.bool_)):
            raise ValueError(f"feedforward must be True or False, got {feedforward!r}")
        self.feedforward = bool(feedforward)
        self._k_p = np.asarray(self.gains.position_p)
        if self.feedforward and np.any(self._k_p <= 0.0):
            raise ValueError(f"the feed-forward needs gains.position_p > 0, got {self.gains.position_p}")

    def _wrench(self, est: Estimate) -> np.ndarray:
        zero = np.zeros_like(est.position)
        v_ref, a_ref = est.reference_velocity, est.reference_acceleration
        offset = zero
        if self.feedforward:
            offset = drag_compensated(a_ref, v_ref, self.params) / self._k_p  # Eq. 27
        reference = TrajectorySample(offset, v_ref, a_ref, zero, zero)
        return self.controller(est.position, est.velocity, est.eta, est.eta_dot, reference)
