# @package _global_
# Shrinks any run to seconds: `python train.py debug=tiny`. The tests compose real configs with it.
generations: 3
es:
  population_size: 8
env:
  max_episode_steps: 60
evaluator:
  num_slots: 8
eval:
  every: 2
  episodes: 2
media:
  video_max_steps: 30
