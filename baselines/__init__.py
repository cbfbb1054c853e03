"""Scripted baselines: the paper's controllers, trajectory generator and feed-forward, as policies.

Blocks (each with one interface, as plant, controller and trajectory generator are kept apart):

* :mod:`quadenv.baselines.trajectory` - the jounce trajectory of Section 5.1 (Eq. 28, E9), closed form
  (computed by :mod:`quadenv.sim.trajectory`, which the Track env's kernel compiles);
* :mod:`quadenv.baselines.inversion` - the feed-forward of Section 5 (Eqs. 25-27 with E7 and E8);
* :mod:`quadenv.baselines.controllers` - the PD stabiliser (Eq. 23) and the integrated PD (Eqs. 29-30),
  with the gains of Table 2, Table 3 and :data:`SHIPPED`;
* :mod:`quadenv.baselines.policies` - the baselines with Stable-Baselines3's ``predict`` interface
  (on Track, :class:`TrackPolicy`: the integrated PD with the feed-forward, ``track_pd``);
* :mod:`quadenv.baselines.lqr` - LQR on the env's step linearised at hover (:class:`LQRPolicy`,
  ``lqr``); :mod:`quadenv.baselines.mpc` - constrained linear MPC with OSQP on the same model
  (:class:`MPCPolicy`, ``mpc``); :mod:`quadenv.baselines.optimal` - the optimal-control bound on
  hover (CasADi and IPOPT), :func:`~quadenv.baselines.optimal.optimal_bound`; these three need
  ``pip install "quadenv[optimal]"``;
* :mod:`quadenv.baselines.tuning` - stability analysis at hover and the search behind :data:`SHIPPED`;
* :mod:`quadenv.baselines.open_loop` - the Section 3 rotor-speed schedule;
* :mod:`quadenv.baselines.reproduce` - the paper's figures and numbers (``quadenv reproduce``).

Controllers output a thrust and torques; only :mod:`quadenv.sim.rotors` knows rotor speeds.
"""

from quadenv.baselines.controllers import (
    SHIPPED,
    TABLE2,
    TABLE3,
    IntegratedPD,
    IntegratedPDGains,
    StabiliserGains,
    pd_stabiliser,
)
from quadenv.baselines.inversion import attitude_and_thrust, feedforward, feedforward_rotor_speeds
from quadenv.baselines.lqr import LQRPolicy, LQRWeights
from quadenv.baselines.mpc import MPCPolicy
from quadenv.baselines.policies import (
    CheckpointTrackerPolicy,
    HoverCascadePolicy,
    PDStabiliserPolicy,
    TrackPolicy,
    env_spec,
)
from quadenv.baselines.trajectory import JounceLeg, JounceProfile, TrajectorySample, leg_reference

# The scripted baselines by name (the names train/policies.py gives them).
POLICIES = {
    "pd_stabiliser": PDStabiliserPolicy,
    "cascade": HoverCascadePolicy,
    "tracker": CheckpointTrackerPolicy,
    "track_pd": TrackPolicy,
    "lqr": LQRPolicy,
    "mpc": MPCPolicy,
}

__all__ = [
    "POLICIES",
    "SHIPPED",
    "TABLE2",
    "TABLE3",
    "CheckpointTrackerPolicy",
    "HoverCascadePolicy",
    "IntegratedPD",
    "IntegratedPDGains",
    "JounceLeg",
    "JounceProfile",
    "LQRPolicy",
    "LQRWeights",
    "MPCPolicy",
    "PDStabiliserPolicy",
    "StabiliserGains",
    "TrackPolicy",
    "TrajectorySample",
    "attitude_and_thrust",
    "env_spec",
    "feedforward",
    "feedforward_rotor_speeds",
    "leg_reference",
    "pd_stabiliser",
]
