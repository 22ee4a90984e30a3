# OpenAI-ES (estool's OpenES): one scalar sigma for the whole genome.
name: openes
population_size: 192
weight_decay: 0.005
rank_fitness: true
antithetic: true
options:
  sigma_init: 0.1
  sigma_decay: 0.999
  sigma_limit: 0.01
  learning_rate: 0.01
  learning_rate_decay: 0.9999
  learning_rate_limit: 0.001
