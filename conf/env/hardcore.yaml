# BipedalWalkerHardcore's terrain (stumps, stairs, pits), 2000 steps.
terrain: hardcore
max_episode_steps: null
