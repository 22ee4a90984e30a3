# @package _global_
# Study A, learning to walk: free evolution of the 8 leg sizes next to the original body
# (morphology=fixed), same seed and budget:
#   bash scripts/run_study.sh A     (= python -m morph_rl.study study_a: both runs side by side,
#                                     one core each, then 100-episode evaluations and the report)
#   python train.py -m experiment=study_a   (the same runs one after the other, no report)
experiment_name: study_a
generations: 100000
max_env_steps: 60000000      # the budget of each run (at least 2 h on one core of this machine)
stop_when_solved: true       # stop once an eval >= 300 holds over 100 episodes (eval.solved_check_episodes)
tags: [study_a]
es:
  population_size: 128
eval:
  every: 10
  episodes: 16
hydra:
  sweeper:
    params:
      morphology: legs,fixed
