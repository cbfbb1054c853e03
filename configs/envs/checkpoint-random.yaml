# Checkpoint courses drawn anew at every reset, with a light wind.
id: quadenv/Checkpoint-v0
kwargs:
  layout: random
  num_checkpoints: 5
  reach_radius: 0.25
  disturbances:
    wind_velocity: [0.5, 0.0, 0.0]
    gust_std: 0.2
