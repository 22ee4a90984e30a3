# The MuJoCo robots' flat floor (Hopper, Walker2d), 1000 steps.
terrain: flat
max_episode_steps: null
