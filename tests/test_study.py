"""The study runner: its grid, its run directories, and a whole tiny study run twice."""

from __future__ import annotations

import json

import pytest

from morph_rl.evaluate import evaluate_run
from morph_rl.study import (
    PeriodicPublisher,
    StudyRun,
    main,
    needs_evaluation,
    plan_runs,
    progress_table,
    run_name,
    split_sweep,
    study_grid,
)


def test_the_grid_is_the_experiment_s_sweep_with_command_line_axes():
    points, plain = study_grid("study_b", [])
    # four augmentations of the free legs and the original body (augmentation=free only: the
    # other augmentations of a body that never changes would only scale its rewards)
    assert len(points) == 15 and plain == []
    # seed by seed: every group's first run before any group's second
    assert points[0] == {"morphology": "legs", "augmentation": "free", "seed": "30"}
    assert points[1] == {"morphology": "legs", "augmentation": "symmetric", "seed": "30"}
    assert points[4] == {"morphology": "fixed", "augmentation": "free", "seed": "30"}
    assert [p["seed"] for p in points] == ["30"] * 5 + ["31"] * 5 + ["32"] * 5
    assert sorted({(p["morphology"], p["augmentation"]) for p in points}) == [
        ("fixed", "free"),
        ("legs", "free"),
        ("legs", "small"),
        ("legs", "symmetric"),
        ("legs", "tall"),
    ]
    points, plain = study_grid(
        "study_b", ["morphology=legs", "seed=0", "augmentation=free,small", "debug=tiny"]
    )
    legs = {"morphology": "legs"}
    assert points == [
        {**legs, "augmentation": "free", "seed": "0"},
        {**legs, "augmentation": "small", "seed": "0"},
    ]
    assert plain == ["debug=tiny"]
    # the original body: one value replaces an axis of the experiment
    points, _ = study_grid("study_b", ["morphology=fixed", "augmentation=free"])
    assert [run_name(p) for p in points] == [
        f"morphology-fixed_augmentation-free_seed-{seed}" for seed in (30, 31, 32)
    ]
    points, _ = study_grid("study_a", ["es.population_size=8,16"])
    assert [p["morphology"] for p in points] == ["legs", "legs", "fixed", "fixed"]
    assert [p["es.population_size"] for p in points] == ["8", "16", "8", "16"]


def test_sweep_values_split_outside_brackets_only():
    assert split_sweep("free,small") == ["free", "small"]
    assert split_sweep("[1,2],[3,4]") == ["[1,2]", "[3,4]"]
    assert split_sweep("0") == ["0"]


def test_run_directories_are_named_by_their_grid_point(tmp_path):
    assert run_name({"augmentation": "free", "seed": "0"}) == "augmentation-free_seed-0"
    assert run_name({"es.population_size": "8"}) == "population_size-8"
    assert run_name({"x": "[1,2]"}) == "x--1-2-"
    with pytest.raises(ValueError, match="share a directory name"):
        plan_runs(tmp_path, [{"a.x": "1"}, {"b.x": "1"}])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["nosuch"], "experiment='nosuch' does not compose"),
        (["smoke"], "has no hydra.sweeper.params"),
        (
            ["study_b", "augmentation=free,wide"],
            "augmentation=wide is not an option of augmentation",
        ),
        (["study_b", "max_env_steps=0"], "max_env_steps=0 must be > 0"),
        (["study_b", "--publish-every", "-1"], "--publish-every=-1.0 must be a number of minutes"),
        (["study_b", "--publish-every", "nan"], "--publish-every=nan must be a number of minutes"),
    ],
)
def test_bad_studies_fail_before_any_run(args, match, tmp_path, capsys):
    assert main([*args, "--out", str(tmp_path / "out")]) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_tiny_study_trains_evaluates_reports_and_continues_without_redoing(tmp_path):
    out = tmp_path / "study"
    args = ["study_b", "seed=0", "augmentation=free,small", "debug=tiny", "logger=csv"]
    args += [
        "morphology=legs",
        "max_env_steps=null",
        "--out",
        str(out),
        "--episodes",
        "3",
        "--jobs",
        "2",
    ]
    assert main(args) == 0
    names = [
        "morphology-legs_augmentation-free_seed-0",
        "morphology-legs_augmentation-small_seed-0",
    ]
    for name in names:
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["status"] == "finished" and summary["generations_done"] == 3
        evaluation = json.loads((out / name / "evaluation" / "evaluation.json").read_text())
        assert evaluation["episodes"] == 3 and evaluation["augmentation"] == name.split("-")[2][:-5]
    report = json.loads((out / "report" / "summary.json").read_text())
    assert set(report["groups"]) == {"free", "small"}
    assert report["groups"]["small"]["long_eval"]["n_runs"] == 1
    before = {
        name: (
            (out / name / "metrics.jsonl").read_text(),
            (out / name / "evaluation" / "evaluation.json").stat().st_mtime_ns,
        )
        for name in names
    }
    # the same command again: every run has spent its budget, nothing is redone
    assert main([*args, "--publish", str(tmp_path / "published")]) == 0
    for name in names:
        assert (out / name / "metrics.jsonl").read_text() == before[name][0]
        assert (out / name / "evaluation" / "evaluation.json").stat().st_mtime_ns == before[name][1]
    published = tmp_path / "published"
    for name in names:
        assert sorted(
            str(p.relative_to(published / name)) for p in (published / name).rglob("*")
        ) == [
            "body_best_eval.png",
            "checkpoints",
            "checkpoints/last.pt",
            "config.yaml",
            "evaluation.json",
            "metrics.csv",
            "summary.json",
        ]
    evaluation = json.loads((published / names[0] / "evaluation.json").read_text())
    assert evaluation["run_dir"] == "."  # beside the metrics: the run is its own folder
    assert evaluation["body_picture"] == "body_best_eval.png"
    report = json.loads((published / "report" / "summary.json").read_text())
    assert sorted(r["path"] for r in report["runs"]) == [f"../{name}" for name in names]
    assert (published / "report" / "summary.md").is_file()
    readme = (published / "README.md").read_text()
    assert "python -m morph_rl.study study_b seed=0 augmentation=free,small" in readme
    # one video per group, in videos/; none in the run folders, and no previous checkpoint
    assert sorted(str(v.relative_to(published)) for v in published.rglob("*.mp4")) == [
        "videos/morphology-legs_augmentation-free.mp4",
        "videos/morphology-legs_augmentation-small.mp4",
    ]
    assert not list(published.rglob("previous.pt"))
    # a published run is re-scored from its own files
    again = evaluate_run(published / names[0], "best_eval", 3, backend="serial", video=False)
    assert again["raw_returns"] == evaluation_of(out / names[0])["raw_returns"]


def evaluation_of(run_dir):
    return json.loads((run_dir / "evaluation" / "evaluation.json").read_text())


def rows_without_times(run_dir):
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in row.items() if not k.startswith("time/")} for row in rows]


def test_a_published_study_continues_on_another_machine_as_if_never_stopped(tmp_path):
    base = ["study_b", "seed=0", "augmentation=free", "debug=tiny", "logger=csv"]
    base += [
        "morphology=legs",
        "max_env_steps=null",
        "--episodes",
        "2",
        "--jobs",
        "1",
        "--no-report",
    ]
    published = tmp_path / "results"
    assert (
        main([*base, "generations=2", "--out", str(tmp_path / "here"), "--publish", str(published)])
        == 0
    )
    # another machine: an empty outputs folder, the same command with a larger budget
    elsewhere = tmp_path / "elsewhere"
    assert main([*base, "generations=4", "--out", str(elsewhere), "--publish", str(published)]) == 0
    straight = tmp_path / "straight"
    assert main([*base, "generations=4", "--out", str(straight)]) == 0
    name = "morphology-legs_augmentation-free_seed-0"
    assert rows_without_times(elsewhere / name) == rows_without_times(straight / name)
    assert json.loads((published / name / "summary.json").read_text())["generations_done"] == 4


def test_a_stopped_study_publishes_its_runs_in_flight(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out, published = tmp_path / "study", tmp_path / "results"
    command = [sys.executable, "-m", "morph_rl.study", "study_b", "seed=0", "augmentation=free"]
    command += ["debug=tiny", "logger=csv", "max_env_steps=null", "generations=100000"]
    command += ["morphology=legs"]
    command += ["--out", str(out), "--publish", str(published), "--jobs", "1"]
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", WANDB_MODE="offline")
    study = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    checkpoint = out / "morphology-legs_augmentation-free_seed-0" / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 240
    while not checkpoint.exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    study.send_signal(signal.SIGTERM)
    output = study.communicate(timeout=240)[0].decode()
    assert study.returncode == 143, output[-2000:]
    run = published / "morphology-legs_augmentation-free_seed-0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["generations_done"] >= 1
    assert (run / "checkpoints" / "last.pt").is_file() and (run / "metrics.csv").is_file()


def test_a_run_is_evaluated_again_only_when_its_evaluation_is_not_on_the_seed_set_asked(tmp_path):
    run = StudyRun((("seed", "0"),), tmp_path / "seed-0")
    (run.run_dir / "checkpoints").mkdir(parents=True)
    (run.run_dir / "checkpoints" / "last.pt").write_bytes(b"x")
    (run.run_dir / "summary.json").write_text(json.dumps({"status": "running"}))
    assert not needs_evaluation(run)  # not finished
    (run.run_dir / "summary.json").write_text(json.dumps({"status": "finished"}))
    assert needs_evaluation(run) and needs_evaluation(run, "selection")  # none yet
    (run.run_dir / "evaluation").mkdir()
    (run.run_dir / "evaluation" / "evaluation.json").write_text(
        json.dumps({"seed_set": "selection"})
    )
    assert not needs_evaluation(run, "selection")
    assert needs_evaluation(run)  # a screening score is not a test score


def test_the_progress_table_says_where_each_run_stands(tmp_path):
    solved, fresh = StudyRun((("seed", "0"),), tmp_path / "a"), StudyRun((), tmp_path / "b")
    solved.run_dir.mkdir()
    status = {"status": "finished", "stop_reason": "solved"}
    (solved.run_dir / "summary.json").write_text(json.dumps(status))
    rows = [
        {"generation": 10, "train/env_steps": 1_000_000, "eval/mean/raw_return_mean": 120.0},
        {"generation": 11, "train/env_steps": 1_100_000},
        {"generation": 20, "train/env_steps": 2_500_000, "eval/mean/raw_return_mean": 310.04},
    ]
    (solved.run_dir / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    table = progress_table([solved, fresh]).splitlines()
    assert table[2] == "| a | finished | 20 | 2.50M | 310.0 (20) | 310.0 | 2.50M |"
    assert table[3].startswith(f"| {fresh.name} | not started |")


def test_runs_in_flight_are_published_when_one_ends_and_every_interval(tmp_path):
    run = StudyRun((("seed", "0"),), tmp_path / "study" / "seed-0")
    run.run_dir.mkdir(parents=True)
    (run.run_dir / "summary.json").write_text(json.dumps({"status": "running"}))
    dest = tmp_path / "results"
    quiet = PeriodicPublisher([run], tmp_path / "study", dest, "python -m morph_rl.study x", 0)
    quiet(False)
    assert not dest.exists()  # 0 minutes: no periodic publication
    quiet(True)
    assert (dest / "seed-0" / "summary.json").is_file() and (dest / "README.md").is_file()
    dest2 = tmp_path / "results2"
    often = PeriodicPublisher([run], tmp_path / "study", dest2, "python -m morph_rl.study x", 1e-9)
    often(False)
    assert (dest2 / "seed-0" / "summary.json").is_file()
    hourly = PeriodicPublisher([run], tmp_path / "study", tmp_path / "r3", "x", 60)
    hourly(False)
    assert not (tmp_path / "r3").exists()


def test_each_group_s_best_test_score_gives_the_published_video(tmp_path):
    from morph_rl.study import best_videos, publish

    runs = []
    scores = {("free", "0"): 300.0, ("free", "1"): 310.0, ("small", "0"): 290.0}
    for (augmentation, seed), score in scores.items():
        run = StudyRun(
            (("augmentation", augmentation), ("seed", seed)),
            tmp_path / "study" / f"augmentation-{augmentation}_seed-{seed}",
        )
        (run.run_dir / "evaluation").mkdir(parents=True)
        evaluation = {"raw_return_mean": score, "seed_set": "test"}
        (run.run_dir / "evaluation" / "evaluation.json").write_text(json.dumps(evaluation))
        (run.run_dir / "evaluation" / "episode_best_eval.mp4").write_bytes(f"{score}".encode())
        runs.append(run)
    videos = best_videos(runs)
    assert sorted(videos) == ["augmentation-free.mp4", "augmentation-small.mp4"]
    assert videos["augmentation-free.mp4"].parent.parent.name == "augmentation-free_seed-1"
    assert best_videos(runs, "selection") == {}  # a screening score picks no video
    dest = publish(runs, tmp_path / "study", tmp_path / "results", "python -m morph_rl.study x")
    assert (dest / "videos" / "augmentation-free.mp4").read_bytes() == b"310.0"
    assert (dest / "videos" / "augmentation-small.mp4").read_bytes() == b"290.0"


def test_a_failed_evaluation_is_named_and_the_other_runs_are_still_scored(tmp_path, monkeypatch):
    import sys

    from morph_rl import study

    runs = []
    for seed in ("0", "1"):
        run = StudyRun((("seed", seed),), tmp_path / f"seed-{seed}")
        (run.run_dir / "checkpoints").mkdir(parents=True)
        (run.run_dir / "checkpoints" / "last.pt").write_bytes(b"x")
        (run.run_dir / "summary.json").write_text(json.dumps({"status": "finished"}))
        runs.append(run)
    # the evaluate command's stand-in: records its arguments, fails on seed 0's run
    calls = tmp_path / "calls"
    script = (
        "import sys; open(sys.argv[1], 'a').write(' '.join(sys.argv[2:]) + '\\n'); "
        "sys.exit(2 if sys.argv[2].endswith('seed-0') else 0)"
    )
    monkeypatch.setattr(study, "EVALUATE", [sys.executable, "-c", script, str(calls)])
    assert study.evaluate_runs(runs, 7, "selection", 2) == [runs[0].name]
    lines = calls.read_text().splitlines()
    assert [line.split()[0] for line in lines] == [str(run.run_dir) for run in runs]
    assert all("--episodes 7 --seeds selection --num-workers 2" in line for line in lines)
