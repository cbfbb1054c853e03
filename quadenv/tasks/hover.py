"""Hover: hold a target position, level and at yaw 0, from a perturbed start (the paper's Section 4)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping
from quadenv.tasks.base import RewardWeights, StartDistribution, check_tilt_limit


def _hover_weights() -> RewardWeights:
    # what PPO trains past the PD cascade with (docs/training.md): every step of flight pays (alive
    # outweighs the position term within 1 m), the linear term pulls from anywhere, proximity
    # ranks the approach by its squared error and rewards holding the target exactly
    return RewardWeights(
        alive=0.5, position=0.5, proximity=1.0, proximity_scale=0.5, attitude=0.2, rates=0.01,
        effort=0.02, crash=10.0,
    )  # fmt: skip


@dataclass(frozen=True)
class HoverTask:
    """Configuration of the hover task.

    target: target position [m]. start: the perturbation of the start around the target.
    arena_half_extent: the flight volume is the box target +- this [m] per axis.
    tilt_limit_deg: tilt (angle between body z and inertial z) that ends the episode [deg].
    reward: the weights of the reward terms.
    """

    target: tuple[float, float, float] = (0.0, 0.0, 1.0)
    start: StartDistribution = field(default_factory=StartDistribution)
    arena_half_extent: float = 4.0
    tilt_limit_deg: float = 75.0
    reward: RewardWeights = field(default_factory=_hover_weights)

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", check_vector("target", self.target))
        object.__setattr__(
            self,
            "arena_half_extent",
            check_number("arena_half_extent", self.arena_half_extent, low=0.0, low_open=True),
        )
        object.__setattr__(self, "tilt_limit_deg", check_tilt_limit(self.tilt_limit_deg))
        if self.start.position >= self.arena_half_extent:
            raise ValueError(
                f"start.position ({self.start.position}) must be below arena_half_extent "
                f"({self.arena_half_extent})"
            )

    @classmethod
    def from_dict(cls, values) -> HoverTask:
        return from_mapping(cls, values, "hover task")

    def goals(self, target=None) -> np.ndarray:
        """The goal array (1, 3) for a target (default: the configured one)."""
        target = self.target if target is None else check_vector("options['target']", target)
        return np.asarray(target, dtype=np.float64)[None, :]

    def bounds(self, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return goals[0] - self.arena_half_extent, goals[0] + self.arena_half_extent

    def sample_start(self, rng: np.random.Generator, goals: np.ndarray) -> np.ndarray:
        return self.start.sample(rng, goals[0])
