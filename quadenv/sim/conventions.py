"""The conventions of quadenv, declared once and imported everywhere.

Frames
    Inertial frame: x, y horizontal, **z up**; gravity is ``-g`` along z (the paper's Figure 1).
    Body frame: origin at the centre of mass, **x and y along the arms**, z along the rotor axes.
    ``R_IB`` (the paper's R, Eq. 3) maps body vectors to inertial ones; Euler angles are Z-Y-X:
    ``R_IB = R_z(psi) R_y(theta) R_x(phi)``.

Rotors (Figure 1)
    Rotor 1 on +x, rotor 2 on +y, rotor 3 on -x, rotor 4 on -y (each at distance ``l``).
    Rotors 1 and 3 spin one way, 2 and 4 the other, so the reaction torques give
    ``tau_psi = b (-w1^2 + w2^2 - w3^2 + w4^2)``. The paper's Eq. 8 prints the yaw torque as the
    plain sum of the rotor torques; that is erratum E2. The sign used here is the one that Eq. 24
    (the mixer) inverts, that Eq. 11's ``omega_Gamma = w1 - w2 + w3 - w4`` assumes and that
    reproduces Figures 2-4. Forward model and mixer use the same sign, or a yaw controller diverges.
    Roll: raising w4 and lowering w2 gives a positive roll torque ``tau_phi = l k (w4^2 - w2^2)``;
    pitch: raising w3 and lowering w1 gives ``tau_theta = l k (w3^2 - w1^2)``.

State layout (12 floats, float64)
    ``[x, y, z, phi, theta, psi, vx, vy, vz, p, q, r]``: inertial position xi [m], Z-Y-X Euler angles
    eta [rad], inertial velocity xi_dot [m/s], body angular rates nu [rad/s]. The Euler-angle
    kinematics are singular at theta = +-90 degrees (det W_eta = cos theta; erratum E1 corrects the
    paper's condition), so environments end an episode well before that tilt.

Units
    SI throughout: m, s, kg, N, N m, rad, rad/s. Rotor speeds ``omega`` in rad/s. Angles enter and
    leave the public API in radians; configuration files may state degrees where a key says so
    (``*_deg``).
"""

from __future__ import annotations

STATE_SIZE = 12
STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r")
STATE_UNITS = ("m", "m", "m", "rad", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")

# Where each 3-vector of the state starts: integer constants, which compiled code reads as such.
POS_START, ETA_START, VEL_START, RATES_START = 0, 3, 6, 9

# Slices of the state vector.
POS = slice(POS_START, POS_START + 3)  # xi, inertial position [m]
ETA = slice(ETA_START, ETA_START + 3)  # eta = (phi, theta, psi), Z-Y-X Euler angles [rad]
VEL = slice(VEL_START, VEL_START + 3)  # xi_dot, inertial velocity [m/s]
RATES = slice(RATES_START, RATES_START + 3)  # nu = (p, q, r), body angular rates [rad/s]

# Indices of single components, for code that works one env at a time.
X, Y, Z, PHI, THETA, PSI, VX, VY, VZ, P, Q, R = range(STATE_SIZE)

NUM_ROTORS = 4
# Rotor i (1-based in the paper, 0-based in arrays) sits at l * ROTOR_POSITIONS_B[i] in the body
# frame, where Eq. 8's torques put it: tau_phi = l k (w4^2 - w2^2) is the roll torque of thrusts on
# +y (rotor 4) and -y (rotor 2), tau_theta = l k (w3^2 - w1^2) the pitch torque of thrusts on -x
# (rotor 3) and +x (rotor 1).
ROTOR_POSITIONS_B = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # times l
# Reaction-torque sign of each rotor about body z (E2): rotors 1 and 3 give -b w^2,
# rotors 2 and 4 give +b w^2.
ROTOR_YAW_SIGN = (-1.0, 1.0, -1.0, 1.0)

# Layout of a wrench command: collective thrust along body z [N], then body torques [N m].
WRENCH_NAMES = ("thrust", "tau_phi", "tau_theta", "tau_psi")
