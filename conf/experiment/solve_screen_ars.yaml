# @package _global_
# Solve, not only walk (issue #20): preset=ars_linear on the screening seeds (10, 11), judged
# beside experiment=solve_screen's fast-preset candidates at equal env steps, each run to a
# confirmed solve or 25M env steps:
#   python -m morph_rl.study solve_screen_ars --jobs 2 --seeds selection --publish results/learning_speed/solve_screen_ars
# (--seeds selection: the best genomes are scored on the selection seeds, never the test seeds)
defaults:
  - override /preset: ars_linear
  - override /evaluator: serial
experiment_name: solve_screen
generations: 100000
max_env_steps: 25000000
stop_when_solved: true
tags: [learning_speed, solve_screen]
eval:
  every: 10
  episodes: 16
  solved_check_margin: 0.0  # the plain check it was screened on (the preset's margin came later)
media:
  video: false
hydra:
  sweeper:
    params:
      seed: 10,11
