"""The report command on a clean synthetic sweep: files written, numbers equal to the metrics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from morph_rl.analysis import load_runs
from morph_rl.report import FIGURES, main
from morph_rl.robots.bipedal_walker import LEG_SIZE_NAMES, WALKER_DEFAULTS


@pytest.fixture(scope="module")
def report(clean_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main([str(clean_sweep.path), "--out", str(out), "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    return out, summary, (out / "summary.md").read_text()


def _by_path(out, summary):
    """The summary's runs by their absolute path (summary.json holds them relative to out)."""
    return {str((out / r["path"]).resolve()): r for r in summary["runs"]}


def _rows(path):
    # parsed independently of the package
    return [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]


def _last_eval(rows, key):
    return [r[key] for r in rows if key in r and math.isfinite(r[key])][-1]


def test_writes_figures_and_summaries(report):
    out, summary, markdown = report
    for name in FIGURES.values():
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, name
    assert set(summary["groups"]) == {"free", "symmetric"}
    assert summary["skipped"] == [] and summary["in_progress"] == []
    assert "## Returns" in markdown and "## Final bodies" in markdown


def test_default_out_dir_and_printed_table(clean_sweep, tmp_path, capsys):
    import shutil

    sweep = tmp_path / "sweep"
    shutil.copytree(clean_sweep.path, sweep)
    assert main([str(sweep)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote report to {sweep / 'report'}" in printed
    assert "| free |" in printed and (sweep / "report" / "summary.md").is_file()
    # the report folder, now inside the sweep, is not mistaken for a run
    runs, skipped = load_runs([sweep])
    assert len(runs) == 4 and skipped == []


@pytest.mark.parametrize("aug", ["free", "symmetric"])
def test_final_eval_mean_std_over_seeds(report, clean_sweep, aug):
    _, summary, markdown = report
    runs = [r for r in clean_sweep.runs.values() if r.augmentation == aug]
    for key, name in (
        ("eval/mean/raw_return_mean", "final_eval_raw"),
        ("eval/mean/return_mean", "final_eval_augmented"),
        ("eval/best/raw_return_mean", "final_eval_best_raw"),
    ):
        finals = [_last_eval(_rows(r.path), key) for r in runs]
        stats = summary["groups"][aug][name]
        assert stats["mean"] == pytest.approx(np.mean(finals))
        assert stats["std"] == pytest.approx(np.std(finals, ddof=1))
        assert stats["n"] == 2
    raw = [_last_eval(_rows(r.path), "eval/mean/raw_return_mean") for r in runs]
    aug_ret = [_last_eval(_rows(r.path), "eval/mean/return_mean") for r in runs]
    row = next(line for line in markdown.splitlines() if line.startswith(f"| {aug} |"))
    assert f"{np.mean(raw):.1f} ± {np.std(raw, ddof=1):.1f}" in row
    assert f"{np.mean(aug_ret):.1f} ± {np.std(aug_ret, ddof=1):.1f}" in row


def test_generations_and_steps_to_solved(report, clean_sweep):
    out, summary, markdown = report
    by_path = _by_path(out, summary)
    for run in clean_sweep.runs.values():
        solved_at = run.solved_at
        got = by_path[str(run.path.resolve())]
        if solved_at is None:
            assert got["solved_generation"] is None
            continue
        assert got["solved_generation"] == solved_at
        row = next(r for r in _rows(run.path) if r["generation"] == solved_at)
        assert got["solved_env_steps"] == row["train/env_steps"]
    free = summary["groups"]["free"]["solved"]
    assert free["n_reached"] == 2 and free["generations"]["mean"] == pytest.approx(22.5)
    assert f"22.5 ± {np.std([20, 25], ddof=1):.1f} (2/2)" in markdown
    walls = [
        next(r for r in _rows(run.path) if r["generation"] == run.solved_at)["time/wall"] / 60
        for run in clean_sweep.runs.values()
        if run.solved_at is not None
    ]
    assert free["wall_minutes"]["mean"] == pytest.approx(np.mean(walls))
    assert f"{np.mean(walls):.0f} ± {np.std(walls, ddof=1):.0f} min (2/2)" in markdown
    sym_row = next(line for line in markdown.splitlines() if line.startswith("| symmetric |"))
    assert sym_row.count("not reached") == 3


def test_final_body_sizes_and_stats(report, clean_sweep):
    _, summary, markdown = report
    runs = [r for r in clean_sweep.runs.values() if r.augmentation == "free"]
    last = [_rows(r.path)[-1] for r in runs]
    body = summary["groups"]["free"]["body"]
    for name in LEG_SIZE_NAMES:
        values = [row[f"body/mean/{name}"] for row in last]
        assert body[name]["mean"] == pytest.approx(np.mean(values))
        assert body[name]["pct_of_original"] == pytest.approx(
            100 * np.mean(values) / WALKER_DEFAULTS[name]
        )
    for key in ("leg_area_pct", "asymmetry", "shorter_leg_height"):
        assert body[key]["mean"] == pytest.approx(
            np.mean([row[f"body/mean/{key}"] for row in last])
        )
    area = np.mean([row["body/mean/leg_area_pct"] for row in last])
    area_row = next(line for line in markdown.splitlines() if line.startswith("| leg area (%"))
    assert f"{area:.1f}" in area_row


def test_evolution_speed_tenths(report, clean_sweep):
    _, summary, _ = report
    runs = [r for r in clean_sweep.runs.values() if r.augmentation == "symmetric"]
    firsts, lasts = [], []
    for run in runs:
        speed = np.array([r["body/evolution_speed"] for r in _rows(run.path)], dtype=float)
        firsts.append(np.nanmean(speed[:3]))  # 30 generations: a tenth is 3 rows
        lasts.append(np.nanmean(speed[-3:]))
    got = summary["groups"]["symmetric"]["evolution_speed"]
    assert got["first_tenth"]["mean"] == pytest.approx(np.mean(firsts))
    assert got["last_tenth"]["mean"] == pytest.approx(np.mean(lasts))
    assert got["first_tenth"]["mean"] > got["last_tenth"]["mean"]


def test_no_runs_found(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main([str(tmp_path / "empty")]) == 2  # bad input, as a missing directory
    assert "no run directories" in capsys.readouterr().err
    assert main([str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err == f"error: no such directory: {tmp_path / 'missing'}\n"


def test_all_runs_skipped_is_an_error(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metrics.jsonl").write_text("")
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "all were skipped" in err and "no config.yaml" in err and len(err.splitlines()) == 1


def test_learning_speed_compares_runs_at_shared_env_steps(report, clean_sweep):
    out, summary, markdown = report
    rows = {key: _rows(run.path) for key, run in clean_sweep.runs.items()}
    shortest = min(r[-1]["train/env_steps"] for r in rows.values())
    marks = [f * shortest for f in (0.25, 0.5, 1.0)]
    assert summary["milestones"]["env_steps"] == pytest.approx(marks)
    by_path = _by_path(out, summary)
    for key, run in clean_sweep.runs.items():
        evals = [
            (r["train/env_steps"], r["eval/mean/raw_return_mean"])
            for r in rows[key]
            if "eval/mean/raw_return_mean" in r
        ]
        expected = [[v for s, v in evals if s <= m][-1] for m in marks]
        got = by_path[str(run.path.resolve())]
        assert got["eval_raw_at"] == pytest.approx(expected)
        first_above_100 = next(s for s, v in evals if v > 100)
        assert got["env_steps_to"]["100"] == first_above_100
    # the symmetric runs never pass 300: reported as such, with the count of runs
    section = markdown.split("## Learning speed")[1].split("##")[0]
    sym_row = next(line for line in section.splitlines() if line.startswith("| symmetric |"))
    assert sym_row.endswith("| not reached (0/2) |")


def test_long_evaluations_are_reported_per_run_and_over_seeds(clean_sweep, tmp_path):
    import shutil

    sweep = tmp_path / "sweep"
    shutil.copytree(clean_sweep.path, sweep)
    scores = {"0": (310.0, 2.0, 0.01), "1": (290.0, 30.0, 0.1)}  # the two free runs
    for job, (mean, std, falls) in scores.items():
        (sweep / job / "evaluation").mkdir()
        (sweep / job / "evaluation" / "evaluation.json").write_text(
            json.dumps(
                {
                    "genome": "best_eval",
                    "episodes": 100,
                    "raw_return_mean": mean,
                    "raw_return_std": std,
                    "return_mean": mean,
                    "fall_fraction": falls,
                    "solved": mean >= 300,
                }
            )
        )
    (sweep / "2" / "evaluation").mkdir()
    (sweep / "2" / "evaluation" / "evaluation.json").write_text("{not json")
    out = tmp_path / "report"
    assert main([str(sweep), "--out", str(out), "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    free = summary["groups"]["free"]["long_eval"]
    assert free["n_runs"] == 2 and free["solved"] == 1 and free["episodes"] == [100]
    assert free["raw"]["mean"] == pytest.approx(300.0)
    assert free["raw"]["std"] == pytest.approx(np.std([310.0, 290.0], ddof=1))
    assert summary["groups"]["symmetric"]["long_eval"]["n_runs"] == 0
    markdown = (out / "summary.md").read_text()
    section = markdown.split("## Long evaluation")[1].split("##")[0]
    row = next(line for line in section.splitlines() if line.startswith("| free |"))
    assert "300.0 ± 14.1" in row and "310.0 ± 2.0; 290.0 ± 30.0" in row and "1/2" in row
    assert "| symmetric |" not in section
    notes = next(r["notes"] for r in summary["runs"] if r["path"].endswith("/2"))
    assert any("evaluation.json unreadable" in n for n in notes)


def test_a_run_ending_with_an_evaluation_only_row_keeps_its_last_body(clean_sweep, tmp_path):
    import shutil

    from morph_rl.analysis.measures import final_body

    run_dir = tmp_path / "run"
    shutil.copytree(clean_sweep.runs["free_0"].path, run_dir)
    rows = _rows(run_dir)
    # what a run stopped by its env-step budget appends: the last generation's evaluation
    final = {"generation": rows[-1]["generation"], "train/env_steps": rows[-1]["train/env_steps"]}
    final |= {"eval/mean/raw_return_mean": 123.0, "eval/mean/return_mean": 123.0}
    with open(run_dir / "metrics.jsonl", "a") as f:
        f.write(json.dumps(final) + "\n")
    (run,), _ = load_runs([run_dir])
    assert run.body_row() == len(rows) - 1 and len(run.metrics) == len(rows)
    assert not any("not increasing" in note for note in run.notes)
    body = final_body(run)
    assert body["leg1_top_w"] == pytest.approx(rows[-1]["body/mean/leg1_top_w"])
    assert body["asymmetry"] == pytest.approx(rows[-1]["body/mean/asymmetry"])
    assert run.metrics.last_finite("eval/mean/raw_return_mean")[1] == 123.0


def test_runs_stopped_as_solved_get_their_check_reported(clean_sweep, tmp_path):
    import shutil

    sweep = tmp_path / "sweep"
    shutil.copytree(clean_sweep.path, sweep)
    job = "0"  # one of the two free runs
    rows = _rows(sweep / job)
    stopped = rows[19]  # the generation whose check passed
    summary_path = sweep / job / "summary.json"
    summary = json.loads(summary_path.read_text())
    solved = {"generation": stopped["generation"], "which": "mean", "episodes": 100}
    summary["solved"] = solved | {"raw_return_mean": 312.5}
    summary_path.write_text(json.dumps(summary))

    out = tmp_path / "report"
    assert main([str(sweep), "--out", str(out), "-q"]) == 0
    report = json.loads((out / "summary.json").read_text())
    check = report["groups"]["free"]["confirmed_solved"]
    assert check["n_reached"] == 1 and check["n_runs"] == 2 and check["episodes"] == [100]
    assert check["generations"]["mean"] == stopped["generation"]
    assert check["env_steps"]["mean"] == stopped["train/env_steps"]
    assert check["wall_minutes"]["mean"] == pytest.approx(stopped["time/wall"] / 60)
    assert check["raw_return_mean"]["mean"] == 312.5
    assert report["groups"]["symmetric"]["confirmed_solved"]["n_reached"] == 0
    section = (out / "summary.md").read_text().split("## Stopped as solved")[1].split("##")[0]
    row = next(line for line in section.splitlines() if line.startswith("| free |"))
    assert "1/2" in row and "312.5 (100 episodes)" in row


def test_the_report_files_name_the_runs_relative_to_the_report(report, clean_sweep):
    out, summary, _ = report
    run_paths = {str(run.path.resolve()) for run in clean_sweep.runs.values()}
    assert set(_by_path(out, summary)) == run_paths
    for name in ("summary.json", "findings.json", "learning_speed.json"):
        text = (out / name).read_text()
        assert str(clean_sweep.path) not in text and "../" in text, name


def test_no_stopped_as_solved_section_without_such_runs(report):
    _, summary, markdown = report
    assert "## Stopped as solved" not in markdown
    assert all(g["confirmed_solved"]["n_reached"] == 0 for g in summary["groups"].values())


def test_the_learning_speed_table_takes_other_milestones(clean_sweep, tmp_path, capsys):
    out = tmp_path / "levels"
    assert main([str(clean_sweep.path), "--out", str(out), "--milestones", "50", "150", "-q"]) == 0
    header = (out / "learning_speed.md").read_text().splitlines()[2]
    assert "env steps to eval > 50 |" in header and "env steps to eval > 150 |" in header
    assert "eval > 200" not in header
    assert main([str(clean_sweep.path), "--out", str(out), "--milestones", "nan"]) == 2
    assert (
        capsys.readouterr().err
        == "error: --milestones=nan must be a finite number (a raw eval return)\n"
    )
