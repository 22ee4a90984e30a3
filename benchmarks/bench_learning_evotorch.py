"""EvoTorch's PGPE trained to a confirmed solve of stock BipedalWalker-v3, scored as morph_rl
scores its runs: the other side of the learning-speed comparison.

    python benchmarks/bench_learning_evotorch.py --out outputs/evotorch_pgpe/seed0 [--seed 0]
        [--popsize 128] [--actors N] [--problem gymne|vecgymne] [--max-env-steps 30000000]
        [--eval-every 10] [--episode-length N] [--eval-backend local|serial]
    python benchmarks/bench_learning_evotorch.py --out <run> --rescore   # its test score again

Trains EvoTorch 0.6.1's PGPE with the recipe the throughput benchmark builds
(:mod:`evotorch_recipe`: center learning rate 0.01, stdev learning rate 0.1, initial stdev 0.1,
Adam, symmetric sampling and centered ranking as EvoTorch's defaults, the 24-40-40-4 tanh
network, 1 episode per member, the plain env reward, the center starting at zero weights as
morph_rl's mean does) on ``GymNE`` or ``VecGymNE`` with ``--actors`` Ray actors (default: the
cores this process may use; Ray is started with ``num_cpus`` = that), generation after
generation, until a confirmed solve or ``--max-env-steps`` (EvoTorch's interaction count).

Scoring is morph_rl's own, on EvoTorch's center converted to morph_rl's genome
(:func:`evotorch_recipe.from_torch_layout`, the stock body: ``morphology=fixed``):

* every ``--eval-every`` generations (and at the last one): the center over the eval seeds
  (:func:`morph_rl.seeds.eval_seeds` (16, 20190101), as morph_rl's ``eval`` defaults), by
  morph_rl's evaluator (``--eval-backend``, default ``local`` with ``--actors`` workers), plain
  reward; ``eval/mean/*`` as morph_rl's trainer logs them;
* when that raw return mean is >= 300: the solved check, 100 episodes on
  :func:`morph_rl.seeds.check_seeds`; the run stops as solved only if that is >= 300 too;
* at the end: the final center (the one that passed the check, if any) over 100 test episodes
  (``seed_set("test", 100)``), written as ``python -m morph_rl.evaluate`` writes it.

The run directory is in morph_rl's run format, so ``python -m morph_rl.report <dir>`` and its
learning-speed table read it: ``config.yaml`` (a morph_rl config: ``preset_name`` and
``es.name`` ``evotorch_pgpe``, ``morphology.name`` ``fixed``, EvoTorch's settings under
``es.options``), ``metrics.jsonl`` (a row per generation: ``train/env_steps``,
``train/raw_return_*`` of the population, ``time/wall``, and on eval rows ``eval/mean/*`` and
``eval/solved_check/*``), ``summary.json`` (``status``, ``solved``, ...) and
``evaluation/evaluation.json``. ``time/wall`` is the run's own time summed over resumes: the
generations and the evaluations and checks during training (not the start-up, not the final
test), as morph_rl's trainer counts it.

Which center is scored: EvoTorch's PGPE updates its center and stdev at the start of a step,
from the population the previous step evaluated, then samples and evaluates a new population
around the updated center. So the center scored after generation ``g`` has learned from
``g - 1`` populations, and the env steps logged with it include generation ``g``'s population
(sampled around it, not yet learned from).

Resuming: every generation ends with an atomic checkpoint (``checkpoints/evotorch.pt``:
EvoTorch's center and stdev, the Adam state of the center (``searcher.optimizer``, a torch
optimizer), the last population with its fitnesses (set back into PGPE's private
``_population``, see :func:`restore_population`), this process's random states, the counters
and the eval history). Running the same command again on the same ``--out`` continues from it
(the recipe comes from the checkpoint, and giving another one is an error; ``--max-env-steps``,
``--actors`` and ``--eval-backend``, where given, replace the run's own, and a run stopped by
its step budget goes on under a larger one). The resume is exact for the search state: the
next step makes the update the uninterrupted run would have made and samples the same
population. It is not exact for the episodes: EvoTorch's envs are made again (in new actors), and their start states come from
new random streams. The metric rows of generations after the checkpoint are dropped and run
again.

Seeding: ``--seed`` seeds Python's, numpy's and torch's generators before anything is built;
EvoTorch samples its populations from torch's and seeds its actors from it. Its episodes are
not all seeded: ``GymNE`` resets its env without a seed, so gymnasium seeds it from the OS
(the episodes differ from run to run whatever ``--seed``); ``VecGymNE`` seeds its envs from
Python's generator (in each actor, from the actor's seed). With several actors, which actor
takes which sub-batch also varies. So a rerun with the same seed is not the same run.
"""

from __future__ import annotations

import argparse
import logging
import os
import random
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from evotorch_recipe import (
    CENTER_LEARNING_RATE,
    OPTIMIZER,
    PROBLEMS,
    STDEV_LEARNING_RATE,
    from_torch_layout,
    kill_actors,
    make_problem,
    make_searcher,
    start_ray,
)

from morph_rl.augmentations import Augmentation
from morph_rl.evaluate import episode_scores
from morph_rl.evaluation.backends import make_evaluator
from morph_rl.evaluation.base import Evaluator, evaluate_one_genome
from morph_rl.evaluation.rollout import RETURN_AS_FITNESS, RolloutSpec
from morph_rl.genome import GenomeLayout
from morph_rl.policy import MLPSpec
from morph_rl.robots.bipedal_walker import ACTION_DIM, BIPEDAL_WALKER, FIXED, SOLVED_RETURN
from morph_rl.run_files import METRICS_JSONL, truncate_jsonl, write_json
from morph_rl.seeds import eval_seeds, seed_set
from morph_rl.training import metrics as M
from morph_rl.training.loggers import JsonlLogger
from morph_rl.training.solved_check import check_solved

log = logging.getLogger("bench_learning_evotorch")

CHECKPOINT = Path("checkpoints") / "evotorch.pt"
EVAL_EPISODES = 16
EVAL_SEED = 20_190_101
CHECK_EPISODES = 100
SIGMA = 0.1
#: a new run's settings where the command line gives none (``actors``: the usable cores)
DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "popsize": 128,
    "problem": "gymne",
    "episode_length": None,
    "eval_every": 10,
    "test_episodes": 100,
    "max_env_steps": 30_000_000,
    "actors": None,
    "eval_backend": "local",
}
#: settings a resumed run takes from its checkpoint (the command line must not change them)
RECIPE = ("seed", "popsize", "problem", "episode_length", "eval_every", "test_episodes")
#: settings a resumed run takes from the command line where it gives them (else its own)
RESUMABLE = ("max_env_steps", "actors", "eval_backend")


@dataclass
class State:
    """What the checkpoint holds besides the searcher and the random states."""

    settings: dict[str, Any]
    generation: int = 0
    env_steps: int = 0
    episodes: int = 0
    wall_time: float = 0.0
    history: list[float] = field(default_factory=list)  # eval raw return of the center
    best_eval: dict[str, Any] | None = None  # raw_return_mean, generation
    solved: dict[str, Any] | None = None  # generation, which, episodes, raw_return_mean
    stop_reason: str | None = None
    tested: bool = False

    def offer_best_eval(
        self, genome: torch.Tensor, score: float, which: str, *, force: bool = False
    ) -> None:
        """:meth:`morph_rl.training.state.TrainState.offer_best_eval`, keeping the score and
        its generation (the checkpoint holds the center itself)."""
        best = self.best_eval
        if force or best is None or score > best["raw_return_mean"]:
            self.best_eval = {"raw_return_mean": score, "generation": self.generation}


def layout() -> GenomeLayout:
    """morph_rl's genome of the stock walker: the policy's weights alone."""
    return GenomeLayout(MLPSpec(), FIXED, evolve="policy")


def rollout_config(episode_length: int | None) -> RolloutSpec:
    """How morph_rl scores the center: the stock body, the plain reward, training's time limit
    (as morph_rl's ``env.max_episode_steps`` applies to training and evaluation alike)."""
    return RolloutSpec(layout(), max_episode_steps=episode_length, fitness_rule=RETURN_AS_FITNESS)


def run_config(settings: dict[str, Any]) -> dict[str, Any]:
    """The run's ``config.yaml``: a morph_rl config (it merges into ``TrainConfig``) naming
    EvoTorch's recipe, for the report and the learning-speed table."""
    return {
        "seed": settings["seed"],
        "experiment_name": "evotorch_pgpe",
        "preset_name": "evotorch_pgpe",
        "tags": ["evotorch"],
        "max_env_steps": settings["max_env_steps"],
        "stop_when_solved": True,
        "augmentation": {"name": "free"},
        "env": {"terrain": "bipedal", "max_episode_steps": settings["episode_length"]},
        "morphology": {"name": "fixed", "evolve": "policy"},
        "policy": {"hidden": [40, 40], "activation": "tanh", "output_activation": "tanh"},
        "es": {
            "name": "evotorch_pgpe",
            "population_size": settings["popsize"],
            "rank_fitness": True,  # EvoTorch's centered ranking
            "antithetic": True,  # PGPE's symmetric sampling
            "weight_decay": 0.0,
            "policy": {
                "learning_rate": CENTER_LEARNING_RATE,
                "sigma_init": SIGMA,
                "optimizer": OPTIMIZER,
            },
            "options": {
                "library": "evotorch 0.6.1",
                "problem": settings["problem"],
                "num_actors": settings["actors"],
                "stdev_learning_rate": STDEV_LEARNING_RATE,
                "stdev_max_change": 0.2,
                "ranking_method": "centered",
                "center_init": "zeros",
            },
        },
        "evaluator": {
            "backend": settings["eval_backend"],
            "num_workers": settings["actors"],
            "episodes_per_member": 1,
        },
        "shaping": {"fall_penalty": None, "solved_bonus": 0.0},
        "eval": {
            "every": settings["eval_every"],
            "episodes": EVAL_EPISODES,
            "seed": EVAL_SEED,
            "best_ever": False,
            "solved_check_episodes": CHECK_EPISODES,
        },
    }


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def _plain(tensor: Any) -> torch.Tensor:
    """A copy of one of EvoTorch's (read-only) tensors as a plain tensor."""
    return torch.as_tensor(tensor).detach().clone().as_subclass(torch.Tensor)


def restore_population(searcher: Any, values: torch.Tensor, evals: torch.Tensor) -> None:
    """Give a fresh PGPE the population (and fitnesses) of a checkpointed one.

    EvoTorch's PGPE updates its center and stdev at the start of a step, from the population
    the previous step sampled and evaluated (its first step only samples and evaluates).
    EvoTorch has no public way to set that population, so this sets PGPE's ``_population``
    and ``_first_iter`` (EvoTorch 0.6.1's names): the resumed run's next step then makes the
    update the uninterrupted run would have made.
    """
    from evotorch import SolutionBatch

    population = SolutionBatch(searcher.problem, popsize=len(values), empty=True)
    population.access_values()[:] = values
    population.set_evals(evals[:, 0] if evals.ndim == 2 else evals)
    searcher._population = population
    searcher._first_iter = False


class LearningRun:
    """One EvoTorch run in ``run_dir`` (see the module docstring)."""

    def __init__(self, run_dir: Path, settings: dict[str, Any]) -> None:
        """``settings``: values of :data:`DEFAULTS`' keys (``None``: not given).

        Raises:
            ValueError: a resumed run is given another recipe than it was started with.
        """
        self.run_dir = run_dir
        path = run_dir / CHECKPOINT
        self.checkpoint = torch.load(path, weights_only=False) if path.exists() else None
        given = {k: v for k, v in settings.items() if v is not None}
        if self.checkpoint is None:
            self.state = State(DEFAULTS | {"actors": len(os.sched_getaffinity(0))} | given)
        else:
            self.state = State(**self.checkpoint["state"])
            saved = self.state.settings
            changed = {
                k: (saved[k], given[k]) for k in RECIPE if given.get(k, saved[k]) != saved[k]
            }
            if changed:
                raise ValueError(
                    f"{run_dir} was started with other settings (saved, given): {changed}"
                )
            self.state.settings = saved | {k: given[k] for k in RESUMABLE if k in given}
            budget = self.state.settings["max_env_steps"]
            if self.state.stop_reason == "env_step_budget" and self.state.env_steps < budget:
                # a larger budget: the run goes on (and is tested again at its new end)
                self.state.stop_reason, self.state.tested = None, False
        self.settings = self.state.settings
        self.saved = asdict(self.state)
        self.eval_seeds = eval_seeds(EVAL_EPISODES, EVAL_SEED)

    # -- the searcher ---------------------------------------------------------------------------
    def build(self) -> None:
        """Seed, start Ray, build the problem and PGPE (from the checkpoint when resuming), place
        the actors, then restore the random states of a resumed run."""
        s = self.settings
        random.seed(s["seed"])
        np.random.seed(s["seed"] % 2**32)
        torch.manual_seed(s["seed"])
        self.owns_ray = s["actors"] > 1 and start_ray(s["actors"])
        self.problem = make_problem(s["problem"], s["actors"], s["episode_length"])
        saved = None if self.checkpoint is None else self.checkpoint["searcher"]
        if saved is None:
            self.searcher = make_searcher(self.problem, s["popsize"], SIGMA)
        else:
            self.searcher = make_searcher(
                self.problem, s["popsize"], saved["stdev"], center=saved["center"]
            )
            self.searcher.optimizer.load_state_dict(saved["optimizer"])
            if saved["population"] is not None:
                restore_population(self.searcher, *saved["population"])
        if self.problem.num_actors > 0:
            self.problem.all_remote_problems()  # the actors, placed and seeded now
        if self.checkpoint is not None:
            rng = self.checkpoint["rng"]
            random.setstate(rng["python"])
            np.random.set_state(rng["numpy"])
            torch.set_rng_state(rng["torch"])

    def center(self) -> torch.Tensor:
        """EvoTorch's center as morph_rl's genome (float64)."""
        return from_torch_layout(layout().policy, _plain(self.searcher.status["center"]))

    def save(self) -> None:
        status = self.searcher.status
        self.saved = asdict(self.state)
        checkpoint = {
            "version": 1,
            "state": self.saved,
            "searcher": {
                "center": _plain(status["center"]),
                "stdev": _plain(status["stdev"]),
                "optimizer": self.searcher.optimizer.state_dict(),
                # the last population and its fitnesses: the next step's update comes from them
                "population": (
                    None
                    if self.searcher.population is None
                    else (
                        _plain(self.searcher.population.values),
                        _plain(self.searcher.population.evals),
                    )
                ),
            },
            "genome": self.center(),  # morph_rl's layout
            "rng": {
                "python": random.getstate(),
                "numpy": np.random.get_state(),
                "torch": torch.get_rng_state(),
            },
        }
        _atomic_write(self.run_dir / CHECKPOINT, lambda f: torch.save(checkpoint, f))

    # -- one generation ---------------------------------------------------------------------------
    def generation(self, evaluator: Evaluator) -> dict[str, float]:
        start = time.perf_counter()
        before = self.problem.interaction_count
        self.searcher.step()
        steps = int(self.problem.interaction_count - before)
        state = self.state
        state.generation += 1
        state.env_steps += steps
        state.episodes += self.settings["popsize"]
        status = self.searcher.status
        stdev = torch.as_tensor(status["stdev"])
        metrics: dict[str, float] = {
            "train/raw_return_mean": float(status["mean_eval"]),
            "train/raw_return_median": float(status["median_eval"]),
            "train/raw_return_max": float(status["pop_best_eval"]),
            "train/raw_return_min": float(status["worst_eval"]),
            "es/stdev_mean": float(stdev.mean()),
            "es/stdev_max": float(stdev.max()),
            "es/center_norm": float(torch.as_tensor(status["center"]).norm()),
            **M.body_metrics("mean", np.zeros(0), FIXED, Augmentation(), BIPEDAL_WALKER),
            "train/env_steps": state.env_steps,
            "train/episodes": state.episodes,
        }
        if state.env_steps >= self.settings["max_env_steps"]:
            state.stop_reason = "env_step_budget"
        if state.generation % self.settings["eval_every"] == 0 or state.stop_reason:
            metrics.update(self.evaluate(evaluator))
        metrics.update(M.time_metrics(state, time.perf_counter() - start, steps))
        return metrics

    def evaluate(self, evaluator: Evaluator) -> dict[str, float]:
        """The center on the eval seeds; morph_rl's solved check when it scores >= 300."""
        genome = self.center()
        results = evaluate_one_genome(evaluator, genome.numpy(), self.eval_seeds)
        metrics = M.eval_metrics("mean", results, ACTION_DIM)
        score = metrics["eval/mean/raw_return_mean"]
        state = self.state
        state.history.append(score)
        if np.isfinite(score):
            state.offer_best_eval(genome, score, "mean")
        metrics["eval/best_score"] = (
            state.best_eval["raw_return_mean"] if state.best_eval else score
        )
        metrics.update(
            check_solved(
                evaluator, {"mean": genome}, {"mean": score}, state, CHECK_EPISODES,
                EVAL_EPISODES, SOLVED_RETURN,
            )
        )  # fmt: skip
        if "eval/solved_check/raw_return_mean" in metrics:
            log.warning(
                "generation %d: center scored %.1f on the eval seeds, %.1f over %d check episodes",
                state.generation,
                score,
                metrics["eval/solved_check/raw_return_mean"],
                CHECK_EPISODES,
            )
        if state.solved is not None:
            state.stop_reason = "solved"
        return metrics

    # -- the final test -------------------------------------------------------------------------
    def test(self, evaluator: Evaluator) -> dict[str, Any]:
        """The final center over the test seeds, as ``python -m morph_rl.evaluate`` writes it."""
        episodes = self.settings["test_episodes"]
        state = self.state
        scores = test_scores(evaluator, self.center(), episodes)
        passed = state.solved is not None
        summary = {
            "run_dir": str(self.run_dir),
            "genome": "mean",
            "genome_source": {
                "genome": "mean",
                "source": "mean",
                "generation": state.generation,
                "note": "passed the solved check" if passed else "distribution mean (final)",
            },
            "seed_set": "test",
            "episodes": episodes,
            "augmentation": "free",
            **scores,
            "body": FIXED.full_body(np.zeros(0)),
        }
        (self.run_dir / "evaluation").mkdir(parents=True, exist_ok=True)
        write_json(self.run_dir / "evaluation" / "evaluation.json", summary)
        return summary

    # -- the run --------------------------------------------------------------------------------
    def write_summary(self, status: str) -> None:
        state = self.state
        best = state.best_eval
        write_json(
            self.run_dir / "summary.json",
            {
                "status": status,
                "generations_done": state.generation,
                "env_steps": state.env_steps,
                "episodes": state.episodes,
                "wall_time": state.wall_time,
                "augmentation": "free",
                "seed": self.settings["seed"],
                "final_eval_raw_return": state.history[-1] if state.history else None,
                "best_eval_raw_return": None if best is None else best["raw_return_mean"],
                "best_eval_generation": None if best is None else best["generation"],
                "score": max(state.history) if state.history else None,
                "solved": state.solved,
                "stop_reason": state.stop_reason,
                "library": "evotorch 0.6.1",
            },
        )

    def run(self) -> State:
        if self.state.tested:
            log.warning(
                "%s has already ended (%s); nothing to do", self.run_dir, self.state.stop_reason
            )
            return self.state
        self.run_dir.mkdir(parents=True, exist_ok=True)
        from omegaconf import OmegaConf

        # a resumed run's too: its step budget, actors or eval back-end may have changed
        (self.run_dir / "config.yaml").write_text(OmegaConf.to_yaml(run_config(self.settings)))
        if self.checkpoint is not None:
            # rows written after the checkpoint belong to generations that will run again
            truncate_jsonl(self.run_dir / METRICS_JSONL, self.state.generation)
            log.warning("resuming %s at generation %d", self.run_dir, self.state.generation)
        self.build()
        # after Ray's start (it installs its own handler, which aborts): a kill is an interrupt
        previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
        s = self.settings
        workers = {} if s["eval_backend"] == "serial" else {"num_workers": s["actors"]}
        evaluator = make_evaluator(
            s["eval_backend"], rollout_config(s["episode_length"]), **workers
        )
        metrics_log = JsonlLogger(self.run_dir)
        status = "running"
        self.write_summary(status)
        try:
            while self.state.stop_reason is None:
                metrics = self.generation(evaluator)
                metrics_log.log(metrics, self.state.generation)
                self.save()
                self.write_summary(status)
                log.warning(
                    "generation %d: %d env steps, population raw return %.1f%s",
                    self.state.generation,
                    self.state.env_steps,
                    metrics["train/raw_return_mean"],
                    f", eval {metrics['eval/mean/raw_return_mean']:.1f}"
                    if "eval/mean/raw_return_mean" in metrics
                    else "",
                )
            if not self.state.tested:
                test = self.test(evaluator)
                self.state.tested = True
                self.save()
                log.warning(
                    "test: %.1f +/- %s over %d episodes",
                    test["raw_return_mean"],
                    test["raw_return_std"],
                    test["episodes"],
                )
            status = "finished"
        except KeyboardInterrupt:
            status = "interrupted"
            self.state = State(**self.saved)  # what the checkpoint holds: where a resume starts
            log.warning("interrupted at generation %d; run again to resume", self.state.generation)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
            metrics_log.close()
            evaluator.close()
            self.write_summary(status)
            kill_actors(self.problem)
            if self.owns_ray:
                import ray

                ray.shutdown()
        return self.state


def test_scores(evaluator: Evaluator, genome: torch.Tensor, episodes: int) -> dict[str, Any]:
    """A center's scores over the first ``episodes`` test seeds: the final test's and
    :func:`rescore`'s."""
    results = evaluate_one_genome(evaluator, genome.numpy(), seed_set("test", episodes))
    return episode_scores(results, SOLVED_RETURN)


def rescore(run_dir: Path, num_workers: int | None = None) -> dict[str, Any]:
    """Score the center a run's checkpoint holds (its last: the one its final test scored) over
    the run's test episodes again, as :meth:`LearningRun.test` did, without Ray or EvoTorch's
    searcher; returns the scores (the run's ``evaluation.json`` is left as it is).

    Raises:
        ValueError: ``run_dir`` holds no checkpoint.
    """
    path = run_dir / CHECKPOINT
    if not path.is_file():
        raise ValueError(f"{run_dir} holds no {CHECKPOINT}: nothing to score")
    checkpoint = torch.load(path, weights_only=False)
    settings = checkpoint["state"]["settings"]
    evaluator = make_evaluator(
        "local", rollout_config(settings["episode_length"]), num_workers=num_workers
    )
    try:
        return test_scores(evaluator, checkpoint["genome"], settings["test_episodes"])
    finally:
        evaluator.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="the run directory")
    parser.add_argument("--seed", type=int, default=None, help="default 0")
    parser.add_argument("--popsize", type=int, default=None, help="default 128")
    parser.add_argument(
        "--actors", type=int, default=None, help="Ray actors (default: the usable cores)"
    )
    parser.add_argument("--problem", choices=PROBLEMS, default=None, help="default gymne")
    parser.add_argument("--max-env-steps", type=int, default=None, help="default 30000000")
    parser.add_argument("--eval-every", type=int, default=None, help="default 10")
    parser.add_argument(
        "--episode-length", type=int, default=None, help="time limit (default: stock 1600)"
    )
    parser.add_argument(
        "--eval-backend", choices=("local", "serial"), default=None, help="default local"
    )
    parser.add_argument("--test-episodes", type=int, default=None, help="default 100")
    parser.add_argument(
        "--rescore",
        action="store_true",
        help="train nothing: score the checkpoint's center over the run's test episodes again "
        "and print the mean (a published run re-scored from its own files)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    torch.set_num_threads(1)
    if args.rescore:
        try:
            scores = rescore(args.out)
        except ValueError as err:
            parser.error(str(err))
        std = scores["raw_return_std"]
        print(
            f"{args.out}: {scores['raw_return_mean']:.1f} +/- {std if std is None else round(std, 1)}"
            f" over {len(scores['raw_returns'])} test episodes, falls {scores['fall_fraction']:.0%}"
        )
        return 0
    settings = {key: getattr(args, key) for key in DEFAULTS}
    try:
        run = LearningRun(args.out, settings)
    except ValueError as err:
        parser.error(str(err))
    s = run.settings
    if s["popsize"] % 2 or s["popsize"] < 2:
        parser.error(f"--popsize {s['popsize']} must be even and >= 2 (symmetric sampling)")
    for key in ("eval_every", "test_episodes", "max_env_steps", "actors", "episode_length"):
        if s[key] is not None and s[key] < 1:
            parser.error(f"--{key.replace('_', '-')} {s[key]} must be >= 1")
    state = run.run()
    return 0 if state.tested else 1


if __name__ == "__main__":
    sys.exit(main())
