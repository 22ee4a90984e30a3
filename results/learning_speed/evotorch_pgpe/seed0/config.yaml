seed: 0
experiment_name: evotorch_pgpe
preset_name: evotorch_pgpe
tags:
- evotorch
max_env_steps: 30000000
stop_when_solved: true
augmentation:
  name: free
env:
  terrain: bipedal
  max_episode_steps: null
morphology:
  name: fixed
  evolve: policy
policy:
  hidden:
  - 40
  - 40
  activation: tanh
  output_activation: tanh
es:
  name: evotorch_pgpe
  population_size: 128
  rank_fitness: true
  antithetic: true
  weight_decay: 0.0
  policy:
    learning_rate: 0.01
    sigma_init: 0.1
    optimizer: adam
  options:
    library: evotorch 0.6.1
    problem: gymne
    num_actors: 2
    stdev_learning_rate: 0.1
    stdev_max_change: 0.2
    ranking_method: centered
    center_init: zeros
evaluator:
  backend: local
  num_workers: 2
  episodes_per_member: 1
shaping:
  fall_penalty: null
  solved_bonus: 0.0
eval:
  every: 10
  episodes: 16
  seed: 20190101
  best_ever: false
  solved_check_episodes: 100
