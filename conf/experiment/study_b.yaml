# @package _global_
# Study B, the seed paper's comparison (issue #21): free, symmetric, small and tall legs, and the
# original body, 3 seeds each (30-32: no recipe was chosen on them), one recipe for every group,
# each run to a confirmed solve or the cap:
#   python -m morph_rl.study study_b --jobs 2 --publish results/study_b
#   (the 15 runs: the grid's morphology=fixed points keep augmentation=free only, since an
#    augmentation of a body that never changes only scales every reward by one constant)
#   (= bash scripts/run_study.sh B ...; two runs at a time, one core each, then 100 test episodes
#    of each run's best_eval genome and the report; the same command continues from the
#    checkpoints, also on another machine from the published ones)
# The recipe: preset=ars_linear if it solves on at least 2 of its 3 confirmation seeds
# (experiment=solve_confirm, issue #20), else preset=ha2019. It did: seeds 21 and 22 solved at
# 6.76M and 4.90M env steps, seed 20 had not by 6.76M (results/learning_speed/ars_linear/), so
# the median is 6.76M whatever seed 20 does. The cap: 60M env steps, or 2.5x that median if
# smaller: 2.5 x 6.76M = 16.9M.
# The 8M-step pilot of 2026-12-12 (2 seeds, PEPG at Ha's values, population 128) is in
# results/study_b_pilot_8M/.
defaults:
  - override /preset: ars_linear
  - override /evaluator: serial
experiment_name: study_b
generations: 100000
max_env_steps: 16900000     # 2.5x the recipe's median env steps to a solve (above)
stop_when_solved: true
tags: [study_b]
eval:
  every: 10
  episodes: 16
  solved_check_margin: 0.0  # the plain check it ran on (the preset's margin of 2 came after it)
hydra:
  sweeper:
    params:
      morphology: legs,fixed
      augmentation: free,symmetric,small,tall
      seed: 30,31,32
