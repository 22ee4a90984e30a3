"""Population evaluation: the worker-side rollout and the serial / local / ray back-ends."""

from __future__ import annotations

from morph_rl.evaluation.backends import BACKENDS, Evaluator, make_evaluator
from morph_rl.evaluation.rollout import (
    NO_SHAPING,
    EpisodeResults,
    RewardShaping,
    RolloutConfig,
    evaluate_genomes,
    rollout_episodes,
)

__all__ = [
    "BACKENDS",
    "NO_SHAPING",
    "EpisodeResults",
    "Evaluator",
    "RewardShaping",
    "RolloutConfig",
    "evaluate_genomes",
    "make_evaluator",
    "rollout_episodes",
]
