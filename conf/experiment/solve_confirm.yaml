# @package _global_
# The solving preset on seeds it was not chosen on (issue #20): preset=ars_linear with free legs
# and with the original body, each run to a confirmed solve or 36M env steps (the issue's
# ceiling for any seed; the target is a median of at most 25M):
#   python -m morph_rl.study solve_confirm morphology=legs seed=23,24,25,26 --jobs 2 --publish results/learning_speed/ars_linear_margin2
#   python -m morph_rl.study solve_confirm morphology=fixed --jobs 2 --publish results/learning_speed/ars_linear_margin2_fixed
# (serial runs, one core each, then 100 test episodes of each run's best_eval genome and the
# report with its learning_speed.md table). Seeds 23-25 (and 26, free legs) confirm the preset
# as it is, with its solved-check margin of 2; the first confirmation (seeds 20-22,
# results/learning_speed/ars_linear/) ran before the margin, on the plain check:
#   python -m morph_rl.study solve_confirm morphology=legs seed=20,21,22 eval.solved_check_margin=0 --jobs 2 --publish results/learning_speed/ars_linear
defaults:
  - override /preset: ars_linear
  - override /evaluator: serial
experiment_name: solve_confirm
generations: 100000
max_env_steps: 36000000
stop_when_solved: true
tags: [learning_speed, solve_confirm]
eval:
  every: 10
  episodes: 16
media:
  video: false
hydra:
  sweeper:
    params:
      morphology: legs,fixed
      seed: 23,24,25
