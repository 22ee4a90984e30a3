# @package _global_
# Study B, the seed paper's comparison: free, symmetric, small and tall legs, 2 seeds each, on
# the same budget of env steps per run:
#   bash scripts/run_study.sh B     (= python -m morph_rl.study study_b: two runs at a time, one
#                                     core each, then 100-episode evaluations and the report)
#   python train.py -m experiment=study_b   (the 8 runs one after the other, no report)
experiment_name: study_b
generations: 100000
max_env_steps: 8000000       # the budget of each run (about 200 generations; 8 runs, 2 at a time: ~2 h here)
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
