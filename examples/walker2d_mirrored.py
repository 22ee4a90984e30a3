"""A robot of your own: Walker2d whose two legs evolve as one (left = right), 6 sizes."""

from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv

from morph_rl.envs.mujoco_bodies import EvolvableMujocoEnv
from morph_rl.morphology import MorphologySpec, relative_spec
from morph_rl.robots import BodyStat, Robot, Terrain, get_robot, register_robot
from morph_rl.robots.walker2d import PLAN as TWO_LEGS

WALKER2D = get_robot("walker2d")
QUANTITIES = dict(TWO_LEGS.stock)  # thigh_length 0.45, thigh_radius 0.05, ... foot_radius 0.06


def both_legs(body):
    """The 12 sizes Walker2d builds from: each of the 6 for the right and the left leg."""
    return {f"{side}_{name}": body[name] for side in ("right", "left") for name in QUANTITIES}


def stats(body):
    volume = TWO_LEGS.limb_volume(both_legs(body))
    return {"limb_volume": volume, "leg_height": TWO_LEGS.leg_heights(both_legs(body))[0]}


# the body's env: Walker2d-v5 whose model is rebuilt from the body at every reset
class EvolvableMirroredWalker2d(EvolvableMujocoEnv, Walker2dEnv):
    robot_name = "walker2d_mirrored"


ROBOT = register_robot(
    Robot(
        name="walker2d_mirrored",
        title="Walker2d, mirrored legs",
        quantities=QUANTITIES,
        units=dict.fromkeys(QUANTITIES, "m"),
        specs=(
            relative_spec("limbs", QUANTITIES, fraction=0.5, robot="walker2d_mirrored"),
            MorphologySpec("fixed", (), robot="walker2d_mirrored"),
        ),
        default_morphology="limbs",
        terrains={
            "flat": Terrain(
                env_id="my_project/MirroredWalker2d-v5",
                entry_point=f"{__name__}:EvolvableMirroredWalker2d",
                max_episode_steps=1000,
                stock_id="Walker2d-v5",
            )
        },
        obs_dim=WALKER2D.obs_dim,
        action_dim=WALKER2D.action_dim,
        solved_return=None,
        fitness_rule=WALKER2D.fitness_rule,
        fall_is_penalty=False,
        stats=stats,
        stat_labels=(
            BodyStat("limb_volume", "limb volume (L)", ".2f"),
            BodyStat("leg_height", "leg height (m)", ".3f"),
        ),
        augmentation_stats={"small": "limb_volume", "tall": "leg_height"},  # no symmetric
        return_levels=WALKER2D.return_levels,
        population_env=WALKER2D.population_env,  # the generic population env of gymnasium envs
        draw_body=lambda ax, body, title=None, **kw: WALKER2D.draw_body(
            ax, both_legs({**QUANTITIES, **body}), title, **kw
        ),
        body_extent=lambda body: WALKER2D.body_extent(both_legs({**QUANTITIES, **body})),
        draw_margins=WALKER2D.draw_margins,
        scale_bar=WALKER2D.scale_bar,
        video_mode="mujoco",
        edit_model=lambda spec, body: TWO_LEGS.edit_model_spec(spec, both_legs(body)),
    )
)
