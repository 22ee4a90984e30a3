"""``stop_when_solved``: an evaluation >= 300 stops a run only once a long check confirms it."""

from __future__ import annotations

import numpy as np
import pytest

from morph_rl.composition import build_run
from morph_rl.evaluation.rollout import EpisodeResults
from morph_rl.seeds import check_seeds
from morph_rl.training.loop import Trainer

from ..helpers import compose_config


class ScriptedEvaluator:
    """Scores every genome ``eval_score`` on the eval seeds and ``check_score`` on the long
    check's seeds (told apart by their number), and records what it was asked."""

    def __init__(
        self, eval_score: float, check_score: float, check_episodes: int, check_spread: float = 0.0
    ) -> None:
        self.eval_score, self.check_score = eval_score, check_score
        self.check_episodes, self.check_spread = check_episodes, check_spread
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def evaluate(self, genomes, seeds, fitness_rule=None) -> EpisodeResults:
        self.calls.append((np.asarray(genomes), np.asarray(seeds)))
        results = EpisodeResults.empty(*np.shape(seeds), 24)
        check = len(seeds) == self.check_episodes
        results.raw_returns[:] = results.returns[:] = self.check_score if check else self.eval_score
        if check:  # half the episodes above the mean by the spread, half below
            signs = np.where(np.arange(len(seeds)) % 2 == 0, 1.0, -1.0)[:, None]
            results.raw_returns[:] += signs * self.check_spread
        results.lengths[:] = 1600
        return results


def make_trainer(tmp_path, *overrides: str) -> Trainer:
    cfg = compose_config("debug=tiny", "logger=csv", "stop_when_solved=true", *overrides)
    return Trainer(cfg, build_run(cfg), tmp_path)


@pytest.mark.parametrize("check_score, solved", [(310.0, True), (290.0, False)])
def test_an_eval_above_300_stops_the_run_only_if_the_long_check_agrees(
    tmp_path, check_score, solved
):
    trainer = make_trainer(tmp_path, "eval.solved_check_episodes=40")
    evaluator = ScriptedEvaluator(350.0, check_score, check_episodes=40)
    metrics = trainer.evaluate(evaluator)

    # the check scored the mean genome (the only candidate before any tell) on the seeds of
    # `python -m morph_rl.evaluate`
    genomes, seeds = evaluator.calls[-1]
    assert len(evaluator.calls) == 2
    np.testing.assert_array_equal(seeds[:, 0], check_seeds(40))
    np.testing.assert_array_equal(genomes, np.repeat(trainer.strategy.mu[None].numpy(), 40, 0))
    assert metrics["eval/solved_check/raw_return_mean"] == check_score
    assert (trainer.stop_reason() == "solved") is solved
    if solved:
        assert trainer.state.solved == {
            "generation": 0,
            "which": "mean",
            "episodes": 40,
            "raw_return_mean": check_score,
        }
        np.testing.assert_array_equal(trainer.state.best_eval["genome"], trainer.strategy.mu)
    else:
        assert trainer.state.solved is None


@pytest.mark.parametrize("check_score, solved", [(312.0, True), (308.0, False)])
def test_a_margin_asks_the_check_to_clear_300_by_its_standard_errors(tmp_path, check_score, solved):
    # 100 episodes at the mean +- 50: sample std 50.25, standard error 5.03, two of them 10.05
    trainer = make_trainer(tmp_path, "eval.solved_check_margin=2")
    evaluator = ScriptedEvaluator(350.0, check_score, check_episodes=100, check_spread=50.0)
    metrics = trainer.evaluate(evaluator)
    bound = check_score - 2 * 50.0 * np.sqrt(100 / 99) / 10
    assert metrics["eval/solved_check/raw_return_mean"] == pytest.approx(check_score)
    assert metrics["eval/solved_check/lower_bound"] == pytest.approx(bound)
    assert (trainer.stop_reason() == "solved") is solved
    # without the margin both pass
    plain = make_trainer(tmp_path / "plain")
    plain.evaluate(ScriptedEvaluator(350.0, check_score, check_episodes=100, check_spread=50.0))
    assert plain.stop_reason() == "solved"


def test_below_300_there_is_no_check(tmp_path):
    trainer = make_trainer(tmp_path)
    evaluator = ScriptedEvaluator(299.0, 400.0, check_episodes=100)
    metrics = trainer.evaluate(evaluator)
    assert len(evaluator.calls) == 1
    assert "eval/solved_check/raw_return_mean" not in metrics
    assert trainer.stop_reason() is None


def test_without_a_check_the_eval_decides(tmp_path):
    trainer = make_trainer(tmp_path, "eval.solved_check_episodes=0")
    evaluator = ScriptedEvaluator(301.0, 0.0, check_episodes=100)
    trainer.evaluate(evaluator)
    assert len(evaluator.calls) == 1
    assert trainer.stop_reason() == "solved"
    assert trainer.state.solved["episodes"] == trainer.cfg.eval.episodes


def test_a_negative_margin_is_refused():
    cfg = compose_config("debug=tiny", "eval.solved_check_margin=-1")
    with pytest.raises(ValueError, match="eval.solved_check_margin=-1.0 must be >= 0"):
        build_run(cfg)


def test_a_negative_check_length_is_refused():
    cfg = compose_config("debug=tiny", "eval.solved_check_episodes=-1")
    with pytest.raises(ValueError, match="eval.solved_check_episodes=-1 must be >= 0"):
        build_run(cfg)
