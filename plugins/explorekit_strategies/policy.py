"""``policy``: a learned frontier choice, a saved policy (``explorekit.policy_file``) run as a strategy.

At every decision it builds the observation the policy was trained on (``explorekit.frontier_observation``:
the rendered map, IG, path distance, S(f) and length of the nearest frontiers, the pose) and returns the
policy's scores as its own utility (``protocols.UtilityStrategy``); the core adds β·S(f) and picks the
highest. A frontier beyond the policy's slots scores below every slotted one. IG is the estimate of the
strategy named by ``ig`` (the ``strategy`` the environment was configured with while the policy
learned: ``ig`` optimistic, ``ig_star`` the oracle, ``nf`` none), so the policy sees its training
features again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from explorekit.frontier_observation import candidate_slots, frontier_features, map_image, pose_array
from explorekit.protocols import DecisionContext
from explorekit.utility import frontier_distances, frontier_saliency
from explorekit.validation import ConfigError, check_choice, check_range
from explorekit_strategies.information_gain import GainConfig, InformationGain, NearestFrontier, OracleInformationGain

GAINS = {"ig": InformationGain, "ig_star": OracleInformationGain, "nf": NearestFrontier}


@dataclass
class PolicyConfig:
    """``path``: the saved policy file; ``ig`` and ``ig_beams``: the IG estimate its features hold."""

    path: str | None = None
    ig: str = "ig"
    ig_beams: int = 360

    def __post_init__(self) -> None:
        if not self.path:
            raise ConfigError("strategy.path must name a saved policy file (explorekit.policy_file.save_policy), "
                              "e.g. strategy=policy strategy.path=policy.pt")
        check_choice("strategy.ig", self.ig, list(GAINS))
        check_range("strategy.ig_beams", self.ig_beams, low=1, integer=True)


class LearnedPolicy:
    """A saved policy's scores of the nearest frontiers as the strategy's utility."""

    name: ClassVar[str] = "policy"
    Config: ClassVar[type] = PolicyConfig

    def __init__(self, config: PolicyConfig) -> None:
        from explorekit.policy_file import load_policy

        self.config = config
        self.policy = load_policy(config.path)
        gain = GAINS[config.ig]
        self.gain = gain(GainConfig(alpha=0.0 if gain is NearestFrontier else 0.5, ig_beams=config.ig_beams))

    def utility(self, ctx: DecisionContext) -> np.ndarray:
        """The policy's score of each frontier; those without a slot score below the lowest slotted one."""
        settings = self.policy.settings
        dist = frontier_distances(ctx.frontiers, ctx.distances_m)
        slots = candidate_slots(dist, settings.max_frontiers)
        features, mask = frontier_features(ctx.frontiers, self.gain.information_gain(ctx), dist,
                                           frontier_saliency(ctx.frontiers, ctx.saliency), ctx.known.resolution_m,
                                           slots, settings.max_frontiers)
        image = map_image(ctx.known, settings) if settings.include_map else None
        scores = self.policy.scores(image, features, mask, pose_array(ctx.pose))[: len(slots)]
        utility = np.full(len(ctx.frontiers), scores.min() - 1.0 if np.all(np.isfinite(scores)) else np.nan)
        utility[slots] = scores
        return utility
