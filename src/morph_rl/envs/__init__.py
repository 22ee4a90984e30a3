"""Environments: the body-parameterized walker (gymnasium), the body-parameterized MuJoCo
robots, and their TorchRL population envs.

Importing this package registers every registered robot's gymnasium ids
(:attr:`morph_rl.robots.Robot.terrains`: ``morph_rl/EvolvableBipedalWalker-v0``,
``morph_rl/EvolvableHopper-v5``, ...); a MuJoCo env loads ``mujoco`` only when made.
"""

from __future__ import annotations

import gymnasium

from morph_rl.envs.walker import EvolvableBipedalWalker
from morph_rl.robots import available_robots, get_robot
from morph_rl.task import ENV_IDS, MAX_EPISODE_STEPS, SOLVED_RETURN


def register_envs() -> None:
    """Register the gymnasium id of every terrain of every registered robot (once)."""
    for name in available_robots():
        robot = get_robot(name)
        for terrain in robot.terrains.values():
            if terrain.env_id in gymnasium.registry:
                continue
            gymnasium.register(
                id=terrain.env_id,
                entry_point=terrain.entry_point,
                kwargs=dict(terrain.kwargs),
                max_episode_steps=terrain.max_episode_steps,
                reward_threshold=robot.solved_return,
            )


register_envs()

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "SOLVED_RETURN",
    "EvolvableBipedalWalker",
    "register_envs",
]
