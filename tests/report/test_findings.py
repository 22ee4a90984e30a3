"""F3's area under the eval curve and F5, free co-design against the original body."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np

from morph_rl.analysis import load_runs
from morph_rl.analysis.findings import eval_auc, findings, findings_markdown

from .conftest import write_run


def _curve(steps, raw):
    columns = {
        "train/env_steps": np.array(steps, float),
        "eval/mean/raw_return_mean": np.array(raw),
    }
    return SimpleNamespace(metrics=SimpleNamespace(get=columns.__getitem__))


def test_the_area_under_the_eval_curve_holds_the_ends_and_is_linear_between():
    # 0 up to 1e5, 0 -> 100 up to 2e5, 100 after: (0 + 5e6 + 1e7 + 1e7) / 4e5
    run = _curve([1e5, 1.5e5, 2e5, 3e5], [0.0, math.nan, 100.0, 100.0])
    assert eval_auc(run, 4e5) == 62.5
    assert eval_auc(run, 1.5e5) == (0.0 * 1e5 + 25.0 * 0.5e5) / 1.5e5
    assert math.isnan(eval_auc(_curve([1e5], [math.nan]), 4e5))
    assert math.isnan(eval_auc(run, math.nan))


def _original_body(run_dir):
    config = run_dir / "config.yaml"
    config.write_text(config.read_text().replace("name: legs", "name: fixed"))


def _test_score(run_dir, score, seed_set="test"):
    (run_dir / "evaluation").mkdir(exist_ok=True)
    evaluation = {"raw_return_mean": score, "raw_return_std": 1.0, "episodes": 100}
    evaluation |= {"genome": "best_eval", "seed_set": seed_set}
    (run_dir / "evaluation" / "evaluation.json").write_text(json.dumps(evaluation))


def test_f5_sets_the_evolved_bodies_test_scores_against_the_original_body(tmp_path):
    for i, (score, fixed_score) in enumerate([(359.0, 347.0), (352.0, 340.0), (361.0, 338.0)]):
        free = write_run(tmp_path / f"legs{i}", "free", i).path
        fixed = write_run(tmp_path / f"fixed{i}", "free", i).path
        _original_body(fixed)
        _test_score(free, score)
        _test_score(fixed, fixed_score)
    runs, _ = load_runs([tmp_path])
    result = findings(runs)
    (evolving,) = [g for g in result["groups"].values() if "F5" in g]
    f5 = evolving["F5"]
    assert "fixed" in f5["against"] and f5["verdict"] == "reproduced"
    assert f5["group"]["values"] == [359.0, 352.0, 361.0]
    assert f5["original"]["values"] == [347.0, 340.0, 338.0]
    assert "## F5: free co-design against the original body" in findings_markdown(result)
    # a score on the selection seeds is no test score
    _test_score(tmp_path / "fixed0", 347.0, seed_set="selection")
    runs, _ = load_runs([tmp_path])
    f5 = next(g["F5"] for g in findings(runs)["groups"].values() if "F5" in g)
    assert f5["original"]["n"] == 2 and f5["verdict"] == "too few runs"
    # a run not scored yet is shown as such, not as one that never got there
    (row,) = [
        line for line in findings_markdown(findings(runs)).splitlines() if "340.0, 338.0" in line
    ]
    assert "n=2: -, 340.0, 338.0" in row and "never" not in row


def test_f3_compares_the_area_under_the_eval_curve_with_free(clean_sweep):
    runs, _ = load_runs([clean_sweep.path])
    result = findings(runs)
    symmetric = result["groups"]["symmetric"]["F3_auc"]
    assert symmetric["group"]["n"] == 2 and symmetric["free"]["n"] == 2
    assert symmetric["verdict"] == "too few runs"
    assert "The area under the eval curve" in findings_markdown(result)
