"""The composition root: a composed config checked, and turned into the objects a run uses.

:func:`build_run` is where every value of a :class:`~morph_rl.config.TrainConfig` is checked
before any rollout, each rule once:

* a value that becomes part of an object built here (a parameter group's sigma, an
  augmentation's params, a body's bounds, the strategy's population size) is checked by that
  object's constructor, and its error is named here by the value's config key;
* every other value (budgets, schedules, back-end options, the episode limit) is checked below,
  in :func:`_check_schedule` and :func:`_check_execution`.

Before the values, :func:`check_keys` checks the keys themselves (a key added with ``+`` that
the schema does not have, a key deleted with ``~``), and every float anywhere in the config,
free-form sections included, must be finite.

Every error is a :class:`ConfigError` (a ``ValueError``) of one line that starts with the key and
its value: ``"<key>=<value> must be ...; expected ..."``.
"""

from __future__ import annotations

import copy
import difflib
import itertools
import math
import os
import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, is_dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, ListConfig, OmegaConf

from morph_rl.augmentations import Augmentation
from morph_rl.checkpoint import GenomeChoice, saved_genome
from morph_rl.config import SHAPING_KEYS, TrainConfig, load_run_config
from morph_rl.es import ParamGroup, Strategy, StrategyOptions, make_strategy
from morph_rl.es.registry import strategy_class
from morph_rl.evaluation.backends import check_options as check_evaluator_options
from morph_rl.evaluation.backends import local_cores
from morph_rl.evaluation.rollout import RolloutSpec
from morph_rl.failures import describe_exception, import_user_module
from morph_rl.genome import GenomeLayout
from morph_rl.morphology import BodyParameter, MorphologySpec
from morph_rl.policy import MLPSpec
from morph_rl.refinement import Refinement, make_refinement
from morph_rl.robots import Robot, get_robot
from morph_rl.task import FitnessRule

Config = TrainConfig | DictConfig

#: The choices of keys whose values no library object checks.
WANDB_MODES = ("offline", "online", "disabled")
#: A morphology with more genes than this has its bounds' corners sampled (this many) at set-up.
MAX_CORNERS = 1024
#: The largest ``seed``: torch's generators take seeds below 2**64.
MAX_SEED = 2**64 - 1
#: ``WANDB_MODE`` values wandb reads as another name of a mode.
_WANDB_ALIASES = {"dryrun": "offline", "run": "online"}


class ConfigError(ValueError):
    """A configuration refused before any rollout; the message, one line, starts with the key
    and its value and says what is allowed."""


@dataclass(frozen=True)
class RunParts:
    """The objects a checked config describes.

    Args:
        layout: the genome (policy weights, then body genes) and what of it evolves.
        augmentation: the reward augmentation.
        rollout: what the evaluation workers build and how they score an episode.
        groups: the genome's parameter groups with their hyper-parameters.
        strategy: the evolution strategy, fresh (generation 0).
        refinement: the second phase of a two-phase schedule (``refine``), or ``None``.
    """

    layout: GenomeLayout
    augmentation: Augmentation
    rollout: RolloutSpec
    groups: tuple[ParamGroup, ...]
    strategy: Strategy
    refinement: Refinement | None = None


def build_run(cfg: Config) -> RunParts:
    """Check a training config and build its objects.

    Raises:
        ConfigError: a key or a value is wrong; the message starts with the key and its value.
    """
    try:
        return _build_run(cfg)
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError(" ".join(str(err).split())) from err


def _build_run(cfg: Config) -> RunParts:
    if isinstance(cfg, DictConfig):
        check_keys(cfg)
    _check_finite(cfg)
    robot = run_robot(cfg)
    _check_preset_shaping(cfg)
    _check_schedule(cfg)
    _check_execution(cfg)
    _require(
        not (cfg.stop_when_solved and robot.solved_return is None),
        f"stop_when_solved=True: robot {robot.name!r} has no solved score",
    )
    params = dict(cfg.augmentation.params or {})
    params_keys = {name: f"augmentation.params.{name}" for name in params}
    with _named("augmentation", params_keys):
        augmentation = Augmentation(
            cfg.augmentation.name,
            params,
            cfg.augmentation.min_factor,
            cfg.augmentation.fall_penalty,
            cfg.augmentation.module,
        )
    layout = build_layout(cfg)
    with _named("augmentation", params_keys):
        augmentation.check(robot, probe_bodies(layout))
    groups = tuple(_param_group(cfg, name, part) for name, part in layout.slices.items())
    strategy = _strategy(cfg, layout, groups)
    with _named("shaping"):
        fitness_rule = FitnessRule(**{key: cfg.shaping[key] for key in SHAPING_KEYS})
    refinement = _refinement(cfg, strategy, fitness_rule)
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
    return RunParts(layout, augmentation, rollout, groups, strategy, refinement)


def _refinement(cfg: Config, strategy: Strategy, fitness_rule: FitnessRule) -> Refinement | None:
    """The ``refine`` section's second phase, checked against the strategy (a trial switch on
    a copy: a strategy that cannot rescale, or one global schedule given per-group factors,
    is refused before the run starts)."""
    refinement = make_refinement(
        cfg.refine,
        [g.name for g in strategy.groups],
        cfg.evaluator.episodes_per_member,
        fitness_rule,
    )
    if refinement is not None:
        try:
            copy.deepcopy(strategy).rescale(refinement.factors)
        except (NotImplementedError, ValueError) as err:
            raise ValueError(
                f"refine.after_eval={cfg.refine.after_eval!r}: es.name={cfg.es.name!r} cannot "
                f"refine so: {err}"
            ) from err
    return refinement


def _check_preset_shaping(cfg: Config) -> None:
    """``preset_shaping`` maps robot names to sections of ``shaping`` keys."""
    for name, section in (cfg.preset_shaping or {}).items():
        _require(
            isinstance(section, Mapping),
            f"preset_shaping.{name}={_plain(section)!r}; expected a section of shaping keys",
        )
        for key in section:
            _require(
                key in SHAPING_KEYS,
                f"preset_shaping.{name}.{key}={_plain(section[key])!r} is not a shaping key; "
                f"expected one of {list(SHAPING_KEYS)}",
            )


def run_robot(cfg: Config) -> Robot:
    """The robot of a config (``robot.name``, its ``robot.module`` imported first: a module
    that cannot be imported is refused even where the robot is a built-in one)."""
    module = cfg.robot.module
    if module:
        with _named("robot"):
            import_user_module(module)
    with _named("robot"):
        return get_robot(cfg.robot.name, module)


def probe_bodies(layout: GenomeLayout) -> dict[str, dict[str, float]]:
    """The bodies an augmentation is checked on at set-up (label -> full body): the run's body
    when it does not evolve, else the stock body and the corners of the bounds (all ``2**dim``
    of them up to :data:`MAX_CORNERS`, a fixed sample of them beyond)."""
    spec = layout.morphology
    if layout.body_size == 0:
        genes = layout.fixed_body_genes
        body = spec.genes_to_body(np.asarray(genes)) if genes is not None and spec.dim else None
        return {"the run's fixed body": spec.full_body(body)}
    bodies = {"the stock body": spec.full_body()}
    low, high = spec.low, spec.high
    if 2**spec.dim <= MAX_CORNERS:
        corners = [
            np.array(c, dtype=bool) for c in itertools.product((False, True), repeat=spec.dim)
        ]
    else:
        rng = np.random.default_rng(0)
        corners = list(rng.integers(0, 2, size=(MAX_CORNERS, spec.dim)).astype(bool))
    for upper in corners:
        corner = np.where(upper, high, low)
        label = ", ".join(f"{n}={v:g}" for n, v in zip(spec.names, corner, strict=True))
        bodies[f"the corner of the bounds ({label})"] = spec.full_body(corner)
    return bodies


def build_layout(cfg: Config) -> GenomeLayout:
    """The genome layout of a config: its policy, its body and what of them evolves."""
    robot = run_robot(cfg)
    spec = morphology_spec(cfg.morphology, robot)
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
        try:
            genome, source_layout = load_genome(source, "mean")
        except (OSError, ValueError) as err:
            raise ValueError(f"morphology.policy_from={source!r}: {err}") from err
        fixed_policy = tuple(source_layout.split(genome)[0].tolist())
    with _named("morphology"):
        return GenomeLayout(policy, spec, evolve, fixed_body, fixed_policy)


def morphology_spec(cfg: Any, robot: Robot) -> MorphologySpec:
    """The morphology spec of a ``morphology`` config section of ``robot`` (``name`` null: its
    default), with its bound overrides."""
    with _named("morphology"):
        spec = robot.spec(cfg.name, cfg.mapping)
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
    return MorphologySpec(spec.name, tuple(params), spec.mapping, robot=spec.robot)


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
    _at_least("seed", cfg.seed, 0)
    _require(
        cfg.seed <= MAX_SEED,
        f"seed={cfg.seed!r} must be <= {MAX_SEED} (2**64 - 1, the largest seed of torch's "
        "generators)",
    )
    _at_least("generations", cfg.generations, 1)
    _positive_or_none("time_limit_minutes", cfg.time_limit_minutes)
    _positive_or_none("max_env_steps", cfg.max_env_steps)
    _at_least("eval.every", cfg.eval.every, 1)
    _at_least("eval.episodes", cfg.eval.episodes, 1)
    _at_least("eval.seed", cfg.eval.seed, 0)
    _at_least("eval.solved_check_episodes", cfg.eval.solved_check_episodes, 0)
    _at_least("eval.solved_check_margin", cfg.eval.solved_check_margin, 0)
    _at_least("checkpoint.every", cfg.checkpoint.every, 1)
    _at_least("media.every", cfg.media.every, 0)
    _at_least("media.video_max_steps", cfg.media.video_max_steps, 1)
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
    _require(
        cfg.evaluator.ray_connect_timeout_s > 0,
        f"evaluator.ray_connect_timeout_s={cfg.evaluator.ray_connect_timeout_s!r} must be > 0",
    )


def setting_warnings(cfg: Config, environ: Mapping[str, str] | None = None) -> list[str]:
    """What a run's config asks for that works but makes no sense here, one message each: more
    local workers than cores, a ``WANDB_MODE`` in the environment that ``logger.wandb.mode``
    overrides."""
    environ = os.environ if environ is None else environ
    warnings = []
    ev = cfg.evaluator
    if ev.backend == "local" and ev.num_workers is not None and ev.num_workers > local_cores():
        warnings.append(
            f"evaluator.num_workers={ev.num_workers} is more than the {local_cores()} cores this "
            "process may use: the workers share them (null uses every core)"
        )
    wb, env_mode = cfg.logger.wandb, environ.get("WANDB_MODE")
    if wb.enabled and env_mode and _WANDB_ALIASES.get(env_mode, env_mode) != wb.mode:
        warnings.append(
            f"WANDB_MODE={env_mode} in the environment is overridden by logger.wandb.mode="
            f"{wb.mode!r} (set logger.wandb.mode={_WANDB_ALIASES.get(env_mode, env_mode)} for it)"
        )
    return warnings


# -- keys, and the floats of every section --------------------------------------------------------
@cache
def _schema() -> DictConfig:
    return OmegaConf.structured(TrainConfig)


def _is_section(node: Any) -> bool:
    """A structured section of the schema (its keys are checked); a ``dict`` field is free-form."""
    return isinstance(node, DictConfig) and is_dataclass(OmegaConf.get_type(node))


@cache
def schema_keys() -> tuple[str, ...]:
    """Every key of the schema, dotted (``es.policy.sigma_init``), sections included."""
    keys: list[str] = []

    def walk(node: DictConfig, prefix: str) -> None:
        for name in node:
            key = f"{prefix}{name}"
            keys.append(key)
            child = node._get_node(name)
            if _is_section(child):
                walk(child, f"{key}.")

    walk(_schema(), "")
    return tuple(keys)


@cache
def schema_leaf_keys() -> tuple[str, ...]:
    """The keys of the schema that hold a value (a number, a string, a list or a free-form
    dict), not a section."""
    sections = {k for k in schema_keys() if _is_section(OmegaConf.select(_schema(), k))}
    return tuple(k for k in schema_keys() if k not in sections)


def check_keys(cfg: DictConfig) -> None:
    """Every key of ``cfg`` is one of the schema's, however it was added (``+key=...`` bypasses
    the structured config), and none was deleted (``~key``). The free-form sections
    (``augmentation.params``, ``es.options``, ``morphology.bounds``, ``morphology.fixed_body``)
    take any key.

    Raises:
        ConfigError: the first such key, with a close match for a misspelled one.
    """

    def walk(node: DictConfig, schema: DictConfig, prefix: str) -> None:
        for name in node:
            key = f"{prefix}{name}"
            if name not in schema:
                raise ConfigError(unknown_key_message(key, repr(_plain(node._get_node(name)))))
            if _is_section(schema._get_node(name)):
                child = node._get_node(name)
                if not isinstance(child, DictConfig):
                    raise ConfigError(
                        f"{key}={_plain(child)!r}; expected a section with keys {list(schema[name])}"
                    )
                walk(child, schema._get_node(name), f"{key}.")
        for name in schema:
            if name not in node:
                raise ConfigError(
                    f"{prefix}{name} is missing (deleted with ~{prefix}{name}?); every key of the "
                    "config needs a value"
                )

    walk(cfg, _schema(), "")


def unknown_key_message(key: str, value: str) -> str:
    """``es.sigma_intt=0.1 is not a key of the config; did you mean es.policy.sigma_init?
    (es takes: ...)``: the closest key of the schema, and the keys the section takes."""
    schema, prefix = _schema(), ""
    for part in key.split(".")[:-1]:  # the deepest section of the schema on the key's path
        child = schema._get_node(part) if part in schema else None
        if not _is_section(child):
            break
        schema, prefix = child, f"{prefix}{part}."
    name = key[len(prefix) :]
    siblings = [str(k) for k in schema]
    match = difflib.get_close_matches(name, siblings, n=1, cutoff=0.6)
    candidates = [f"{prefix}{m}" for m in match]
    if not candidates:  # the right name in another section (es.sigma_init -> es.policy.sigma_init)
        leaf = name.rsplit(".", 1)[-1]
        candidates = [
            k
            for k in schema_keys()
            if difflib.get_close_matches(leaf, [k.rsplit(".", 1)[-1]], cutoff=0.8)
        ]
        candidates.sort(key=lambda k: (not k.startswith(prefix), k.count(".")))
    section = f"{prefix[:-1]} takes" if prefix else "the config takes"
    hint = f"did you mean {candidates[0]}? " if candidates else ""
    return f"{key}={value} is not a key of the config; {hint}{section}: {', '.join(siblings)}"


def _plain(node: Any) -> Any:
    if isinstance(node, DictConfig | ListConfig):
        return OmegaConf.to_container(node, resolve=True)
    return node._value() if hasattr(node, "_value") else node


def config_value(cfg: DictConfig, key: str) -> Any:
    """The value at ``key`` as plain Python (containers converted), ``None`` when absent."""
    return _plain(OmegaConf.select(cfg, key))


def _check_finite(cfg: Config) -> None:
    """Every float of the config is finite (``nan`` or ``inf`` is never a setting: ``null``
    means "none" where a key allows it)."""
    node = cfg if isinstance(cfg, DictConfig) else OmegaConf.structured(cfg)

    def walk(value: Any, key: str) -> None:
        if isinstance(value, dict):
            for name, child in value.items():
                walk(child, f"{key}.{name}" if key else str(name))
        elif isinstance(value, list):
            if any(isinstance(v, float) and not math.isfinite(v) for v in value):
                raise ConfigError(f"{key}={value!r}; expected finite numbers")
            for child in value:
                walk(child, key)
        elif isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{key}={value!r}; expected a finite number")

    walk(OmegaConf.to_container(node, resolve=True), "")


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
    module = getattr(es, "module", None)
    if module:
        with _named("es"):
            import_user_module(module)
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
        except (ValueError, ConfigError):
            raise
        except (Exception, SystemExit) as err:
            module = _user_strategy_module(es.name)
            if module is None:  # the project's own: a bug, with its traceback
                raise
            raise ValueError(
                f"name={es.name!r} (module {module}) raised {describe_exception(err)} while "
                "starting"
            ) from err


def _user_strategy_module(name: str) -> str | None:
    """The module of a strategy a user registered (``None`` for the project's own)."""
    module = getattr(strategy_class(name), "__module__", "morph_rl")
    return None if module.split(".")[0] == "morph_rl" else module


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
