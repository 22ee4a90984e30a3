"""The MuJoCo benchmark runs end to end at a tiny size, and its paths run the same episodes."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from bench_mujoco import format_mujoco, run_mujoco_benchmark  # noqa: E402


def test_the_mujoco_benchmark_runs_and_its_paths_agree():
    result = run_mujoco_benchmark("hopper", members=6, rounds=1, slots=(2, 4))
    for kind, population in result["populations"].items():
        paths = population["paths"]
        steps = {name: row["steps"] for name, row in paths.items()}
        # the replay and the torchrl paths run the recorded episodes exactly
        assert steps["ceiling"] == steps["torchrl/2"] == steps["torchrl/4"]
        if kind == "passive":  # zero weights: the float64 loop's actions are the same zeros
            assert steps["plain"] == steps["ceiling"]
        assert population["best_slots"] in ("torchrl/2", "torchrl/4")
    assert "hopper, passive population" in format_mujoco(result)
