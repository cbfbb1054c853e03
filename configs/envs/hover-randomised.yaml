# Hover with domain randomisation, sensor noise and a motor lag: for policies that must transfer.
id: quadenv/Hover-v0
kwargs:
  action_mode: thrust_rates
  include_last_action: true
  disturbances:
    observation_noise_std: 0.005
    motor_tau: 0.03       # s
    mass_range: 0.1       # +-10 % per episode
    inertia_range: 0.1
    k_range: 0.05
    b_range: 0.05
