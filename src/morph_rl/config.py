"""The schema of ``conf/``: structured configs, and loading the config a run was started with.

Hydra merges the YAML files of ``conf/`` into :class:`TrainConfig`, so a wrong type or an unknown
key fails at composition with a message naming it. What types cannot check (names that must be
registered, sizes that must be positive, an even population with antithetic sampling, body
bounds) is checked where the config becomes the run's objects: :mod:`morph_rl.composition`.

Defaults that belong to a library object are read from it, never written again here: the
parameter groups' hyper-parameters are :class:`~morph_rl.es.ParamGroup`'s (David Ha's values),
the shared strategy settings :class:`~morph_rl.es.StrategyOptions`', the fitness rule
:class:`~morph_rl.task.FitnessRule`'s.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from morph_rl.es.base import StrategyOptions
from morph_rl.es.pepg import ParamGroup
from morph_rl.robots.base import DEFAULT_ROBOT
from morph_rl.run_files import CONFIG
from morph_rl.task import FitnessRule

_GROUP = ParamGroup("defaults", 0, 1)  # Ha's hyper-parameters of a parameter group
_OPTIONS = StrategyOptions(population_size=192)  # Ha: 96 workers x 2 (antithetic pairs)
_FITNESS = FitnessRule()


@dataclass
class RobotConfig:
    name: str = DEFAULT_ROBOT  # a registered robot (conf/robot/<name>.yaml, or yours)
    module: str | None = None  # module to import first, where a user registered their own


@dataclass
class AugmentationConfig:
    name: str = "free"  # a registered augmentation: free | symmetric | small | tall | yours
    params: dict[str, Any] = field(default_factory=dict)  # keyword arguments of its function
    min_factor: float | None = 0.0  # clip negative factors (None: keep them, as the reference)
    fall_penalty: str = "unscaled"  # unscaled (the reference) | scaled
    module: str | None = None  # module to import first, where a user registered their own


@dataclass
class EnvConfig:
    terrain: str | None = None  # one of the robot's terrains (None: its first)
    max_episode_steps: int | None = None  # None: the terrain's stock limit


@dataclass
class MorphologyConfig:
    name: str | None = None  # one of the robot's morphology specs (None: its default)
    mapping: str = "tanh"  # tanh (bounded, the reference) | lognormal (clipped exp)
    evolve: str = "joint"  # joint (weights + body) | policy (fixed body) | body (fixed weights)
    bounds: dict[str, list[float]] = field(default_factory=dict)  # name -> [low, high], its units
    fixed_body: dict[str, float] = field(default_factory=dict)  # body when it does not evolve
    policy_from: str | None = None  # run dir whose mean weights are kept with evolve=body


@dataclass
class PolicyConfig:
    hidden: list[int] = field(default_factory=lambda: [40, 40])
    activation: str = "tanh"
    output_activation: str = "tanh"
    body_conditioned: bool = False  # append the normalized body to the observation
    obs_norm: bool = False  # normalize the inputs by their running mean and std (OpenAI ES, ARS)


@dataclass
class ParamGroupConfig:
    """A parameter group's hyper-parameters (``es.policy``, ``es.body``): see ParamGroup."""

    sigma_init: float = _GROUP.sigma_init
    learning_rate: float = _GROUP.learning_rate
    learning_rate_decay: float = _GROUP.learning_rate_decay
    learning_rate_limit: float = _GROUP.learning_rate_limit
    sigma_alpha: float = _GROUP.sigma_alpha
    sigma_decay: float = _GROUP.sigma_decay
    sigma_limit: float = _GROUP.sigma_limit
    sigma_max_change: float = _GROUP.sigma_max_change
    optimizer: str = _GROUP.optimizer  # adam | sgd
    beta1: float = _GROUP.beta1
    beta2: float = _GROUP.beta2
    momentum: float = _GROUP.momentum


@dataclass
class ESConfig:
    name: str = "pepg"  # a registered strategy: pepg | openes | cmaes | ars | yours
    module: str | None = None  # module to import first, where a user registered their own
    population_size: int = _OPTIONS.population_size
    weight_decay: float = _OPTIONS.weight_decay
    rank_fitness: bool = _OPTIONS.rank_fitness
    antithetic: bool = _OPTIONS.antithetic
    policy: ParamGroupConfig = field(default_factory=ParamGroupConfig)
    body: ParamGroupConfig = field(default_factory=ParamGroupConfig)
    options: dict[str, Any] = field(default_factory=dict)  # strategy-specific keyword arguments


@dataclass
class EvaluatorConfig:
    backend: str = "local"  # serial | local | ray
    num_workers: int | None = None  # None: all local cores
    num_slots: int = 64  # episodes one worker steps together
    episodes_per_member: int = 1  # fitness = mean over this many episodes (Ha: 16)
    ray_address: str | None = None  # an existing Ray cluster; None starts a local one
    ray_connect_timeout_s: float = 30.0  # give up on an unreachable ray_address after this


def _robot_rule(key: str) -> Any:
    return field(default=f"${{robot_rule:{key}}}")


@dataclass
class ShapingConfig:
    """The training fitness rule (key ``shaping``): see FitnessRule.

    Every key the config does not set is the robot's own (:func:`robot_rule`): the preset's for
    that robot (``preset_shaping.<robot name>``), else the robot's registry entry's
    ``fitness_rule``. So one robot's recipe never leaks into another robot's training, whatever
    a robot's config file leaves out; a value given in a config file or on the command line
    still wins.
    """

    fall_penalty: float | None = _robot_rule("fall_penalty")  # instead of -100 (None: keep -100)
    solved_bonus: float = _robot_rule("solved_bonus")
    solved_threshold: float = _robot_rule("solved_threshold")
    action_cost: float = _robot_rule("action_cost")  # extra fitness cost per unit of |action|
    # training episodes end after this many steps (None: the env's limit); evaluation and the
    # test always run to the env's limit
    max_episode_steps: int | None = _robot_rule("max_episode_steps")
    reward_shift: float = _robot_rule("reward_shift")  # taken from the fitness once per step


#: The keys of ``shaping`` (the fields of FitnessRule).
SHAPING_KEYS = tuple(f.name for f in fields(FitnessRule))


def robot_rule(key: str, *, _root_: DictConfig) -> Any:
    """The default of ``shaping.<key>`` (the ``${robot_rule:<key>}`` resolver): what the preset
    sets for the run's robot (``preset_shaping.<robot.name>.<key>``), else the value of the
    robot's own training fitness rule (:attr:`morph_rl.robots.Robot.fitness_rule`, its
    ``robot.module`` imported first). A robot that is not registered (refused later, by name)
    reads the schema's :class:`FitnessRule` defaults."""
    name, module = _root_.robot.name, _root_.robot.module
    preset = _root_.get("preset_shaping") or {}
    own = preset.get(name) if isinstance(preset, Mapping) else None
    if own is not None and key in own:
        return own[key]
    from morph_rl.robots import get_robot

    try:
        if module:
            importlib.import_module(module)
        rule = get_robot(name, module).fitness_rule
    except (Exception, SystemExit):  # a module that fails to import is refused by name later
        rule = _FITNESS
    return getattr(rule, key)


@dataclass
class RefineConfig:
    """A second phase once the mean genome walks (key ``refine``): see morph_rl.refinement."""

    # switch at the first evaluation whose mean genome scores >= this (raw return, eval seeds);
    # None: one phase
    after_eval: float | None = None
    learning_rate_scale: float = 1.0  # every group's learning rate x this at the switch
    sigma_scale: float = 1.0  # every group's sigma x this at the switch
    body_learning_rate_scale: float | None = None  # the body genes' own (None: the above)
    body_sigma_scale: float | None = None  # the body genes' own (None: sigma_scale)
    episodes_per_member: int | None = None  # from the switch on (None: evaluator's)
    shaping: dict[str, Any] = field(default_factory=dict)  # shaping keys replaced from then on


@dataclass
class EvalConfig:
    every: int = 25  # generations between evaluations of the mean (and best-ever) genome
    episodes: int = 16
    seed: int = 20_190_101  # the fixed evaluation seeds derive from it
    best_ever: bool = True  # also evaluate the best-ever sampled genome
    # with stop_when_solved: an evaluation >= 300 is confirmed over this many episodes of that
    # genome (the check seeds of morph_rl.seeds, never the test seeds) before the run stops;
    # 0: no check
    solved_check_episodes: int = 100
    # the check passes only if its mean less this many standard errors of that mean is still
    # >= the solved score (2: about the lower end of a 95 % interval); 0: the mean decides
    solved_check_margin: float = 0.0


@dataclass
class CheckpointConfig:
    every: int = 1  # a kill loses no finished generation


@dataclass
class WandbConfig:
    enabled: bool = True
    mode: str = "offline"  # offline | online | disabled
    project: str = "morph_rl"
    entity: str | None = None
    group: str | None = None  # None: the sweep directory's name for multiruns


@dataclass
class LoggerConfig:
    csv: bool = True  # metrics.csv beside metrics.jsonl (jsonl is always written)
    progress_bar: bool = True
    wandb: WandbConfig = field(default_factory=WandbConfig)


@dataclass
class MediaConfig:
    every: int = 0  # generations between body pictures and videos (0: only at the end)
    video: bool = True
    video_max_steps: int = 1600


@dataclass
class TrainConfig:
    seed: int = 0
    generations: int = 1000
    experiment_name: str = "default"
    preset_name: str = "default"  # the preset (conf/preset/) that set the training recipe
    # robot name -> the shaping keys the preset sets for that robot (a recipe tuned on the
    # walker names the walker): every other robot trains on its own rule (see ShapingConfig)
    preset_shaping: dict[str, Any] = field(default_factory=dict)
    tags: list[str] = field(default_factory=list)
    resume: str | None = None  # a run directory to continue
    time_limit_minutes: float | None = (
        None  # stop once the run's wall time (over resumes) passes it
    )
    max_env_steps: int | None = None  # stop after the generation that reaches this many env steps
    stop_when_solved: bool = False  # stop once an eval raw return >= the robot's solved score
    robot: RobotConfig = field(default_factory=RobotConfig)
    augmentation: AugmentationConfig = field(default_factory=AugmentationConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    morphology: MorphologyConfig = field(default_factory=MorphologyConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    es: ESConfig = field(default_factory=ESConfig)
    evaluator: EvaluatorConfig = field(default_factory=EvaluatorConfig)
    shaping: ShapingConfig = field(default_factory=ShapingConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    media: MediaConfig = field(default_factory=MediaConfig)


def register_configs() -> None:
    """Register the schema so ``conf/config.yaml`` can extend it (``defaults: [train_schema]``),
    the ``or_else`` resolver (``${or_else:${resume},outputs/...}``) the run directory uses and
    the ``robot_rule`` resolver of the ``shaping`` defaults (:func:`robot_rule`)."""
    ConfigStore.instance().store(name="train_schema", node=TrainConfig)
    if not OmegaConf.has_resolver("or_else"):
        OmegaConf.register_new_resolver("or_else", lambda value, default: value or default)


def floordiv(value: Any, divisor: Any) -> int:
    """``${floordiv:${es.population_size},4}``: a count that follows another one (a preset's ARS
    keeps the top half of its ``population_size / 2`` directions at any population)."""
    for number in (value, divisor):
        if isinstance(number, bool) or not isinstance(number, int):
            raise ValueError(f"floordiv takes ints, got {number!r}")
    if divisor < 1:
        raise ValueError(f"floordiv's divisor must be >= 1, got {divisor!r}")
    return value // divisor


# the shaping defaults and a preset's derived counts resolve wherever a config is read, not only
# where Hydra composes it
for _name, _resolver in (("robot_rule", robot_rule), ("floordiv", floordiv)):
    if not OmegaConf.has_resolver(_name):
        OmegaConf.register_new_resolver(_name, _resolver)


def load_run_config(run_dir: str | Path) -> DictConfig:
    """The resolved config a run was started with (``<run_dir>/config.yaml``) on the schema."""
    path = Path(run_dir) / CONFIG
    if not path.exists():
        raise FileNotFoundError(f"no {CONFIG} in {run_dir}: is it a morph_rl run directory?")
    return OmegaConf.merge(OmegaConf.structured(TrainConfig), OmegaConf.load(path))
