# CMA-ES through the `cmaes` package (separable above 1000 parameters).
name: cmaes
population_size: 192
weight_decay: 0.0
rank_fitness: false
antithetic: false
options:
  sigma_init: 0.1
  variant: auto   # auto | full | sep
