"""The benchmark scripts' own logic (the scripts live in ``benchmarks/``, outside the package)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from morph_rl.evaluation.backends import make_evaluator
from morph_rl.evaluation.rollout import RETURN_AS_FITNESS, RolloutSpec
from morph_rl.genome import GenomeLayout
from morph_rl.policy import MLPSpec, NumpyMLP
from morph_rl.robots.bipedal_walker import LEGS

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from bench_parallel_bound import balanced_split  # noqa: E402
from common import (  # noqa: E402
    REPO,
    machine_info,
    plain_episodes,
    portable_command,
    sample_population,
)
from evotorch_recipe import from_torch_layout, make_problem, to_torch_layout  # noqa: E402


@pytest.mark.parametrize("parts", [2, 3])
def test_balanced_split_partitions_members_into_near_equal_totals(parts):
    lengths = np.random.default_rng(0).choice([45, 90, 300, 1600], size=128)
    groups = balanced_split(lengths, parts)
    assert sorted(np.concatenate(groups).tolist()) == list(range(128))
    totals = [int(lengths[g].sum()) for g in groups]
    # longest first to the lightest group: no two groups differ by more than the longest episode
    assert max(totals) - min(totals) <= lengths.max()


def test_balanced_split_puts_the_long_episodes_evenly():
    lengths = np.array([1600] * 5 + [50] * 11)
    groups = balanced_split(lengths, 2)
    longs = sorted(int((lengths[g] == 1600).sum()) for g in groups)
    assert longs == [2, 3]
    assert abs(int(lengths[groups[0]].sum()) - int(lengths[groups[1]].sum())) <= 1600


def test_the_plain_loop_runs_the_serial_evaluator_s_episodes():
    torch.set_num_threads(1)
    layout = GenomeLayout(MLPSpec(), LEGS)
    _, genomes, seeds = sample_population(layout, 6, seed=0)
    # two episodes a member: the second one must not depend on the first
    seeds = np.concatenate([seeds, seeds + 500], axis=1)
    with make_evaluator("serial", RolloutSpec(layout, max_episode_steps=200)) as serial:
        ref = serial.evaluate(genomes, seeds, fitness_rule=RETURN_AS_FITNESS)
    assert ref.lengths.min() < 200 and ref.lengths.max() == 200  # some fall, some stand

    exact = plain_episodes(layout, genomes, seeds, 200, policy="exact")
    np.testing.assert_array_equal(exact.lengths, ref.lengths)
    # the population env reports each step's reward as float32: equal to that rounding
    np.testing.assert_allclose(exact.returns, ref.raw_returns, rtol=0, atol=1e-4)

    # the float64 numpy policy: the same episodes up to its actions' last bits
    numpy = plain_episodes(layout, genomes, seeds, 200)
    np.testing.assert_array_equal(numpy.lengths, ref.lengths)
    np.testing.assert_allclose(numpy.returns, ref.raw_returns, rtol=0, atol=0.5)

    # the stock reset keeps the world: later episodes change (what the fresh world fixes)
    reused = plain_episodes(layout, genomes, seeds, 200, policy="exact", fresh_world=False)
    assert not np.allclose(reused.returns, ref.raw_returns, rtol=0, atol=1e-4)


@pytest.mark.parametrize("kind", ["gymne", "vecgymne"])
def test_an_evotorch_center_as_a_genome_acts_as_evotorch_s_network(kind):
    pytest.importorskip("evotorch")
    spec = MLPSpec()
    center = torch.randn(spec.num_params, generator=torch.Generator().manual_seed(0)) * 0.3
    net = make_problem(kind, actors=0).make_net(center)
    genome = from_torch_layout(spec, center)
    assert torch.equal(to_torch_layout(spec, genome), center.double())
    obs = torch.randn(32, 24, generator=torch.Generator().manual_seed(1)) * 2
    with torch.no_grad():
        theirs = net(obs).double().numpy()
    ours = np.stack([NumpyMLP(spec, genome.numpy())(o) for o in obs.double().numpy()])
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-5)
    assert np.abs(theirs).max() > 0.5  # not a saturated or all-zero policy


def test_a_tiny_evotorch_learning_run_is_a_morph_rl_run_to_the_analysis(tmp_path, monkeypatch):
    pytest.importorskip("evotorch")
    import bench_learning_evotorch as bl

    from morph_rl.analysis import load_run
    from morph_rl.analysis.learning_speed import learning_speed
    from morph_rl.analysis.measures import confirmed_solved
    from morph_rl.config import load_run_config

    monkeypatch.setattr(bl, "SOLVED_RETURN", -1e9)  # the first evaluation "solves"
    settings = {
        "popsize": 4,
        "problem": "vecgymne",
        "episode_length": 20,
        "eval_every": 2,
        "test_episodes": 3,
        "max_env_steps": 10_000,
        "actors": 1,
        "eval_backend": "serial",
    }
    state = bl.LearningRun(tmp_path, settings).run()
    assert state.tested and state.stop_reason == "solved" and state.generation == 2
    solved_check = dict(state.solved)
    assert np.isfinite(solved_check.pop("raw_return_mean"))
    assert solved_check == {"generation": 2, "which": "mean", "episodes": 100}
    run = load_run(tmp_path)
    assert run.status == "finished" and run.seed == 0 and run.cfg("es.name") == "evotorch_pgpe"
    assert load_run_config(tmp_path).morphology.name == "fixed"  # a morph_rl config
    solved = confirmed_solved(run)
    assert solved["env_steps"] == state.env_steps == run.env_steps
    assert solved["wall_seconds"] == pytest.approx(state.wall_time)
    [row] = learning_speed([run])
    assert row["reached"]["solved"]["k"] == 1
    assert row["test"][0]["episodes"] == 3 and row["test"][0]["genome"] == "mean"
    # a finished run is not run again
    assert bl.LearningRun(tmp_path, settings).run().generation == 2
    # its checkpoint's center is re-scored to the same test returns
    evaluation = json.loads((tmp_path / "evaluation" / "evaluation.json").read_text())
    assert bl.rescore(tmp_path, num_workers=1)["raw_returns"] == evaluation["raw_returns"]
    with pytest.raises(ValueError, match="holds no checkpoints/evotorch.pt"):
        bl.rescore(tmp_path / "nothing")


def test_the_recorded_command_and_directory_hold_no_machine_path(monkeypatch):
    argv = [
        str(REPO / "benchmarks" / "run_all.py"),
        "--out",
        "/somewhere/else/out",
        "--rounds",
        "3",
    ]
    assert portable_command(argv) == "python benchmarks/run_all.py --out .../out --rounds 3"
    assert portable_command(["b.py", f"--json={REPO / 'results' / 'x.json'}"]) == (
        "python b.py --json=results/x.json"
    )
    monkeypatch.chdir(REPO)
    monkeypatch.setattr(sys, "argv", [str(REPO / "benchmarks" / "run_all.py"), "--quick"])
    machine = machine_info()
    assert machine["command"] == "python benchmarks/run_all.py --quick"
    assert machine["cwd"] == "." and machine["python"].count(".") == 2
