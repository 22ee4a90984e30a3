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

import json
import logging
import math
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from morph_rl.checkpoint import checkpoint_path
from morph_rl.composition import (
    ConfigError,
    RunParts,
    build_run,
    config_value,
    schema_leaf_keys,
    setting_warnings,
)
from morph_rl.config import load_run_config
from morph_rl.es import Strategy
from morph_rl.evaluation.backends import make_evaluator
from morph_rl.evaluation.base import Evaluator
from morph_rl.evaluation.rollout import RETURN_AS_FITNESS, EpisodeResults
from morph_rl.interrupts import deferred_signals, interrupted_by
from morph_rl.refinement import Refinement
from morph_rl.run_files import CONFIG, MEDIA_DIR, METRICS_JSONL, SUMMARY, read_jsonl
from morph_rl.seeds import eval_seeds
from morph_rl.training.loggers import Loggers, make_loggers, progress_bar
from morph_rl.training.media import record_episode, save_body_picture
from morph_rl.training.metrics import (
    body_metrics,
    eval_metrics,
    evolution_speed,
    population_metrics,
    time_metrics,
)
from morph_rl.training.plain_genomes import PlainGenomes
from morph_rl.training.solved_check import check_solved
from morph_rl.training.state import (
    TrainState,
    restore_training,
    save_training,
    summary_fields,
    write_summary,
)

log = logging.getLogger(__name__)

#: The metric of an evaluation of the mean genome (a row with it was evaluated).
EVAL_KEY = "eval/mean/raw_return_mean"

#: Keys a resumed run may take from the new command line (a key, or a section with every key in
#: it); any other key the command line sets must keep the run's saved value, or the resume is
#: refused: it would change what the run is (its augmentation, body, population, seed, ...).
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


def resolve_run(
    cfg: DictConfig,
    run_dir: Path,
    overrides: list[str] | tuple[str, ...] = (),
    base: DictConfig | None = None,
) -> tuple[DictConfig, bool]:
    """The config to run with: ``cfg``, or for ``resume=<dir>`` the saved config of that run
    with the :data:`RESUMABLE_OVERRIDES` the command line names applied.

    The keys the command line sets are those it names (``overrides``; a section names every key
    in it) and those where ``cfg`` differs from ``base``, the config composed without any
    override (``experiment=...`` or ``debug=tiny`` set keys without naming them). Only a key
    the command line names changes on resume: one that a group sets keeps the run's own value
    (repeating ``debug=tiny`` does not bring back its ``generations``), with a warning where
    they differ.

    Raises:
        ConfigError: the run directory has no readable config, or the command line changes a
            key a resume may not change (all of them are named, with the keys it may).
    """
    if not cfg.resume:
        return cfg, False
    try:
        saved = load_run_config(run_dir)
    except Exception as err:  # missing, or written by a version with other keys
        reason = " ".join(str(err).split())
        raise ConfigError(f"resume={cfg.resume!r}: {reason}") from err
    refused, kept = [], []
    named = set(command_line_keys(cfg, overrides, None))
    for key in command_line_keys(cfg, overrides, base):
        new = config_value(cfg, key)
        resumable = any(key == r or key.startswith(f"{r}.") for r in RESUMABLE_OVERRIDES)
        if resumable and key in named:
            OmegaConf.update(saved, key, new, merge=False)
        elif new != (old := config_value(saved, key)):
            (kept if resumable else refused).append(f"{key}={new!r} (the run's: {old!r})")
    if refused:
        leaves = schema_leaf_keys()
        allowed = [r if r in leaves else f"{r}.*" for r in RESUMABLE_OVERRIDES]
        raise ConfigError(
            f"resume={cfg.resume!r} cannot change {', '.join(refused)}: that would be another "
            f"run; a resume may change only {', '.join(allowed)}"
        )
    if kept:
        log.warning(
            "resume=%r keeps the run's own values of what the command line's groups set: %s; "
            "name a key on the command line to change it",
            cfg.resume,
            ", ".join(kept),
        )
    saved.resume = str(run_dir)
    return saved, True


def command_line_keys(
    cfg: DictConfig, overrides: list[str] | tuple[str, ...], base: DictConfig | None
) -> list[str]:
    """The schema's value keys (:func:`~morph_rl.composition.schema_leaf_keys`) that a command
    line sets: named by ``overrides`` (or inside a section they name), or different in ``cfg``
    from ``base``; ``resume`` itself is not one, nor ``preset_shaping`` (only an input of the
    ``shaping`` defaults: the run's config holds its resolved ``shaping``, which is compared)."""
    leaves = [k for k in schema_leaf_keys() if k not in ("resume", "preset_shaping")]
    named = set()
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~")
        named |= {
            k for k in leaves if k == key or k.startswith(f"{key}.") or key.startswith(f"{k}.")
        }
    if base is not None:
        named |= {k for k in leaves if config_value(cfg, k) != config_value(base, k)}
    return [k for k in leaves if k in named]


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
        self.saved = summary_fields(cfg, self.state)  # what the last checkpoint holds

    # -- one generation -------------------------------------------------------------------------
    def generation(self, evaluator: Evaluator) -> dict[str, float]:
        """Ask, evaluate, tell, record; and every ``eval.every`` generations, evaluate."""
        cfg, state = self.cfg, self.state
        start = time.perf_counter()
        gen = state.generation
        genomes = self.plain(self.strategy.ask())
        refined = self.parts.refinement if state.refined_at is not None else None
        episodes = refined.episodes_per_member if refined else cfg.evaluator.episodes_per_member
        seeds = episode_seeds(cfg.seed, gen, self.strategy, episodes)
        rule = refined.fitness_rule if refined else None  # None: the config's (shaping)
        results = evaluator.evaluate(genomes.numpy(), seeds, fitness_rule=rule)
        means = results.member_means()
        metrics = self.strategy.tell(
            torch.as_tensor(means["fitness"]), raw_fitness=torch.as_tensor(means["raw_return"])
        )
        metrics.update(self.plain.after_tell(self.strategy, state, results, gen))
        steps = int(results.lengths.sum())
        metrics.update(self.record(results, steps))
        if state.generation % cfg.eval.every == 0 or state.generation == cfg.generations:
            metrics.update(self.evaluate(evaluator))
        metrics.update(time_metrics(state, time.perf_counter() - start, steps))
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
        robot = self.parts.rollout.robot
        metrics.update(body_metrics("mean", mean_body, spec, augmentation, robot))
        best = self.strategy.generation_best
        if best is not None:
            best_body = layout.body(best.genome)
            metrics.update(body_metrics("best", best_body, spec, augmentation, robot))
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
        refined = maybe_refine(self.parts.refinement, self.strategy, self.state, scores["mean"])
        metrics.update(refined)
        if self.cfg.stop_when_solved:
            episodes = self.cfg.eval.solved_check_episodes
            threshold = self.parts.rollout.robot.solved_return
            margin = self.cfg.eval.solved_check_margin
            metrics.update(
                check_solved(
                    evaluator, candidates, scores, self.state, episodes, e, threshold, margin
                )
            )
        best = self.state.best_eval  # None until an evaluation scores a finite return
        metrics["eval/best_score"] = math.nan if best is None else best["raw_return_mean"]
        return metrics

    def media(self, loggers: Loggers, tag: str) -> None:
        """Picture of the mean body and a video of the mean genome's first evaluation episode."""
        layout, media_dir = self.parts.layout, self.run_dir / MEDIA_DIR
        body = layout.morphology.full_body(layout.body(self.strategy.mu))
        title = f"{self.cfg.augmentation.name}, generation {self.state.generation}"
        image = save_body_picture(
            body, media_dir / f"body_{tag}.png", title=title, robot=self.parts.rollout.robot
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
        return stop_reason(self.cfg, self.state)

    def save(self) -> None:
        """Checkpoint; ``summary.json`` then describes this checkpoint (a kill loses nothing
        it says)."""
        genomes = self.plain.checkpoint_genomes(self.strategy, self.state)
        save_training(self.run_dir, self.strategy, self.state, genomes)
        self.saved = summary_fields(self.cfg, self.state)
        write_summary(self.run_dir, self.saved, "running")

    def restore(self) -> None:
        self.state = restore_training(self.run_dir, self.strategy)
        self.plain.restore(self.state)
        self.saved = summary_fields(self.cfg, self.state)

    def begin(self, resumed: bool) -> None:
        """Write the run's config (a fresh run) and its summary: from here on it is a run."""
        if not resumed:
            (self.run_dir / CONFIG).write_text(OmegaConf.to_yaml(self.cfg, resolve=True))
        write_summary(self.run_dir, self.saved, "running")

    def run(self, resumed: bool) -> float:
        """Train until the last generation or a budget; returns :meth:`TrainState.score`.

        The workers start before the run writes anything (workers that cannot start leave no
        run behind). SIGINT and SIGTERM (:class:`~morph_rl.interrupts.Interrupted`) at any
        point stop the workers and leave ``summary.json`` at ``interrupted`` with the saved
        generations; the interrupt is then raised again.
        """
        cfg = self.cfg
        unfinished = None  # the spent budget of a run that stopped before its finish
        if resumed and checkpoint_path(self.run_dir).exists():
            self.restore()
            ended = self.stop_reason() or (
                "generations" if self.state.generation >= cfg.generations else None
            )
            status = read_summary(self.run_dir).get("status")
            if ended and status == "finished":
                # resuming a run that has already ended (re-running a study) changes nothing
                log.info("%s has already ended (%s); nothing to do", self.run_dir, ended)
                return self.state.score()
            if ended:
                # stopped after its last generation, before its finish (its last evaluation,
                # checkpoint and media): the resume finishes it, and nothing more
                log.info(
                    "%s: its budget is spent (%s) but it is %s; finishing it",
                    self.run_dir, ended, status or "without a summary",
                )  # fmt: skip
                unfinished = ended
        evaluator = loggers = bar = None
        begun, status, reason, extra = False, "failed", None, {}
        try:
            evaluator = start_evaluator(self.cfg.evaluator, self.parts.rollout)
            self.begin(resumed)
            begun = True
            log.info("writing the run to %s", self.run_dir.resolve())
            loggers, self.state.wandb_run_id = make_loggers(
                cfg, self.run_dir, self.state.wandb_run_id, self.sweep
            )
            if unfinished is None:
                bar = progress_bar(cfg, self.state)
                reason = self.generations(evaluator, loggers, bar)
            else:
                reason = None if unfinished == "generations" else unfinished
            self.finish(evaluator, loggers, reason)
            status = "finished"
        except KeyboardInterrupt as err:
            # every saved generation is kept: `resume=<run dir>` continues from the last one
            signal_name = interrupted_by(err).signal_name
            status, reason, extra = "interrupted", "interrupted", {"signal": signal_name}
            log.warning(
                "%s: stopped with %d saved generations; resume with resume=%s",
                signal_name,
                self.saved["generations_done"],
                self.run_dir,
            )
            raise
        finally:
            with deferred_signals():  # a second Ctrl-C does not cut the clean-up short
                if bar is not None:
                    bar.close()
                if evaluator is not None:
                    evaluator.close()
                if status == "interrupted" and not begun:
                    self.begin(resumed)  # stopped while the workers started: a run of 0 more
                    begun = True
                if begun:
                    stop = reason or ("done" if status == "finished" else None)
                    fields = summary_fields(cfg, self.state) if status == "finished" else self.saved
                    write_summary(self.run_dir, fields, status, stop_reason=stop, **extra)
                if loggers is not None:
                    loggers.close(status)
                if begun:
                    log.info("run %s: %s", status, self.run_dir.resolve())
        return self.state.score()

    def generations(self, evaluator: Evaluator, loggers: Loggers, bar) -> str | None:
        """Generations until the last one or a spent budget; returns the budget's name."""
        cfg, state = self.cfg, self.state
        while state.generation < cfg.generations:
            metrics = self.generation(evaluator)
            # a finished generation is logged and checkpointed whole: an interrupt waits for it
            with deferred_signals():
                loggers.log(metrics, state.generation)
                if state.generation % cfg.checkpoint.every == 0:
                    self.save()
            if cfg.media.every and state.generation % cfg.media.every == 0:
                self.media(loggers, f"gen{state.generation:05d}")
            if bar is not None:
                bar.advance(
                    state,
                    best=f"{metrics.get('es/best_ever_fitness', float('nan')):.1f}",
                    eval=f"{state.history[-1]:.1f}" if state.history else "-",
                )
            reason = self.stop_reason()
            if reason:
                return reason
        return None

    def finish(self, evaluator: Evaluator, loggers: Loggers, reason: str | None) -> None:
        """Evaluate a last generation that was not (an early stop; its metrics row says so,
        also for a run that stopped before its finish and is finished by a resume), checkpoint,
        draw."""
        state = self.state
        final = None
        if not state.history or (
            reason
            and state.generation % self.cfg.eval.every
            and not evaluated_at(self.run_dir, state.generation)
        ):
            final = self.evaluate(evaluator)
        with deferred_signals():  # the last row and its checkpoint, whole
            if final is not None:
                loggers.log({**final, "train/env_steps": state.env_steps}, state.generation)
            self.save()
        self.media(loggers, "final")


def maybe_refine(
    refinement: Refinement | None, strategy: Strategy, state: TrainState, mean_score: float
) -> dict[str, float]:
    """Switch to the second phase (``refine``) once the mean genome scores its threshold:
    the strategy's learning rates and sigmas rescaled, from the next generation on more
    episodes per member and the refined fitness rule. Returns ``train/refined`` (0 or 1)
    when a refinement is configured."""
    if refinement is None:
        return {}
    if state.refined_at is None and mean_score >= refinement.after_eval:
        strategy.rescale(refinement.factors)
        state.refined_at = state.generation
        log.info(
            "generation %d (%d env steps): the mean genome scored %.1f; %s",
            state.generation,
            state.env_steps,
            mean_score,
            refinement.describe(),
        )
    return {"train/refined": float(state.refined_at is not None)}


def stop_reason(cfg: DictConfig, state: TrainState) -> str | None:
    """Why a run should stop now (``None``: go on): one of its budgets is spent."""
    if cfg.stop_when_solved and state.solved is not None:
        return "solved"
    # the run's own training time, summed over resumes: a resumed run keeps its budget
    if cfg.time_limit_minutes and state.wall_time > 60 * cfg.time_limit_minutes:
        return "time_limit"
    if cfg.max_env_steps and state.env_steps >= cfg.max_env_steps:
        return "env_step_budget"
    return None


def start_evaluator(ev: DictConfig, rollout) -> Evaluator:
    """A run's workers (config section ``evaluator``). An unreachable Ray cluster is a
    :class:`ConfigError` naming ``evaluator.ray_address``, raised before the run writes
    anything."""
    try:
        return make_evaluator(
            ev.backend,
            rollout,
            num_workers=ev.num_workers,
            ray_address=ev.ray_address,
            ray_connect_timeout_s=ev.ray_connect_timeout_s,
        )
    except ConnectionError as err:
        raise ConfigError(
            f"evaluator.ray_address={ev.ray_address!r}: {err}; expected the address of a "
            "running cluster (null starts a local Ray; evaluator.ray_connect_timeout_s="
            f"{ev.ray_connect_timeout_s:g} is how long it waits)"
        ) from err


def evaluated_at(run_dir: Path, generation: int) -> bool:
    """The metrics hold an evaluation of ``generation`` (a finish that was cut short after its
    last evaluation was logged does not evaluate again)."""
    rows = read_jsonl(run_dir / METRICS_JSONL)
    return any(row.get("generation") == generation and EVAL_KEY in row for row in rows)


def read_summary(run_dir: Path) -> dict:
    """A run's ``summary.json`` (empty when it is missing or cannot be read)."""
    try:
        summary = json.loads((Path(run_dir) / SUMMARY).read_text())
    except (OSError, ValueError):
        return {}
    return summary if isinstance(summary, dict) else {}


def train(
    cfg: DictConfig,
    run_dir: str | Path,
    overrides: list[str] | None = None,
    sweep: str | None = None,
    base: DictConfig | None = None,
) -> float:
    """Train one run; returns the best eval raw return of the mean genome.

    Args:
        cfg: a composed :class:`~morph_rl.config.TrainConfig`.
        run_dir: where the run writes (``cfg.resume`` takes precedence).
        overrides: the command line's overrides (applied to a resumed run where allowed).
        sweep: the sweep's name (groups wandb runs of a multirun).
        base: the config composed without overrides (tells a resume which keys the command line
            sets; see :func:`resolve_run`).

    Raises:
        ConfigError: a config value is wrong (before any rollout, before anything is written).
        Interrupted: SIGINT or SIGTERM (a ``KeyboardInterrupt``); the run's files say so.
    """
    run_dir = Path(cfg.resume or run_dir)
    cfg, resumed = resolve_run(cfg, run_dir, overrides or [], base)
    parts = build_run(cfg)
    for warning in setting_warnings(cfg):
        log.warning(warning)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    return Trainer(cfg, parts, run_dir, sweep).run(resumed)
