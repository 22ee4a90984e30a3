# @package _global_
# The seed paper's comparison: the four augmentations, each over seeds, as one multirun:
#   python train.py -m experiment=paper
# (budget: `generations` and `time_limit_minutes` per run; runs go to outputs/multirun/paper/...)
experiment_name: paper
generations: 3000
time_limit_minutes: null
tags: [paper]
eval:
  every: 25
  episodes: 16
hydra:
  sweeper:
    params:
      augmentation: free,symmetric,small,tall
      seed: 0,1,2
