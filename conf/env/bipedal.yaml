# BipedalWalker's normal terrain, 1600 steps.
terrain: bipedal
max_episode_steps: null
