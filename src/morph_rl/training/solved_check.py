"""``stop_when_solved``: an evaluation at or above the robot's solved score (the walker's 300)
stops a run only once a long check of the same genome, on episodes the evaluation has not seen,
agrees."""

from __future__ import annotations

import logging
import math

import torch

from morph_rl.evaluation.base import Evaluator, evaluate_one_genome
from morph_rl.seeds import check_seeds
from morph_rl.training.state import TrainState

log = logging.getLogger(__name__)


def check_solved(
    evaluator: Evaluator,
    candidates: dict[str, torch.Tensor],
    scores: dict[str, float],
    state: TrainState,
    episodes: int,
    eval_episodes: int,
    threshold: float,
    margin: float = 0.0,
) -> dict[str, float]:
    """Whether this evaluation solved the task: its top genome scored >= ``threshold`` (the
    robot's solved score) on the eval seeds and then, over ``episodes``
    episodes on the check seeds (:mod:`morph_rl.seeds`), still >= ``threshold``, less ``margin``
    standard errors of the check's mean (without a check, ``episodes=0``, the eval decides).

    A genome stopped at the first check its mean passes is, on fresh episodes, about as likely
    to score below ``threshold`` as above it when its true mean sits near ``threshold``; the
    margin asks the check to clear it by more than its own noise.

    A genome that passes is recorded in ``state.solved`` and becomes ``best_eval``, so the
    run's final test (``python -m morph_rl.evaluate``, on test seeds neither the eval nor the
    check has seen) scores the genome that stopped it.

    Args:
        evaluator: scores the check's episodes.
        candidates: the evaluated plain genomes by name (``"mean"``, ``"best"``).
        scores: their eval raw return means.
        state: the run's state (``solved`` and ``best_eval`` are set on success).
        episodes: ``eval.solved_check_episodes``.
        eval_episodes: ``eval.episodes`` (recorded as the check's length without a check).
        threshold: the raw return that counts as solved.
        margin: ``eval.solved_check_margin``, in standard errors of the check's mean.

    Returns:
        The check's metrics (none when no genome reached 300).
    """
    finite = {name: score for name, score in scores.items() if math.isfinite(score)}
    if not finite or max(finite.values()) < threshold:
        return {}
    name = max(finite, key=finite.get)
    genome = candidates[name]
    metrics = {}
    score = bound = finite[name]
    if episodes:
        results = evaluate_one_genome(evaluator, genome.numpy(), check_seeds(episodes))
        raw = results.raw_returns[:, 0]
        score = float(raw.mean())
        spread = float(raw.std(ddof=1)) if episodes > 1 else 0.0
        bound = score - margin * spread / math.sqrt(episodes)
        metrics = {
            "eval/solved_check/raw_return_mean": score,
            "eval/solved_check/raw_return_std": float(raw.std()),
            "eval/solved_check/fall_fraction": float(results.fell.mean()),
        }
        if margin:
            metrics["eval/solved_check/lower_bound"] = bound
    log.info(
        "generation %d: %s genome scored %.1f on the eval seeds; %s",
        state.generation,
        name,
        finite[name],
        f"{score:.1f} over {episodes} episodes (less the margin: {bound:.1f})"
        if episodes
        else "no check",
    )
    if bound >= threshold:
        state.solved = {
            "generation": state.generation,
            "which": name,
            "episodes": episodes or eval_episodes,
            "raw_return_mean": score,
        }
        state.offer_best_eval(genome, finite[name], name, force=True)
    return metrics
