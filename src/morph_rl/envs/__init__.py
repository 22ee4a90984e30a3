"""Environments: the body-parameterized walker (gymnasium) and its TorchRL population env."""

from __future__ import annotations

import gymnasium

from morph_rl.envs.walker import EvolvableBipedalWalker

ENV_IDS = {
    "bipedal": "morph_rl/EvolvableBipedalWalker-v0",
    "hardcore": "morph_rl/EvolvableBipedalWalkerHardcore-v0",
}
#: The stock episode limits of BipedalWalker-v3 and BipedalWalkerHardcore-v3.
MAX_EPISODE_STEPS = {"bipedal": 1600, "hardcore": 2000}
#: Both walkers count as solved at a mean raw return of 300 (gymnasium's reward threshold).
SOLVED_RETURN = 300.0


def _register() -> None:
    for terrain, env_id in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="morph_rl.envs.walker:EvolvableBipedalWalker",
            kwargs={"hardcore": terrain == "hardcore"},
            max_episode_steps=MAX_EPISODE_STEPS[terrain],
            reward_threshold=SOLVED_RETURN,
        )


_register()

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "SOLVED_RETURN", "EvolvableBipedalWalker"]
