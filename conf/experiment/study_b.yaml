# @package _global_
# Study B, the seed paper's comparison: free, symmetric, small and tall legs, 2 seeds each, on
# the same budget per run:
#   bash scripts/run_study.sh B          (the 8 runs, then the report)
#   python train.py -m experiment=study_b
experiment_name: study_b
generations: 100000
time_limit_minutes: 30       # the budget of each run (8 runs: 4 hours on 2 cores)
tags: [study_b]
es:
  population_size: 128
eval:
  every: 10
  episodes: 16
hydra:
  sweeper:
    params:
      augmentation: free,symmetric,small,tall
      seed: 0,1
