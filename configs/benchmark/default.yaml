# quadenv benchmark: the shipped agents against the baselines (the command's defaults, written out).
# Every key is optional: a file or `--set key=value` changes only what it names; a suite given
# here overrides only the keys it names of the default suite of that name (null drops a suite).

# Baselines by name (random, pd_stabiliser, cascade, tracker, track_pd, lqr, mpc, lqr_integral,
# mpc_integral), `reference`
# for each task's declared reference policy, `agents` for every shipped agent, a shipped agent's
# name or an agent's path, or module:Class (a scripted policy of one's own). A policy runs on the
# suites of the tasks it flies, by their declared evaluation (random: every task; lqr, mpc: every
# task that declares its evaluation; pd_stabiliser, cascade, tracker: a goal that holds still;
# lqr_integral, mpc_integral: one goal that holds still, hover; track_pd: a moving reference; an
# agent: the env id it was trained on). The lqr and mpc families need the `optimal` extra (scipy,
# OSQP).
policies: [random, pd_stabiliser, cascade, tracker, track_pd, lqr, mpc, lqr_integral, mpc_integral, agents]

episodes: 100      # per suite, run as one batch (one env per episode)
seed: 100000       # env i of every suite is seeded seed + i (training uses 0..999, its evaluation 10000..)
out: out/benchmark # benchmark.md, benchmark.json and the PNG plots
plots: true
success_radius: 0.1  # m: success by holding the goal (hover, track), and settling: within this ...
success_window: 1.0  # s: ... over the last second of the episode, without a crash
suite_names: null    # run only these suites (default: all)

# The suites: every registered task's own (its Evaluation.suites: hover, hover_wind, hover_heavy,
# hover_light, hover_crazyflie, hover_crazyflie_gap, checkpoint_L, checkpoint_random,
# checkpoint_wind, track, track_wind for the shipped tasks; a task of one's own adds its suites
# where its module is imported, --import MODULE). A suite given here overrides only the keys it
# names (kwargs and vehicle merged key by key), a new name adds one, null drops one:
#   suites:
#     hover_wind: {kwargs: {disturbances: {gust_std: 1.0}}}
#     hover_far: {env_id: quadenv/Hover-v0, kwargs: {target: [0, 0, 3]}}
suites: {}
