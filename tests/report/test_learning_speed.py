"""The learning-speed table: steps to each milestone per configuration, and test scores."""

from __future__ import annotations

import json

import numpy as np
import pytest

from morph_rl.analysis import load_runs
from morph_rl.analysis.learning_speed import learning_speed, write_learning_speed

from .conftest import write_run


def _finish(run, preset: str, solved_generation: int | None, test_score: float | None):
    """Give a synthetic run a preset, a solved check in its summary and a test evaluation."""
    config = run.path / "config.yaml"
    config.write_text(config.read_text() + f"preset_name: {preset}\nstop_when_solved: true\n")
    solved = None
    if solved_generation is not None:
        solved = {"generation": solved_generation, "which": "mean", "episodes": 100,
                  "raw_return_mean": 310.0}  # fmt: skip
    summary = {"status": "finished", "generations_done": len(run.rows), "solved": solved}
    (run.path / "summary.json").write_text(json.dumps(summary))
    if test_score is not None:
        (run.path / "evaluation").mkdir()
        evaluation = {
            "genome": "best_eval",
            "genome_source": {"source": "mean", "generation": solved_generation},
            "seed_set": "test",
            "episodes": 100,
            "raw_return_mean": test_score,
            "raw_return_std": 5.0,
            "fall_fraction": 0.04,
        }
        (run.path / "evaluation" / "evaluation.json").write_text(json.dumps(evaluation))


def _steps_at(run, generation: int) -> float:
    return float(run.rows[generation - 1]["train/env_steps"])


@pytest.fixture
def two_presets(tmp_path):
    runs = {}
    for preset, solved_at in (("fast", (10, 15, None)), ("slow", (25, 30, 20))):
        for seed, generation in enumerate(solved_at):
            run = write_run(tmp_path / f"{preset}_{seed}", "free", seed, solved_at=generation)
            score = None if generation is None else 300.0 + seed
            _finish(run, preset, generation, score)
            runs[preset, seed] = run
    return tmp_path, runs


def test_one_row_per_preset_with_medians_ranges_and_test_scores(two_presets):
    root, runs = two_presets
    loaded, skipped = load_runs([root])
    assert not skipped
    rows = {row["configuration"]: row for row in learning_speed(loaded)}
    assert set(rows) == {"preset=fast", "preset=slow"}
    fast, slow = rows["preset=fast"], rows["preset=slow"]
    assert fast["seeds"] == [0, 1, 2]
    solved = fast["reached"]["solved"]
    assert (solved["k"], solved["n"]) == (2, 3)
    steps = [_steps_at(runs["fast", s], g) for s, g in ((0, 10), (1, 15))]
    assert solved["env_steps_median"] == pytest.approx(np.median(steps))
    assert (solved["env_steps_min"], solved["env_steps_max"]) == (min(steps), max(steps))
    # the test score: mean and sample std over the seeds that have one
    assert fast["test_mean"] == pytest.approx(300.5)
    assert fast["test_std"] == pytest.approx(np.std([300.0, 301.0], ddof=1))
    assert slow["reached"]["solved"]["k"] == 3
    # eval > 0 is reached before the solve in every run
    assert slow["reached"]["eval>0"]["env_steps_max"] < slow["reached"]["solved"]["env_steps_min"]


def test_the_markdown_names_the_genome_and_the_test_episodes(two_presets, tmp_path):
    root, _ = two_presets
    loaded, _ = load_runs([root])
    md, js = write_learning_speed(loaded, tmp_path / "out")
    text = md.read_text()
    assert "| preset=fast | 0, 1, 2 |" in text
    assert "not reached" not in text.split("preset=slow")[1].split("\n")[0]
    assert "genome best_eval (mean)" in text and "100 test episodes" in text
    assert "(2/3)" in text or "2/3" in text
    # beside the test score, each seed's falls and the check that stopped it as solved
    fast = text.split("| preset=fast |")[1].split("\n")[0]
    assert "0: 300.0 (4% falls), 1: 301.0 (4% falls), 2: -" in fast
    assert "| 0: 310.0, 1: 310.0, 2: - |" in fast
    data = json.loads(js.read_text())  # strict JSON: NaN written as null
    assert data[0]["reached"]["solved"]["env_steps"][2] is None
