"""The MuJoCo robots end to end, in subprocesses: ``train.py robot=hopper`` and
``robot=walker2d`` with ``debug=tiny`` on the local back-end, then the evaluate command and the
report over the Hopper run; and the README's worked example of a robot of one's own."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from morph_rl.composition import build_run
from morph_rl.evaluation.rollout import evaluate_genomes

from ..helpers import ROOT, compose_config, read_rows, run_train

SIZES = {"hopper": "thigh_length", "walker2d": "left_thigh_length"}
#: A MuJoCo run at debug=tiny (worker start-up, model compiles, a rendered video) took 5m47s
#: wall on a 2-core machine whose cores two training runs held (the test niced).
TIMEOUT = 600


@pytest.fixture(scope="module")
def hopper_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("hopper") / "run"
    run_train(
        "debug=tiny", "logger=csv", "robot=hopper", f"hydra.run.dir={run_dir}", timeout=TIMEOUT
    )
    return run_dir


def _check_run(run_dir, size):
    rows = read_rows(run_dir)
    assert [r["generation"] for r in rows] == [1, 2, 3]
    last = rows[-1]
    for key in (
        "train/raw_return_mean",
        f"body/mean/{size}",
        "body/mean/limb_volume_pct",
        "body/mean/factor",
        "body/evolution_speed",
        "eval/mean/raw_return_mean",
        "train/fall_fraction",
    ):
        assert math.isfinite(last[key]), key
    assert "body/mean/leg_area" not in last  # the walker's statistics are the walker's
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "finished"
    assert (run_dir / "media" / "body_final.png").stat().st_size > 1000
    return rows


def test_hopper_trains_end_to_end(hopper_run):
    rows = _check_run(hopper_run, SIZES["hopper"])
    assert 0 < rows[-1]["train/episode_length_mean"] <= 60  # debug=tiny's limit
    # rendered headless through EGL where it works (here); elsewhere the video is skipped
    video = hopper_run / "media" / "episode_final.mp4"
    log = (hopper_run / "train.log").read_text() if (hopper_run / "train.log").exists() else ""
    assert (video.exists() and video.stat().st_size > 1000) or "skipping the video" in log


def test_walker2d_trains_end_to_end(tmp_path):
    run_dir = tmp_path / "run"
    run_train(
        "debug=tiny", "logger=csv", "robot=walker2d", "augmentation=symmetric",
        "media.video=false", f"hydra.run.dir={run_dir}", timeout=TIMEOUT,
    )  # fmt: skip
    rows = _check_run(run_dir, SIZES["walker2d"])
    assert math.isfinite(rows[-1]["body/mean/asymmetry"])


def test_hopper_run_is_evaluated_and_reported(hopper_run, tmp_path):
    env = dict(os.environ, SDL_VIDEODRIVER="dummy")
    proc = subprocess.run(
        [sys.executable, "-m", "morph_rl.evaluate", str(hopper_run), "--episodes", "3",
         "--num-workers", "1", "--no-video"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT, check=True,
    )  # fmt: skip
    assert "solved (raw mean >= 3800): no" in proc.stdout
    result = json.loads((hopper_run / "evaluation" / "evaluation.json").read_text())
    assert result["episodes"] == 3 and result["solved_return"] == 3800.0
    assert set(result["body"]) == {
        "thigh_length", "thigh_radius", "leg_length", "leg_radius", "foot_length", "foot_radius"
    }  # fmt: skip
    out = tmp_path / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "morph_rl.report", str(hopper_run), "--out", str(out)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT, check=True,
    )  # fmt: skip
    for name in ("fig4_bodies.png", "fig5_training_curves.png", "fig6_evolution_speed.png"):
        assert (out / name).stat().st_size > 1000
    summary = (out / "summary.md").read_text()
    assert "limb volume (% of stock)" in summary and "thigh_length (m)" in summary
    assert "generations to 3800" in summary
    assert "leg area" not in summary
    learning = (out / "learning_speed.md").read_text()
    assert "env steps to eval > 1000" in learning and "env steps to eval > 3000" in learning


# -- a robot of your own (README, "Robots") -------------------------------------------------------
EXAMPLE = ROOT / "examples" / "walker2d_mirrored.py"


def test_the_readme_shows_the_example_robot_module_as_it_is():
    readme = (ROOT / "README.md").read_text()
    code = EXAMPLE.read_text()
    assert f"```python\n# examples/walker2d_mirrored.py\n{code}```" in readme


def test_the_example_robot_trains_through_the_registry(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE.parent))
    cfg = compose_config(
        "robot=walker2d", "robot.name=walker2d_mirrored", "robot.module=walker2d_mirrored",
        "augmentation=small", "evaluator.num_slots=4", "env.max_episode_steps=40",
    )  # fmt: skip
    parts = build_run(cfg)
    assert parts.layout.morphology.robot == "walker2d_mirrored" and parts.layout.body_size == 6
    genomes = np.random.default_rng(0).normal(0, 0.1, (4, parts.layout.num_params))
    results = evaluate_genomes(parts.rollout, genomes, np.arange(4)[:, None])
    assert np.isfinite(results.returns).all() and results.lengths.max() <= 40
    # both legs of the model follow the one set of sizes
    env = parts.rollout.make_env(1)
    genes = np.zeros(6)
    genes[0] = 1.0  # a longer thigh
    env.reset(
        TensorDict(
            {"body_genes": torch.tensor(genes[None], dtype=torch.float32),
             "episode_seed": torch.zeros(1, dtype=torch.int64),
             "member": torch.zeros(1, dtype=torch.int64)},
            batch_size=[1],
        ),
        set_state=True,
    )  # fmt: skip
    model = env.base_env.envs[0].model
    right, left = (model.geom_size[model.geom(g).id][1] for g in ("thigh_geom", "thigh_left_geom"))
    assert right == left > 0.225
