"""The training recipes of conf/preset/: each composes to the values it promises and trains end
to end at ``debug=tiny``."""

from __future__ import annotations

import pytest

from ..helpers import compose_config, read_rows, run_train


def test_ha2019_is_the_reference_recipe():
    cfg = compose_config("preset=ha2019")
    assert cfg.preset_name == "ha2019"
    assert cfg.es.population_size == 192
    assert cfg.es.policy.learning_rate == 0.01
    assert cfg.es.policy.sigma_init == 0.10
    assert list(cfg.policy.hidden) == [40, 40]
    assert not cfg.policy.obs_norm
    assert cfg.shaping.action_cost == 0.0


def test_fast_changes_only_the_learning_rate_the_observations_and_the_action_charge():
    ha, fast = compose_config("preset=ha2019"), compose_config("preset=fast")
    assert fast.preset_name == "fast"
    assert fast.es.policy.learning_rate == 3 * ha.es.policy.learning_rate
    assert fast.policy.obs_norm and fast.shaping.action_cost == 0.028
    assert fast.es.population_size == 128
    # the body's optimizer follows the policy's learning rate in both (an interpolation)
    assert fast.es.body.learning_rate == fast.es.policy.learning_rate
    assert ha.es.body.learning_rate == ha.es.policy.learning_rate
    assert fast.env == ha.env and fast.augmentation == ha.augmentation


def test_the_learning_speed_experiment_runs_the_fast_preset_serially_to_a_cap():
    cfg = compose_config("experiment=learning_speed")
    assert cfg.preset_name == "fast" and cfg.stop_when_solved
    assert cfg.evaluator.backend == "serial" and cfg.max_env_steps == 20_000_000


def test_ars_linear_is_ars_over_a_linear_policy_on_the_fast_rule():
    cfg, fast = compose_config("preset=ars_linear"), compose_config("preset=fast")
    assert cfg.preset_name == "ars_linear" and cfg.es.name == "ars"
    assert cfg.es.population_size == 64
    assert dict(cfg.es.options) == {"step_size": 0.02, "noise": 0.03, "top_directions": 16}
    assert list(cfg.policy.hidden) == [] and cfg.policy.output_activation == "identity"
    assert cfg.policy.obs_norm and cfg.evaluator.episodes_per_member == 1
    assert cfg.shaping == fast.shaping and cfg.shaping.action_cost == 0.028
    assert cfg.env == fast.env and cfg.morphology == fast.morphology


def test_ars_linear_alone_asks_its_solved_check_for_a_margin_of_two_standard_errors():
    assert compose_config("preset=ars_linear").eval.solved_check_margin == 2.0
    for preset in ("ha2019", "fast"):
        assert compose_config(f"preset={preset}").eval.solved_check_margin == 0.0


@pytest.mark.parametrize("experiment", ["study_b", "solve_screen_ars"])
def test_the_studies_run_before_the_margin_keep_the_plain_check(experiment):
    """Their published runs stopped on the plain check: resuming them must not change it."""
    cfg = compose_config(f"experiment={experiment}")
    assert cfg.preset_name == "ars_linear" and cfg.eval.solved_check_margin == 0.0


@pytest.mark.parametrize(("population", "top"), [(64, 16), (32, 8), (8, 2)])
def test_ars_linear_keeps_the_top_half_of_its_directions_at_any_population(population, top):
    cfg = compose_config("preset=ars_linear", f"es.population_size={population}")
    assert cfg.es.options.top_directions == top == population // 2 // 2


def test_floordiv_refuses_what_is_not_a_count():
    from morph_rl.config import floordiv

    assert floordiv(64, 4) == 16
    for value, divisor in ((True, 4), (64.0, 4), (64, 0)):
        with pytest.raises(ValueError, match="floordiv"):
            floordiv(value, divisor)


def test_the_solve_confirm_experiment_runs_ars_linear_serially_to_the_ceiling():
    from morph_rl.study import study_grid

    cfg = compose_config("experiment=solve_confirm")
    assert cfg.preset_name == "ars_linear" and cfg.stop_when_solved
    assert cfg.evaluator.backend == "serial" and cfg.max_env_steps == 36_000_000
    assert cfg.eval.solved_check_margin == 2.0
    points, _ = study_grid("solve_confirm", ["morphology=legs"])
    assert sorted(p["seed"] for p in points) == ["23", "24", "25"]


@pytest.mark.parametrize("robot", ["hopper", "walker2d"])
@pytest.mark.parametrize("preset", ["ha2019", "fast", "ars_linear"])
def test_a_walker_recipe_keeps_a_mujoco_robot_s_training_fitness(preset, robot):
    """The recipes' shaping (fall penalty 0, +100 above 300, fast's action charge) is the
    walker's: a MuJoCo robot's config comes later and keeps the plain return."""
    cfg, recipe = (
        compose_config(f"robot={robot}", f"preset={preset}"),
        compose_config(f"preset={preset}"),
    )
    shaping = cfg.shaping
    assert shaping == compose_config(f"robot={robot}").shaping
    assert shaping.fall_penalty is None and shaping.solved_bonus == shaping.action_cost == 0.0
    assert cfg.es == recipe.es and cfg.policy == recipe.policy
    assert cfg.env.terrain == "flat" and cfg.morphology.name == "limbs"


@pytest.mark.parametrize("preset", ["fast", "ars_linear"])
def test_a_preset_trains_end_to_end_at_debug_tiny(preset, tmp_path):
    run_train(
        f"preset={preset}",
        "debug=tiny",
        "logger=csv",
        "media.video=false",
        "generations=3",
        f"hydra.run.dir={tmp_path}",
    )
    rows = read_rows(tmp_path)
    assert [r["generation"] for r in rows if "train/fitness_mean" in r] == [1, 2, 3]
    assert (tmp_path / "checkpoints").is_dir() or any(tmp_path.glob("checkpoint*"))


def test_study_b_runs_the_solving_preset_serially_to_a_solve_or_2_5x_its_median():
    cfg = compose_config("experiment=study_b")
    assert cfg.preset_name == "ars_linear" and cfg.stop_when_solved
    assert cfg.evaluator.backend == "serial" and cfg.max_env_steps == 16_900_000


def test_study_c_runs_the_screened_ars_recipe_on_both_hopper_arms():
    """The recipe of results/study_c/recipe_screen/ars_linear (RL-Zoo's Hopper values)."""
    from morph_rl.study import study_grid

    cfg = compose_config("experiment=study_c")
    assert cfg.robot.name == "hopper" and cfg.es.name == "ars" and cfg.es.population_size == 16
    assert dict(cfg.es.options) == {"step_size": 0.01, "noise": 0.025, "top_directions": 4}
    assert list(cfg.policy.hidden) == [] and cfg.policy.obs_norm
    assert cfg.shaping.reward_shift == 1.0 and cfg.max_env_steps == 5_000_000
    points, _ = study_grid("study_c", [])
    assert sorted((p["morphology"], p["seed"]) for p in points) == [
        (m, s) for m in ("fixed", "limbs") for s in ("0", "1", "2")
    ]
