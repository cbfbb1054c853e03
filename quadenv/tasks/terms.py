"""Names shared by every task: the reward terms of the goal-seeking tasks and the termination
reasons (the step's own, :data:`quadenv.sim.rows.TERMINATION_REASONS`)."""

from quadenv.sim.rows import TERMINATION_REASONS

# Reward terms of the goal-seeking tasks, in this order (``info["reward_terms"]``); each is logged
# weighted, so that they sum to the reward. Their definitions: quadenv.tasks.base.RewardWeights.
REWARD_TERMS = (
    "alive",
    "position",
    "progress",
    "reach",
    "attitude",
    "rates",
    "effort",
    "crash",
    "proximity",
    "velocity",
    "approach",
)

__all__ = ["REWARD_TERMS", "TERMINATION_REASONS"]
