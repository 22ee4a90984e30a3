# @package _global_
# The learning-speed benchmark (issue #11): the fast preset with free legs and with the original
# body, on seeds the preset was not chosen on, each run to a confirmed solve or the cap:
#   python -m morph_rl.study learning_speed --jobs 2 --publish results/learning_speed/fast
# (two serial runs side by side, one core each, then 100 test episodes of each run's best_eval
# genome and the report with its learning_speed.md table). Ha's recipe on the same task:
#   python -m morph_rl.study learning_speed preset=ha2019 ...
defaults:
  - override /preset: fast
  - override /evaluator: serial
experiment_name: learning_speed
generations: 100000
max_env_steps: 20000000      # the issue's target; a run that has not solved by then is reported unsolved
stop_when_solved: true       # stop once an eval >= 300 holds over the solved check's 100 episodes
tags: [learning_speed]
eval:
  every: 10
  episodes: 16
media:
  video: false
hydra:
  sweeper:
    params:
      morphology: legs,fixed
      seed: 2,3,4
