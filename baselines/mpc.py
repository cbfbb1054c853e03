"""Constrained linear MPC on the LQR's model: the rotor box, a tilt limit and, in ``thrust_rates``
mode, the rate set-point limit, with OSQP.

At every control step, for the error state ``x_0`` of :meth:`LinearPolicy.error_state
<quadenv.baselines.lqr.LinearPolicy.error_state>`, over ``horizon`` steps of the model of
:func:`quadenv.baselines.lqr.hover_model`::

    minimise    sum_{k<N} (x_k^T Q x_k + u_k^T R u_k) + x_N^T P x_N
    subject to  x_{k+1} = A x_k + B u_k
                omega_min^2 <= Mix(ff + S u_k) <= omega_max^2   (k < N; the rotor box, Eq. 24)
                |phi_k|, |theta_k| <= tilt_max                  (1 <= k <= N; soft)
                |nu_k + tau_k / (I K)| <= rate_max              (k < N; thrust_rates only; soft)

with the LQR's weights and its Riccati solution ``P`` as the terminal cost, so that where no
constraint binds the first input is the LQR's, ``u_0 = -K x_0`` (``tests/test_lqr_mpc.py``). The
rotor box bounds the thrust to [T_min, T_max] and the torques to what the rotors can give
together with it; ``Mix`` is the exact Eq. 24 (:func:`quadenv.mixer_inverse`), ``S`` the input
scale, ``ff`` the feed-forward wrench (hover, or the reference's thrust on Track). The tilt limit
keeps the plan where the linear model holds; the rate limit is the ``thrust_rates`` mode's
saturation of its set-point (the inner loop of :class:`quadenv.sim.actions.RateLoop`, linearised).
Both are soft: each row has a slack ``eps >= 0`` priced ``SLACK_WEIGHT eps^2 / 2``, so that a
plan exists where the vehicle is already past a limit; the rotor box is hard.

Condensed: the inputs ``U = (u_0 .. u_{N-1})`` are the QP's variables, ``X = Phi x_0 + Gamma
U``. The QP's matrices depend on the model only; its linear cost and bounds on ``x_0``. Per env
the unconstrained optimum ``U = -H^-1 F x_0`` is computed for the whole batch at once, and where
it meets every constraint it is the QP's solution exactly (a convex QP's unconstrained minimiser
that is feasible is its minimiser); the other envs each solve their own OSQP problem, set up once
and updated with ``update(q=..., l=..., u=...)``, warm-started from its previous solution. A QP
that OSQP does not solve falls back to the LQR's input. The wrench is then saturated to the rotor
box by the mixer and encoded for the env's action mode, as the LQR's.
"""

from __future__ import annotations

import numpy as np

from quadenv.baselines.lqr import LinearPolicy, LQRWeights, saturate
from quadenv.baselines.policies import Estimate

OSQP_SETTINGS = {
    "eps_abs": 1e-5,
    "eps_rel": 1e-5,
    "max_iter": 4000,
    "polishing": True,
    "verbose": False,
}
FEASIBILITY_TOLERANCE = 1e-9  # slack on the constraints when checking the unconstrained optimum
# the price eps^2 SLACK_WEIGHT / 2 of going eps beyond a soft limit [rad or rad/s], in the cost's
# units (a quadratic price: with a linear one, an exact penalty, OSQP needs 10 times the iterations)
SLACK_WEIGHT = 1e4


def _osqp():
    try:
        import osqp
    except ModuleNotFoundError:
        message = 'the MPC baseline needs OSQP: pip install "quadenv[optimal]"'
        raise ModuleNotFoundError(message) from None
    return osqp


def condensed(A, B, Q, R, P, horizon: int):
    """``(Phi, Gamma, H, F)`` of the horizon problem: ``X = Phi x_0 + Gamma U`` (X: x_1 .. x_N
    stacked, (N n,)), cost ``U^T H U + 2 x_0^T F^T U + const`` (H (N m, N m), F (N m, n))."""
    n, m = B.shape
    N = horizon
    Phi = np.zeros((N * n, n))
    Gamma = np.zeros((N * n, N * m))
    power = np.eye(n)
    powers = []
    for k in range(N):
        powers.append(power)
        power = A @ power
        Phi[k * n : (k + 1) * n] = power
    for k in range(N):  # x_{k+1} = sum_{j<=k} A^(k-j) B u_j
        for j in range(k + 1):
            Gamma[k * n : (k + 1) * n, j * m : (j + 1) * m] = powers[k - j] @ B
    Qbar = np.zeros((N * n, N * n))
    for k in range(N):
        Qbar[k * n : (k + 1) * n, k * n : (k + 1) * n] = Q if k < N - 1 else P
    Rbar = np.kron(np.eye(N), R)
    H = Gamma.T @ Qbar @ Gamma + Rbar
    H = 0.5 * (H + H.T)
    F = Gamma.T @ Qbar @ Phi
    return Phi, Gamma, H, F


class MPCPolicy(LinearPolicy):
    """Constrained linear MPC (module docstring) with the LQR's model and weights.

    ``horizon``: steps of the plan (N); ``tilt_max_deg``: the limit on the planned roll and
    pitch; ``rate_limit``: whether to constrain the rate set-point (default: in ``thrust_rates``
    mode); ``osqp_settings`` update :data:`OSQP_SETTINGS`. Other keywords as
    :class:`quadenv.baselines.lqr.LQRPolicy`. ``last_plan`` holds the last call's inputs U (N_env,
    N, 4) and predicted states x_1 .. x_N (N_env, N, n) relative to the goal (n = 12, or 16 with
    the rotor speeds of a motor lag), ``last_slack`` the slacks of its soft limits (N_env, rows:
    roll and pitch per step, then the rate set-points per step; 0 where the limits held), and
    ``qp_solves`` counts the QPs solved. With a motor lag the rotor box bounds the commanded
    rotor speeds, which the lag then follows."""

    def __init__(self, env=None, *, weights: LQRWeights | None = None, horizon: int = 10,
                 tilt_max_deg: float = 45.0, rate_limit: bool | None = None,
                 osqp_settings: dict | None = None, **kwargs) -> None:  # fmt: skip
        super().__init__(env, weights=weights, **kwargs)
        _osqp()  # the error that names the extra now, not at the first constrained step
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        if not (isinstance(tilt_max_deg, (int, float)) and 0.0 < tilt_max_deg < 90.0):
            raise ValueError(f"tilt_max_deg must be a number in (0, 90), got {tilt_max_deg!r}")
        self.horizon = N = int(horizon)
        self.tilt_max = float(np.radians(tilt_max_deg))
        self.rate_limit = self.action_mode == "thrust_rates" if rate_limit is None else bool(rate_limit)
        self.osqp_settings = {**OSQP_SETTINGS, **(osqp_settings or {})}
        model = self.model
        n = model.num_states
        self.Phi, self.Gamma, self.H, self.F = condensed(model.A, model.B, self.Q, self.R, self.P,
                                                         N)  # fmt: skip
        self.G = -np.linalg.solve(self.H, self.F)  # the unconstrained optimum U = G x_0
        # the constraint rows on U and the parts of their bounds that move with x_0 (C_x x_0)
        from quadenv.sim.rotors import mixer_inverse

        mix = mixer_inverse(np.eye(4), self.params).T  # squared speeds = mix @ wrench
        self._mix = mix
        # Mix S u_k, in units of omega_max^2 so that every row is of order 1 (OSQP's tolerances)
        self._box_unit = self.params.omega_max**2
        box = np.kron(np.eye(N), mix * model.input_scale / self._box_unit)
        tilt_rows = np.ravel([[k * n + 3, k * n + 4] for k in range(N)])
        rows = [box, self.Gamma[tilt_rows]]
        moving = [np.zeros((4 * N, n)), self.Phi[tilt_rows]]
        if self.rate_limit:
            # nu_k + tau_k / (I K): nu_0 from x_0, nu_k (k >= 1) predicted
            scale = model.input_scale[1:] / (self.params.inertia * np.asarray(self.rate_loop.gain))
            torque = np.zeros((3, 4))
            torque[:, 1:] = np.diag(scale)
            rate_rows = np.kron(np.eye(N), torque)
            rate_moving = np.zeros((3 * N, n))
            rate_moving[0:3, 9:12] = np.eye(3)
            for k in range(1, N):
                rate_rows[3 * k : 3 * k + 3] += self.Gamma[(k - 1) * n + 9 : (k - 1) * n + 12]
                rate_moving[3 * k : 3 * k + 3] = self.Phi[(k - 1) * n + 9 : (k - 1) * n + 12]
            rows.append(rate_rows)
            moving.append(rate_moving)
        self.C = np.vstack(rows)
        self._C_x = np.vstack(moving)
        # The QP OSQP solves: the state limits (tilt, rates) soft, each row with a slack eps >= 0
        # priced eps^2 SLACK_WEIGHT / 2 (a plan always exists, even where the state is already
        # past a limit); z = (U, eps)
        soft = np.arange(self.C.shape[0]) >= 4 * N
        num_slack = int(soft.sum())
        self._num_slack = num_slack
        slack_of = np.zeros((self.C.shape[0], num_slack))
        slack_of[soft] = np.eye(num_slack)
        self._soft = soft
        self._qp_A = np.vstack([
            np.hstack([self.C[~soft], np.zeros(((~soft).sum(), num_slack))]),
            np.hstack([self.C[soft], slack_of[soft]]),  # C U + eps >= low
            np.hstack([self.C[soft], -slack_of[soft]]),  # C U - eps <= high
            np.hstack([np.zeros((num_slack, 4 * N)), np.eye(num_slack)]),  # eps >= 0
        ])  # fmt: skip
        self._qp_P = np.block([
            [self.H, np.zeros((4 * N, num_slack))],
            [np.zeros((num_slack, 4 * N)), SLACK_WEIGHT * np.eye(num_slack)],
        ])  # fmt: skip
        self._solvers: list = []
        self.last_plan: tuple[np.ndarray, np.ndarray] | None = None
        self.qp_solves = 0

    def _allocate(self, n: int) -> None:
        super()._allocate(n)
        self._solvers = [None] * n

    def bounds(self, x, ff, eta_ref=None) -> tuple[np.ndarray, np.ndarray]:
        """The constraints' bounds ``(l, u)`` (N_env, rows) on ``C U`` for error states x and
        feed-forward wrenches ff (N_env, 4); ``eta_ref`` (N_env, 2): the roll and pitch that the
        error angles are relative to (Track), else 0."""
        num = x.shape[0]
        p = self.params
        square = ff @ self._mix.T  # the feed-forward's squared speeds (N_env, 4)
        low = [np.tile((p.omega_min**2 - square) / self._box_unit, self.horizon)]
        high = [np.tile((p.omega_max**2 - square) / self._box_unit, self.horizon)]
        offset = np.zeros((num, 2)) if eta_ref is None else eta_ref
        low.append(np.tile(-self.tilt_max - offset, self.horizon))
        high.append(np.tile(self.tilt_max - offset, self.horizon))
        if self.rate_limit:
            rate_max = np.tile(np.asarray(self.rate_loop.rate_max), self.horizon)
            low.append(np.broadcast_to(-rate_max, (num, rate_max.size)))
            high.append(np.broadcast_to(rate_max, (num, rate_max.size)))
        moving = x @ self._C_x.T
        return np.hstack(low) - moving, np.hstack(high) - moving

    def plan(self, x, ff, eta_ref=None) -> np.ndarray:
        """The optimal inputs U (N_env, N * 4) of the horizon problems from error states x."""
        U = x @ self.G.T
        low, high = self.bounds(x, ff, eta_ref)
        CU = U @ self.C.T
        tol = FEASIBILITY_TOLERANCE * (1.0 + np.abs(CU))
        bind = np.flatnonzero(((CU < low - tol) | (CU > high + tol)).any(axis=1))
        slack = np.zeros((x.shape[0], self._num_slack))
        if bind.size:
            for i in bind:
                solved = self.solve_qp(i, x[i], low[i], high[i])
                if solved is None:  # the LQR's input for this step
                    U[i, 4:] = 0.0
                    U[i, :4] = -self.K @ x[i]
                else:
                    U[i] = solved[: U.shape[1]]
                    slack[i] = solved[U.shape[1] :]
        self.last_slack = slack
        return U

    def solve_qp(self, i: int, x, low, high) -> np.ndarray | None:
        """The QP of env i from error state x (n,) and the bounds (rows of ``C``) by OSQP: U
        (N * 4,), then the slacks of the soft limits; each env has its own problem, set up at its
        first call and updated after, warm-started from its last solution. None where OSQP does
        not solve it (the next call sets the problem up afresh)."""
        import scipy.sparse as sp

        if len(self._solvers) <= i:
            self._solvers += [None] * (i + 1 - len(self._solvers))
        soft, inf, k = self._soft, np.full(int(self._soft.sum()), np.inf), self._num_slack
        q = np.concatenate([self.F @ x, np.zeros(k)])
        qp_low = np.concatenate([low[~soft], low[soft], -inf, np.zeros(k)])
        qp_high = np.concatenate([high[~soft], inf, high[soft], np.full(k, np.inf)])
        solver = self._solvers[i]
        if solver is None:
            solver = _osqp().OSQP()
            solver.setup(sp.triu(sp.csc_matrix(self._qp_P), format="csc"), q,
                         sp.csc_matrix(self._qp_A), qp_low, qp_high, **self.osqp_settings)  # fmt: skip
            self._solvers[i] = solver
        else:
            solver.update(q=q, l=qp_low, u=qp_high)
        result = solver.solve(raise_error=False)
        self.qp_solves += 1
        if result.info.status not in ("solved", "solved inaccurate"):
            self._solvers[i] = None
            return None
        return result.x

    def _wrench(self, est: Estimate) -> np.ndarray:
        x, ff = self.error_state(est)
        eta_ref = est.eta[:, 0:2] - x[:, 3:5] if self.track else None
        U = self.plan(x, ff, eta_ref)
        N, n = self.horizon, self.model.num_states
        self.last_plan = (U.reshape(-1, N, 4), (x @ self.Phi.T + U @ self.Gamma.T).reshape(-1, N, n))
        return saturate(ff + U[:, :4] * self.model.input_scale, self.params)
