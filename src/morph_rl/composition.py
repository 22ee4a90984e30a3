"""The composition root: a composed config checked, and turned into the objects a run uses.

:func:`build_run` is where every value of a :class:`~morph_rl.config.TrainConfig` is checked
before any rollout, each rule once:

* a value that becomes part of an object built here (a parameter group's sigma, an
  augmentation's params, a body's bounds, the strategy's population size) is checked by that
  object's constructor, and its error is named here by the value's config key;
* every other value (budgets, schedules, back-end options, the episode limit) is checked below,
  in :func:`_check_schedule` and :func:`_check_execution`.

Every error is a ``ValueError`` that starts with the key and its value:
``"<key>=<value> must be ...; expected ..."``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from morph_rl.augmentations import Augmentation
from morph_rl.checkpoint import GenomeChoice, saved_genome
from morph_rl.config import TrainConfig, load_run_config
from morph_rl.es import ParamGroup, Strategy, StrategyOptions, make_strategy
from morph_rl.evaluation.backends import check_options as check_evaluator_options
from morph_rl.evaluation.rollout import RolloutSpec
from morph_rl.genome import GenomeLayout
from morph_rl.morphology import BodyParameter, MorphologySpec, get_spec
from morph_rl.policy import MLPSpec
from morph_rl.robots import Robot, get_robot
from morph_rl.task import FitnessRule

Config = TrainConfig | DictConfig

#: The choices of keys whose values no library object checks.
WANDB_MODES = ("offline", "online", "disabled")


@dataclass(frozen=True)
class RunParts:
    """The objects a checked config describes.

    Args:
        layout: the genome (policy weights, then body genes) and what of it evolves.
        augmentation: the reward augmentation.
        rollout: what the evaluation workers build and how they score an episode.
        groups: the genome's parameter groups with their hyper-parameters.
        strategy: the evolution strategy, fresh (generation 0).
    """

    layout: GenomeLayout
    augmentation: Augmentation
    rollout: RolloutSpec
    groups: tuple[ParamGroup, ...]
    strategy: Strategy


def build_run(cfg: Config) -> RunParts:
    """Check a training config and build its objects.

    Raises:
        ValueError: a value is wrong; the message starts with its key and its value.
    """
    robot = run_robot(cfg)
    _check_schedule(cfg)
    _check_execution(cfg)
    _require(
        not (cfg.stop_when_solved and robot.solved_return is None),
        f"stop_when_solved=True: robot {robot.name!r} has no solved score",
    )
    with _named("augmentation"):
        augmentation = Augmentation(
            cfg.augmentation.name,
            dict(cfg.augmentation.params or {}),
            cfg.augmentation.min_factor,
            cfg.augmentation.fall_penalty,
            cfg.augmentation.module,
            robot.name,
        )
    layout = build_layout(cfg)
    groups = tuple(_param_group(cfg, name, part) for name, part in layout.slices.items())
    strategy = _strategy(cfg, layout, groups)
    with _named("shaping"):
        fitness_rule = FitnessRule(
            cfg.shaping.fall_penalty,
            cfg.shaping.solved_bonus,
            cfg.shaping.solved_threshold,
            cfg.shaping.action_cost,
            cfg.shaping.max_episode_steps,
        )
    rollout = RolloutSpec(
        layout=layout,
        augmentation=augmentation,
        terrain=cfg.env.terrain,
        num_slots=cfg.evaluator.num_slots,
        max_episode_steps=cfg.env.max_episode_steps,
        body_conditioned=cfg.policy.body_conditioned,
        fitness_rule=fitness_rule,
        robot_module=cfg.robot.module,
    )
    return RunParts(layout, augmentation, rollout, groups, strategy)


def run_robot(cfg: Config) -> Robot:
    """The robot of a config (``robot.name``, its ``robot.module`` imported first)."""
    with _named("robot"):
        return get_robot(cfg.robot.name, cfg.robot.module)


def build_layout(cfg: Config) -> GenomeLayout:
    """The genome layout of a config: its policy, its body and what of them evolves."""
    robot = run_robot(cfg)
    spec = morphology_spec(cfg.morphology, robot.name)
    evolve = "policy" if spec.dim == 0 else cfg.morphology.evolve
    with _named("policy"):
        policy = MLPSpec(
            obs_dim=robot.obs_dim + (spec.dim if cfg.policy.body_conditioned else 0),
            action_dim=robot.action_dim,
            hidden=tuple(int(h) for h in cfg.policy.hidden),
            activation=cfg.policy.activation,
            output_activation=cfg.policy.output_activation,
        )
    fixed_body = None
    if cfg.morphology.fixed_body:
        with _named("morphology.fixed_body"):
            body = spec.from_dict(dict(cfg.morphology.fixed_body))
            fixed_body = tuple(spec.body_to_genes(body))
    _require(
        not (cfg.policy.obs_norm and evolve == "body"),
        "policy.obs_norm=True needs evolving weights; morphology.evolve='body' keeps them fixed",
    )
    fixed_policy = None
    if evolve == "body":
        source = cfg.morphology.policy_from
        _require(
            source is not None,
            "morphology.policy_from=None; expected a run directory to take the weights from "
            "(morphology.evolve='body' keeps them fixed)",
        )
        genome, source_layout = load_genome(source, "mean")
        fixed_policy = tuple(source_layout.split(genome)[0].tolist())
    with _named("morphology"):
        return GenomeLayout(policy, spec, evolve, fixed_body, fixed_policy)


def morphology_spec(cfg: Any, robot: str = "bipedal_walker") -> MorphologySpec:
    """The morphology spec of a ``morphology`` config section of ``robot``, with its bound
    overrides."""
    with _named("morphology"):
        spec = get_spec(cfg.name, cfg.mapping, robot=robot)
    bounds = dict(cfg.bounds or {})
    unknown = sorted(set(bounds) - set(spec.names))
    _require(
        not unknown,
        f"morphology.bounds names {unknown}; expected parameters of {spec.name!r} "
        f"({list(spec.names)})",
    )
    params = []
    for p in spec.parameters:
        if p.name in bounds:
            pair = [float(v) for v in bounds[p.name]]
            key = f"morphology.bounds.{p.name}"
            _require(len(pair) == 2, f"{key}={pair}; expected [low, high]")
            try:
                p = BodyParameter(p.name, p.original, pair[0], pair[1])
            except ValueError as err:
                raise ValueError(f"{key}={pair}: {err}") from err
        params.append(p)
    return MorphologySpec(spec.name, tuple(params), spec.mapping, spec.robot)


def load_genome(run_dir: str | Path, which: GenomeChoice = "best_eval"):
    """A genome of a finished (or checkpointed) run and the genome layout it belongs to.

    Args:
        run_dir: the run directory.
        which: ``"mean"``, ``"best_ever"`` or ``"best_eval"`` (see
            :func:`~morph_rl.checkpoint.saved_genome`).
    """
    genome = saved_genome(run_dir, which)
    return genome, build_layout(load_run_config(run_dir))


# -- the rules of values that no object built here checks ----------------------------------------
def _check_schedule(cfg: Config) -> None:
    """How long the run goes on, and how often it evaluates, checkpoints and draws."""
    _at_least("generations", cfg.generations, 1)
    _positive_or_none("time_limit_minutes", cfg.time_limit_minutes)
    _positive_or_none("max_env_steps", cfg.max_env_steps)
    _at_least("eval.every", cfg.eval.every, 1)
    _at_least("eval.episodes", cfg.eval.episodes, 1)
    _at_least("eval.solved_check_episodes", cfg.eval.solved_check_episodes, 0)
    _at_least("checkpoint.every", cfg.checkpoint.every, 1)
    _at_least("media.every", cfg.media.every, 0)
    _one_of("logger.wandb.mode", cfg.logger.wandb.mode, WANDB_MODES)


def _check_execution(cfg: Config) -> None:
    """Where and how the episodes run."""
    with _named("env"):
        run_robot(cfg).episode_limit(cfg.env.terrain, cfg.env.max_episode_steps)
    with _named("evaluator"):
        ev = cfg.evaluator
        check_evaluator_options(ev.backend, ev.num_workers, ev.ray_address)
    _at_least("evaluator.num_slots", cfg.evaluator.num_slots, 1)
    _at_least("evaluator.episodes_per_member", cfg.evaluator.episodes_per_member, 1)


def _param_group(cfg: Config, name: str, part: slice) -> ParamGroup:
    section = getattr(cfg.es, name)
    values = (
        OmegaConf.to_container(section, resolve=True)
        if isinstance(section, DictConfig)
        else dict(vars(section))
    )
    with _named(f"es.{name}"):
        return ParamGroup(name, part.start, part.stop, **values)


def _strategy(cfg: Config, layout: GenomeLayout, groups: tuple[ParamGroup, ...]) -> Strategy:
    es = cfg.es
    with _named("es"):
        options = StrategyOptions(
            population_size=es.population_size,
            groups=list(groups),
            init_mu=layout.initial_genome(),
            seed=cfg.seed,
            weight_decay=es.weight_decay,
            rank_fitness=es.rank_fitness,
            antithetic=es.antithetic,
        )
    own = OmegaConf.to_container(es.options, resolve=True) if es.options else {}
    with _named("es", {key: f"es.options.{key}" for key in own}):
        try:
            return make_strategy(es.name, layout.num_params, options, **own)
        except TypeError as err:  # an option the strategy does not take
            raise ValueError(f"options={own!r}: {err}") from err


# -- checks and their messages ------------------------------------------------------------------
def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _at_least(key: str, value: int, minimum: int) -> None:
    _require(value >= minimum, f"{key}={value!r} must be >= {minimum}")


def _positive_or_none(key: str, value: float | None) -> None:
    _require(value is None or value > 0, f"{key}={value!r} must be > 0 (or null for no limit)")


def _one_of(key: str, value: Any, choices: tuple[str, ...]) -> None:
    _require(value in choices, f"{key}={value!r}; expected one of {list(choices)}")


_LEADING_NAME = re.compile(r"([A-Za-z_]\w*)(?=[=:])")


@contextmanager
def _named(section: str, keys: Mapping[str, str] | None = None) -> Iterator[None]:
    """Name a constructor's ``ValueError`` by the config key of the value it is about:
    ``population_size=7 must be even`` becomes ``es.population_size=7 must be even``
    (``keys`` maps an argument name to a key outside ``section``)."""
    try:
        yield
    except ValueError as err:
        message = str(err)
        match = _LEADING_NAME.match(message)
        if match is None:
            raise ValueError(f"{section}: {message}") from err
        name = match.group(1)
        key = (keys or {}).get(name, f"{section}.{name}")
        raise ValueError(key + message[match.end() :]) from err
