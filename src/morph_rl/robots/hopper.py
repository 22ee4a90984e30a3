"""gymnasium's MuJoCo ``Hopper-v5`` with evolvable limbs: the length and radius of its thigh, leg
and foot, each within ±50 % of stock (:mod:`morph_rl.robots.planar_legs` builds the model).

One leg, so ``symmetric`` makes no sense here; ``small`` reads the limbs' volume and ``tall`` the
leg's height (hip to sole standing straight: thigh + leg + the larger of the leg's and the foot's
radius, stock 1.01 m). Solved: a mean raw return of 3800 (gymnasium's reward threshold).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from morph_rl.morphology import MorphologySpec
from morph_rl.robots.base import BodyStat, Robot, Terrain, register_robot
from morph_rl.robots.planar_legs import Leg, PlanarLegs
from morph_rl.task import RETURN_AS_FITNESS

#: gymnasium's hopper.xml: the thigh 0.45 m long and 0.05 m thick (radius), the leg 0.5 and
#: 0.04, the foot 0.39 and 0.06; the ankle a third of the foot's length from its heel.
PLAN = PlanarLegs(
    legs=(Leg("", ("thigh", "leg", "foot")),),
    stock={
        "thigh_length": 0.45,
        "thigh_radius": 0.05,
        "leg_length": 0.5,
        "leg_radius": 0.04,
        "foot_length": 0.39,
        "foot_radius": 0.06,
    },
    heel=1.0 / 3.0,
)
QUANTITIES = PLAN.quantities
STOCK_LIMB_VOLUME = float(PLAN.limb_volume(QUANTITIES))


def hopper_stats(body: Mapping[str, Any]) -> dict[str, Any]:
    """Limb volume (litres, and % of stock) and the leg's height (m) of a full hopper body."""
    volume = PLAN.limb_volume(body)
    return {
        "limb_volume": volume,
        "limb_volume_pct": 100.0 * volume / STOCK_LIMB_VOLUME,
        "leg_height": PLAN.leg_heights(body)[0],
    }


def draw_body(ax, body, title=None, **kwargs):
    """One hopper body to scale (m): see :meth:`PlanarLegs.draw`."""
    full = {**QUANTITIES, **{k: v for k, v in body.items() if k in QUANTITIES}}
    stats = hopper_stats(full)
    annotation = (
        f"limb volume {float(stats['limb_volume_pct']):.0f} % · "
        f"leg height {float(stats['leg_height']):.2f} m",
    )
    return PLAN.draw(ax, full, title, annotation=annotation, **kwargs)


def body_extent(body):
    return PLAN.extent({**QUANTITIES, **{k: v for k, v in body.items() if k in QUANTITIES}})


HOPPER = register_robot(
    Robot(
        name="hopper",
        title="Hopper (MuJoCo)",
        quantities=QUANTITIES,
        units=dict.fromkeys(QUANTITIES, "m"),
        specs=(
            PLAN.spec("limbs", robot="hopper"),
            MorphologySpec("fixed", (), robot="hopper"),
        ),
        default_morphology="limbs",
        terrains={
            "flat": Terrain(
                env_id="morph_rl/EvolvableHopper-v5",
                entry_point="morph_rl.envs.mujoco_bodies:EvolvableHopper",
                max_episode_steps=1000,
                stock_id="Hopper-v5",
            )
        },
        obs_dim=11,
        action_dim=3,
        solved_return=3800.0,
        fitness_rule=RETURN_AS_FITNESS,
        fall_is_penalty=False,
        stats=hopper_stats,
        stat_labels=(
            BodyStat("limb_volume_pct", "limb volume (% of stock)"),
            BodyStat("limb_volume", "limb volume (L; kg at 1000 kg/m³)", ".2f"),
            BodyStat("leg_height", "leg height (m)", ".3f"),
        ),
        augmentation_stats={"small": "limb_volume", "tall": "leg_height"},
        return_levels=(1000.0, 2000.0, 3000.0),
        population_env="morph_rl.envs.gym_population:make_gym_population_env",
        draw_body=draw_body,
        body_extent=body_extent,
        draw_margins=(0.45, 0.45, 0.08, 0.05),
        scale_bar=(0.2, "m"),
        video_mode="mujoco",
        edit_model=PLAN.edit_model_spec,
    )
)
