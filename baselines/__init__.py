"""Scripted baselines: the paper's controllers, trajectory generator and feed-forward, as policies.

Blocks (each with one interface, as plant, controller and trajectory generator are kept apart):

* :mod:`baselines.trajectory` - the jounce trajectory of Section 5.1 (Eq. 28 with E9), closed form;
* :mod:`baselines.inversion` - the feed-forward of Section 5 (Eqs. 25-27 with E7 and E8);
* :mod:`baselines.controllers` - the PD stabiliser (Eq. 23) and the integrated PD (Eqs. 29-30),
  with the gains of Table 2, Table 3 and :data:`SHIPPED`;
* :mod:`baselines.policies` - the baselines with Stable-Baselines3's ``predict`` interface;
* :mod:`baselines.tuning` - stability analysis at hover and the search behind :data:`SHIPPED`;
* :mod:`baselines.open_loop` - the Section 3 rotor-speed schedule;
* :mod:`baselines.reproduce` - the paper's figures and numbers (``quadenv reproduce``).

Controllers output a thrust and torques; only :mod:`quadenv.rotors` knows rotor speeds.
"""

from baselines.controllers import (
    SHIPPED,
    TABLE2,
    TABLE3,
    IntegratedPD,
    IntegratedPDGains,
    StabiliserGains,
    pd_stabiliser,
)
from baselines.inversion import attitude_and_thrust, feedforward, feedforward_rotor_speeds
from baselines.policies import CheckpointTrackerPolicy, HoverCascadePolicy, PDStabiliserPolicy, env_spec
from baselines.trajectory import JounceLeg, JounceProfile, TrajectorySample, leg_reference

__all__ = [
    "SHIPPED",
    "TABLE2",
    "TABLE3",
    "CheckpointTrackerPolicy",
    "HoverCascadePolicy",
    "IntegratedPD",
    "IntegratedPDGains",
    "JounceLeg",
    "JounceProfile",
    "PDStabiliserPolicy",
    "StabiliserGains",
    "TrajectorySample",
    "attitude_and_thrust",
    "env_spec",
    "feedforward",
    "feedforward_rotor_speeds",
    "leg_reference",
    "pd_stabiliser",
]
