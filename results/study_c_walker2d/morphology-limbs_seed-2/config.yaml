seed: 2
generations: 100000
experiment_name: study_c
preset_name: default
preset_shaping: {}
tags:
- study_c
resume: null
time_limit_minutes: null
max_env_steps: 5000000
stop_when_solved: false
robot:
  name: walker2d
  module: null
augmentation:
  name: free
  params: {}
  min_factor: 0.0
  fall_penalty: unscaled
  module: null
env:
  terrain: flat
  max_episode_steps: null
morphology:
  name: limbs
  mapping: tanh
  evolve: joint
  bounds: {}
  fixed_body: {}
  policy_from: null
policy:
  hidden: []
  activation: tanh
  output_activation: identity
  body_conditioned: false
  obs_norm: true
es:
  name: ars
  module: null
  population_size: 16
  weight_decay: 0.0
  rank_fitness: false
  antithetic: true
  policy:
    sigma_init: 0.1
    learning_rate: 0.01
    learning_rate_decay: 1.0
    learning_rate_limit: 0.001
    sigma_alpha: 0.2
    sigma_decay: 0.9995
    sigma_limit: 0.02
    sigma_max_change: 0.2
    optimizer: adam
    beta1: 0.99
    beta2: 0.999
    momentum: 0.9
  body:
    sigma_init: 0.1
    learning_rate: 0.01
    learning_rate_decay: 1.0
    learning_rate_limit: 0.001
    sigma_alpha: 0.2
    sigma_decay: 0.9995
    sigma_limit: 0.02
    sigma_max_change: 0.2
    optimizer: adam
    beta1: 0.99
    beta2: 0.999
    momentum: 0.9
  options:
    step_size: 0.01
    noise: 0.025
    top_directions: 4
evaluator:
  backend: serial
  num_workers: 1
  num_slots: 64
  episodes_per_member: 1
  ray_address: null
  ray_connect_timeout_s: 30.0
shaping:
  fall_penalty: null
  solved_bonus: 0.0
  solved_threshold: 300.0
  action_cost: 0.0
  max_episode_steps: null
  reward_shift: 1.0
refine:
  after_eval: null
  learning_rate_scale: 1.0
  sigma_scale: 1.0
  body_learning_rate_scale: null
  body_sigma_scale: null
  episodes_per_member: null
  shaping: {}
eval:
  every: 20
  episodes: 16
  seed: 20190101
  best_ever: true
  solved_check_episodes: 100
  solved_check_margin: 0.0
checkpoint:
  every: 1
logger:
  csv: true
  progress_bar: false
  wandb:
    enabled: true
    mode: offline
    project: morph_rl
    entity: null
    group: null
media:
  every: 0
  video: true
  video_max_steps: 1000
