# @package _global_
# Tiny and fast, end to end (training, eval, checkpoint, wandb offline, video):
#   python train.py experiment=smoke augmentation=symmetric
experiment_name: smoke
generations: 4
tags: [smoke]
es:
  population_size: 16
env:
  max_episode_steps: 100
evaluator:
  num_slots: 16
eval:
  every: 2
  episodes: 4
media:
  video_max_steps: 100
