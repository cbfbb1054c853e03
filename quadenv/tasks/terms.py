"""Names shared by every task: the reward terms and the termination reasons."""

# Reward terms, in this order in every task (``info["reward_terms"]``); each is logged weighted,
# so that they sum to the reward. Their definitions: :class:`quadenv.tasks.base.RewardWeights`.
REWARD_TERMS = (
    "alive", "position", "progress", "reach", "attitude", "rates", "effort", "crash",
    "proximity", "velocity", "approach",
)  # fmt: skip

# Why an episode ended (``info["termination_reason"]``); the first entry: it goes on.
TERMINATION_REASONS = (None, "success", "out_of_bounds", "tilt", "non_finite")
