"""Damaged, partial and unequal runs: skipped with a reason, or tolerated and flagged."""

from __future__ import annotations

import contextlib
import json

import pytest

from morph_rl.analysis import find_run_dirs, load_runs, read_metrics
from morph_rl.analysis.runs import Metrics, RunLoadError
from morph_rl.report import FIGURES, write_report


@pytest.fixture(scope="module")
def messy_report(messy_sweep, tmp_path_factory):
    return write_report([messy_sweep.path], tmp_path_factory.mktemp("messy_report"))


def test_skipped_runs_have_reasons(messy_report, messy_sweep):
    skipped = {s.path.name: s.reason for s in messy_report.skipped}
    assert skipped["5"].startswith("corrupt metrics.jsonl at line 11")
    assert skipped["6"] == "metrics.jsonl is empty"
    assert skipped["7"] == "no config.yaml"
    assert skipped["8"] == "no metrics.jsonl"  # Hydra started it, nothing else was written
    assert len(skipped) == 4
    md = messy_report.markdown
    for name, reason in skipped.items():
        assert f"- `{name}`: {reason}" in md


def test_rest_is_drawn(messy_report):
    assert {r.path.name for r in messy_report.runs} == {"0", "1", "2", "3", "4"}
    for name in FIGURES.values():
        assert (messy_report.out_dir / name).stat().st_size > 10_000
    assert set(messy_report.summary["groups"]) == {"free", "symmetric", "small", "tall"}


def test_truncated_last_line_is_dropped_and_noted(messy_report, messy_sweep):
    run = next(r for r in messy_report.runs if r.path.name == "2")
    assert len(run.metrics) == 29 and run.generations_done == 29
    assert any("truncated last line" in note for note in run.notes)
    row = next(r for r in messy_report.summary["runs"] if r["path"] == str(run.path))
    assert row["final_eval_generation"] == 25  # the last eval row that survived


def test_in_progress_flags(messy_report):
    flagged = {r["path"].rsplit("/", 1)[-1]: r for r in messy_report.summary["in_progress"]}
    assert set(flagged) == {"2", "3", "4"}
    assert flagged["3"]["status"] == "running"
    assert flagged["4"]["status"] == "no summary"
    assert flagged["4"]["generations_done"] == 12 and flagged["4"]["generations_planned"] == 30
    assert "- `4`: no summary, generation 12/30" in messy_report.markdown
    finished = next(r for r in messy_report.runs if r.path.name == "0")
    assert not finished.in_progress and finished.status == "finished"


def test_unequal_lengths_use_each_runs_last_row(messy_report, messy_sweep):
    summary = messy_report.summary
    assert any("unequal lengths (12–30 generations)" in note for note in summary["notes"])
    small = summary["groups"]["small"]
    assert small["generations_done"] == {"min": 12, "max": 29}
    expected = []
    for name in ("2", "4"):
        lines = (messy_sweep.path / name / "metrics.jsonl").read_text().splitlines()
        rows = []
        for line in lines:
            with contextlib.suppress(json.JSONDecodeError):
                rows.append(json.loads(line))
        expected.append(rows[-1]["body/mean/leg1_top_h"])
    assert small["body"]["leg1_top_h"]["values"] == pytest.approx(expected)
    # the curves of the short run end where it ends
    tall = next(r for r in messy_report.runs if r.path.name == "3")
    x, _ = tall.metrics.series("generation", "eval/mean/raw_return_mean")
    assert x.tolist() == [5, 10, 15]


def test_discovery_skips_hidden_dirs_and_dedups(messy_sweep):
    dirs = find_run_dirs([messy_sweep.path, messy_sweep.path / "0"])
    assert [d.name for d in dirs] == [str(i) for i in range(9)]
    assert not any(".hydra" in d.parts for d in dirs)


def test_mixed_run_and_sweep_dirs(clean_sweep, messy_sweep):
    runs, skipped = load_runs([messy_sweep.path / "0", clean_sweep.path])
    assert len(runs) == 5 and skipped == []


def test_read_metrics_cases(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text('{"generation": 1, "x": NaN}\n\n{"generation": 2, "x": 1.5}\n{"gener')
    rows, notes = read_metrics(path)
    assert [r["generation"] for r in rows] == [1, 2] and len(notes) == 1
    metrics = Metrics(rows)
    assert metrics.get("x")[0] != metrics.get("x")[0]  # NaN survives
    assert metrics.last_finite("x") == (1, 1.5)
    assert metrics.get("absent").shape == (2,)

    path.write_text('{"generation": 1}\n[1, 2]\n{"generation": 3}\n')
    with pytest.raises(RunLoadError, match="line 2"):
        read_metrics(path)
    path.write_text('{"generation": 1}\n{"x": 1}\n')
    with pytest.raises(RunLoadError, match="no 'generation'"):
        read_metrics(path)
    path.write_text('{"gen')
    with pytest.raises(RunLoadError, match="no complete row"):
        read_metrics(path)


def test_resumed_run_keeps_last_occurrence(tmp_path):
    path = tmp_path / "metrics.jsonl"
    # generations 2 and 3 logged again after a resume from generation 1's checkpoint
    lines = [{"generation": g, "v": g} for g in (1, 2, 3)]
    lines += [{"generation": g, "v": 10 * g} for g in (2, 3, 4)]
    path.write_text("".join(json.dumps(r) + "\n" for r in lines))
    rows, notes = read_metrics(path)
    assert [r["v"] for r in rows] == [1, 20, 30, 40]
    assert "resumed" in notes[0]


def test_a_final_evaluation_row_is_merged_into_its_generation(tmp_path):
    path = tmp_path / "metrics.jsonl"
    lines = [{"generation": g, "v": g} for g in (1, 2, 3)] + [{"generation": 3, "eval": 7.0}]
    path.write_text("".join(json.dumps(r) + "\n" for r in lines))
    rows, notes = read_metrics(path)
    assert rows[-1] == {"generation": 3, "v": 3, "eval": 7.0} and len(rows) == 3
    assert notes == []


def test_config_fallback_and_corrupt_summary(tmp_path):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text("seed: 4\naugmentation:\n  name: tall\n")
    (run / "metrics.jsonl").write_text('{"generation": 1}\n')
    (run / "summary.json").write_text("{not json")
    runs, skipped = load_runs([tmp_path])
    assert skipped == [] and runs[0].augmentation == "tall" and runs[0].seed == 4
    assert runs[0].in_progress
    assert any(".hydra" in n for n in runs[0].notes)
    assert any("summary.json unreadable" in n for n in runs[0].notes)
