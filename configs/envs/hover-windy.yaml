# Hover in wind and gusts, through the flight-controller interface (rate set-points).
id: quadenv/Hover-v0
kwargs:
  action_mode: thrust_rates
  disturbances:
    wind_velocity: [1.0, 0.5, 0.0]  # m/s, inertial
    gust_std: 0.5                   # m/s per component
    gust_timescale: 1.0             # s
