# quadenv benchmark: the shipped agents against the baselines (the command's defaults, written out).
# Every key is optional: a file or `--set key=value` changes only what it names; a suite given
# here overrides only the keys it names of the default suite of that name (null drops a suite).

# Baselines by name (random, pd_stabiliser, cascade, tracker, track_pd, lqr, mpc), `agents` for
# every shipped agent, or a shipped agent's name or an agent's path. A policy runs on the suites of
# its task only (random, lqr, mpc: every task; pd_stabiliser, cascade, tracker: hover and
# checkpoint; track_pd: track; an agent: the env id it was trained on). lqr and mpc need the
# `optimal` extra (scipy, OSQP).
policies: [random, pd_stabiliser, cascade, tracker, track_pd, lqr, mpc, agents]

episodes: 100      # per suite, run as one batch (one env per episode)
seed: 100000       # env i of every suite is seeded seed + i (training uses 0..999, its evaluation 10000..)
out: out/benchmark # benchmark.md, benchmark.json and the PNG plots
plots: true
success_radius: 0.1  # m: hover and track success and settling: within this of the target ...
success_window: 1.0  # s: ... over the last second of the episode, without a crash
suite_names: null    # run only these suites (default: all)

suites:
  hover:  # the default task: hold the target from the perturbed start
    env_id: quadenv/Hover-v0
  hover_wind:  # a steady 1.1 m/s wind (0.28 N, 6 % of the weight), gusts and sensor noise
    env_id: quadenv/Hover-v0
    kwargs:
      disturbances:
        wind_velocity: [1.0, 0.5, 0.0]  # m/s, inertial
        gust_std: 0.5                   # m/s per component
        gust_timescale: 1.0             # s
        observation_noise_std: 0.005    # in the units of each observation entry
  hover_heavy:  # the simulated vehicle 20 % heavier than the nominal one the controllers assume
    env_id: quadenv/Hover-v0
    vehicle: {m: 1.2}  # factors of nominal QuadParams fields: m, I_M, Ax, Ay, Az
  hover_light:  # 20 % lighter
    env_id: quadenv/Hover-v0
    vehicle: {m: 0.8}
  checkpoint_L:  # the default L course of Figure 14's kind
    env_id: quadenv/Checkpoint-v0
  checkpoint_random:  # a random course of 4 legs per episode
    env_id: quadenv/Checkpoint-v0
    kwargs: {layout: random}
  checkpoint_wind:  # the L course in hover_wind's wind and gusts
    env_id: quadenv/Checkpoint-v0
    kwargs:
      disturbances:
        wind_velocity: [1.0, 0.5, 0.0]
        gust_std: 0.5
        gust_timescale: 1.0
  track:  # follow Section 5's jounce legs through the L course (the tracking error to the reference)
    env_id: quadenv/Track-v0
  track_wind:  # the same in hover_wind's wind and gusts
    env_id: quadenv/Track-v0
    kwargs:
      disturbances:
        wind_velocity: [1.0, 0.5, 0.0]
        gust_std: 0.5
        gust_timescale: 1.0
