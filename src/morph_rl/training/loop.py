"""The generation loop: ask, evaluate, tell, record; checkpoints that resume exactly.

One generation::

    genomes = strategy.ask()                         # policy weights + body genes
    results = evaluator.evaluate(genomes, seeds)     # whole episodes on all workers
    strategy.tell(fitness)                           # PEPG update of mu and sigma
    metrics -> jsonl / csv / wandb; checkpoint

Episode seeds derive from ``(seed, generation)`` and evaluation seeds from ``eval.seed``, so a
run resumed from its last checkpoint repeats exactly what the uninterrupted run would do.
The loop's collaborators: :mod:`~morph_rl.training.state` (checkpoint and summary),
:mod:`~morph_rl.training.plain_genomes` (observation normalization),
:mod:`~morph_rl.training.solved_check`, :mod:`~morph_rl.training.loggers`,
:mod:`~morph_rl.training.media`.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from morph_rl.checkpoint import checkpoint_path
from morph_rl.composition import RunParts, build_run
from morph_rl.config import load_run_config
from morph_rl.es import Strategy
from morph_rl.evaluation.backends import make_evaluator
from morph_rl.evaluation.base import Evaluator
from morph_rl.evaluation.rollout import RETURN_AS_FITNESS, EpisodeResults
from morph_rl.run_files import CONFIG, MEDIA_DIR
from morph_rl.seeds import eval_seeds
from morph_rl.training.loggers import Loggers, make_loggers, progress_bar
from morph_rl.training.media import record_episode, save_body_picture
from morph_rl.training.metrics import (
    body_metrics,
    eval_metrics,
    evolution_speed,
    population_metrics,
)
from morph_rl.training.plain_genomes import PlainGenomes
from morph_rl.training.solved_check import check_solved
from morph_rl.training.state import TrainState, restore_training, save_training, write_summary

log = logging.getLogger(__name__)

#: Keys a resumed run may take from the new command line; everything else is the saved config.
RESUMABLE_OVERRIDES = (
    "generations",
    "time_limit_minutes",
    "max_env_steps",
    "stop_when_solved",
    "evaluator",
    "logger",
    "checkpoint",
    "media",
)


def episode_seeds(seed: int, generation: int, strategy: Strategy, episodes: int) -> np.ndarray:
    """``(population, episodes)`` seeds; antithetic pairs share theirs (common random numbers)."""
    pairs = strategy.pair_index()
    rng = np.random.default_rng([seed, generation])
    table = rng.integers(0, 2**31 - 1, size=(int(pairs.max()) + 1, episodes))
    return table[pairs.numpy()]


def resolve_run(cfg: DictConfig, run_dir: Path, overrides: list[str]) -> tuple[DictConfig, bool]:
    """The config to run with: ``cfg``, or for ``resume=<dir>`` the saved config of that run
    with the :data:`RESUMABLE_OVERRIDES` of this command line applied."""
    if not cfg.resume:
        return cfg, False
    saved = load_run_config(run_dir)
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~")
        if key.split(".")[0] in RESUMABLE_OVERRIDES:
            OmegaConf.update(saved, key, OmegaConf.select(cfg, key), merge=False)
    saved.resume = str(run_dir)
    return saved, True


class Trainer:
    """Runs a checked config in ``run_dir`` (see :func:`train`).

    Args:
        cfg: the run's config.
        parts: its objects (:func:`~morph_rl.composition.build_run`).
        run_dir: where the run writes.
        sweep: the sweep's name (groups wandb runs of a multirun).
    """

    def __init__(self, cfg: DictConfig, parts: RunParts, run_dir: Path, sweep: str | None = None):
        self.cfg, self.parts, self.run_dir, self.sweep = cfg, parts, Path(run_dir), sweep
        self.strategy = parts.strategy
        self.state = TrainState()
        self.eval_seeds = eval_seeds(cfg.eval.episodes, cfg.eval.seed)
        self.plain = PlainGenomes(parts.layout, cfg.policy.obs_norm)

    # -- one generation -------------------------------------------------------------------------
    def generation(self, evaluator: Evaluator) -> dict[str, float]:
        """Ask, evaluate, tell, record; and every ``eval.every`` generations, evaluate."""
        cfg, state = self.cfg, self.state
        start = time.perf_counter()
        gen = state.generation
        genomes = self.plain(self.strategy.ask())
        seeds = episode_seeds(cfg.seed, gen, self.strategy, cfg.evaluator.episodes_per_member)
        results = evaluator.evaluate(genomes.numpy(), seeds)
        means = results.member_means()
        metrics = self.strategy.tell(
            torch.as_tensor(means["fitness"]), raw_fitness=torch.as_tensor(means["raw_return"])
        )
        metrics.update(self.plain.after_tell(self.strategy, state, results, gen))
        steps = int(results.lengths.sum())
        metrics.update(self.record(results, steps))
        if state.generation % cfg.eval.every == 0 or state.generation == cfg.generations:
            metrics.update(self.evaluate(evaluator))
        elapsed = time.perf_counter() - start
        state.wall_time += elapsed
        metrics["time/generation"] = elapsed
        metrics["time/steps_per_second"] = steps / elapsed
        metrics["time/wall"] = state.wall_time
        return metrics

    def record(self, results: EpisodeResults, steps: int) -> dict[str, float]:
        """Count the generation and describe its population and bodies."""
        state, layout = self.state, self.parts.layout
        spec, augmentation = layout.morphology, self.parts.augmentation
        state.generation += 1
        state.env_steps += steps
        state.episodes += results.lengths.size
        metrics = population_metrics(results, layout.policy.action_dim)
        mean_body = layout.body(self.strategy.mu)
        metrics.update(body_metrics("mean", mean_body, spec, augmentation))
        best = self.strategy.generation_best
        if best is not None:
            metrics.update(body_metrics("best", layout.body(best.genome), spec, augmentation))
        metrics["body/evolution_speed"] = evolution_speed(state.previous_mean_body, mean_body, spec)
        state.previous_mean_body = mean_body
        metrics["train/env_steps"] = state.env_steps
        metrics["train/episodes"] = state.episodes
        return metrics

    def evaluate(self, evaluator: Evaluator) -> dict[str, float]:
        """Score the mean genome (and the best-ever) on the fixed evaluation seeds; with
        ``stop_when_solved``, check a score >= the robot's solved one (the walker's 300,
        :func:`~.solved_check.check_solved`)."""
        candidates = {"mean": self.plain.mean(self.strategy)}
        best_ever = self.plain.best_ever(self.strategy, self.state)
        if self.cfg.eval.best_ever and best_ever is not None:
            candidates["best"] = best_ever
        e = len(self.eval_seeds)
        genomes = torch.cat([g[None].expand(e, -1) for g in candidates.values()])
        seeds = np.tile(self.eval_seeds, len(candidates))[:, None]
        # a score: the plain return to the env's own limit, whatever the training rule
        results = evaluator.evaluate(genomes.numpy(), seeds, fitness_rule=RETURN_AS_FITNESS)
        metrics, scores = {}, {}
        for k, name in enumerate(candidates):
            part = results.select(slice(k * e, (k + 1) * e))
            metrics.update(eval_metrics(name, part, self.parts.layout.policy.action_dim))
            scores[name] = metrics[f"eval/{name}/raw_return_mean"]
            if math.isfinite(scores[name]):
                self.state.offer_best_eval(candidates[name], scores[name], name)
        self.state.history.append(scores["mean"])
        if self.cfg.stop_when_solved:
            episodes = self.cfg.eval.solved_check_episodes
            threshold = self.parts.rollout.robot.solved_return
            metrics.update(
                check_solved(evaluator, candidates, scores, self.state, episodes, e, threshold)
            )
        metrics["eval/best_score"] = self.state.best_eval["raw_return_mean"]
        return metrics

    def media(self, loggers: Loggers, tag: str) -> None:
        """Picture of the mean body and a video of the mean genome's first evaluation episode."""
        layout, media_dir = self.parts.layout, self.run_dir / MEDIA_DIR
        body = layout.morphology.full_body(layout.body(self.strategy.mu))
        title = f"{self.cfg.augmentation.name}, generation {self.state.generation}"
        image = save_body_picture(
            body, media_dir / f"body_{tag}.png", title=title, robot=layout.morphology.robot
        )
        video = None
        if self.cfg.media.video:
            video, _ = record_episode(
                self.parts.rollout,
                self.plain.mean(self.strategy),
                int(self.eval_seeds[0]),
                media_dir / f"episode_{tag}",
                max_steps=self.cfg.media.video_max_steps,
            )
        loggers.log_media(self.state.generation, image=image, video=video)

    # -- the run --------------------------------------------------------------------------------
    def stop_reason(self) -> str | None:
        """Why the run should stop now (``None``: go on): one of its budgets is spent."""
        cfg, state = self.cfg, self.state
        if cfg.stop_when_solved and state.solved is not None:
            return "solved"
        # the run's own training time, summed over resumes: a resumed run keeps its budget
        if cfg.time_limit_minutes and state.wall_time > 60 * cfg.time_limit_minutes:
            return "time_limit"
        if cfg.max_env_steps and state.env_steps >= cfg.max_env_steps:
            return "env_step_budget"
        return None

    def save(self) -> None:
        genomes = self.plain.checkpoint_genomes(self.strategy, self.state)
        save_training(self.run_dir, self.strategy, self.state, genomes)

    def restore(self) -> None:
        self.state = restore_training(self.run_dir, self.strategy)
        self.plain.restore(self.state)

    def run(self, resumed: bool) -> float:
        """Train until the last generation or a budget; returns :meth:`TrainState.score`."""
        cfg = self.cfg
        if resumed and checkpoint_path(self.run_dir).exists():
            self.restore()
            ended = self.stop_reason() or (
                "generations" if self.state.generation >= cfg.generations else None
            )
            if ended:
                # resuming a run that has already ended (re-running a study) changes nothing
                log.info("%s has already ended (%s); nothing to do", self.run_dir, ended)
                return self.state.score()
        loggers, self.state.wandb_run_id = make_loggers(
            cfg, self.run_dir, self.state.wandb_run_id, self.sweep
        )
        evaluator = make_evaluator(
            cfg.evaluator.backend,
            self.parts.rollout,
            num_workers=cfg.evaluator.num_workers,
            ray_address=cfg.evaluator.ray_address,
        )
        bar = progress_bar(cfg, self.state.generation)
        status, reason = "running", None
        write_summary(self.run_dir, cfg, self.state, status)
        try:
            reason = self.generations(evaluator, loggers, bar)
            self.finish(evaluator, loggers, reason)
            status = "finished"
        except KeyboardInterrupt:
            # every finished generation is checkpointed: `resume=<run dir>` continues from here
            status, reason = "interrupted", "interrupted"
            log.warning(
                "interrupted at generation %d; resume with resume=%s",
                self.state.generation,
                self.run_dir,
            )
        except BaseException:
            status = "failed"
            raise
        finally:
            if bar is not None:
                bar.close()
            evaluator.close()
            stop = reason or ("done" if status == "finished" else None)
            write_summary(self.run_dir, cfg, self.state, status, stop_reason=stop)
            loggers.close(status)
        return self.state.score()

    def generations(self, evaluator: Evaluator, loggers: Loggers, bar) -> str | None:
        """Generations until the last one or a spent budget; returns the budget's name."""
        cfg, state = self.cfg, self.state
        while state.generation < cfg.generations:
            metrics = self.generation(evaluator)
            loggers.log(metrics, state.generation)
            if state.generation % cfg.checkpoint.every == 0:
                self.save()
            if cfg.media.every and state.generation % cfg.media.every == 0:
                self.media(loggers, f"gen{state.generation:05d}")
            if bar is not None:
                bar.update(1)
                bar.set_postfix(
                    best=f"{metrics.get('es/best_ever_fitness', float('nan')):.1f}",
                    eval=f"{state.history[-1]:.1f}" if state.history else "-",
                )
            reason = self.stop_reason()
            if reason:
                return reason
        return None

    def finish(self, evaluator: Evaluator, loggers: Loggers, reason: str | None) -> None:
        """Evaluate a last generation that was not (an early stop), checkpoint, draw."""
        state = self.state
        if not state.history or (reason and state.generation % self.cfg.eval.every):
            final = self.evaluate(evaluator)
            loggers.log({**final, "train/env_steps": state.env_steps}, state.generation)
        self.save()
        self.media(loggers, "final")


def train(
    cfg: DictConfig,
    run_dir: str | Path,
    overrides: list[str] | None = None,
    sweep: str | None = None,
) -> float:
    """Train one run; returns the best eval raw return of the mean genome.

    Args:
        cfg: a composed :class:`~morph_rl.config.TrainConfig`.
        run_dir: where the run writes (``cfg.resume`` takes precedence).
        overrides: the command line's overrides (applied to a resumed run where allowed).
        sweep: the sweep's name (groups wandb runs of a multirun).

    Raises:
        ValueError: a config value is wrong (before any rollout).
    """
    run_dir = Path(cfg.resume or run_dir)
    cfg, resumed = resolve_run(cfg, run_dir, overrides or [])
    parts = build_run(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    if not resumed:
        (run_dir / CONFIG).write_text(OmegaConf.to_yaml(cfg, resolve=True))
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    return Trainer(cfg, parts, run_dir, sweep).run(resumed)
