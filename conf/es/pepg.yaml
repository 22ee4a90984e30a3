# PEPG as the reference (estool) implements it, with the values David Ha trained with.
name: pepg
population_size: 192   # Ha: 96 workers x 2 (antithetic pairs)
weight_decay: 0.005    # L2 penalty on the sampled genomes, added to the centred ranks
rank_fitness: true     # centred ranks in [-0.5, 0.5]
antithetic: true       # mu + eps and mu - eps, sharing the episode seeds
policy:                # the policy weights' distribution and optimizer
  sigma_init: 0.10
  learning_rate: 0.01  # Adam on mu, beta1 0.99 as the reference
  learning_rate_decay: 1.0
  learning_rate_limit: 0.001
  sigma_alpha: 0.20    # sigma's own step size
  sigma_decay: 0.9995  # applied where sigma > sigma_limit
  sigma_limit: 0.02
  sigma_max_change: 0.2  # sigma moves at most 20 % a generation
  optimizer: adam
  beta1: 0.99
  beta2: 0.999
  momentum: 0.9
body:                  # the body genes: their own group, equal to the policy's unless overridden
  sigma_init: ${es.policy.sigma_init}
  learning_rate: ${es.policy.learning_rate}
  learning_rate_decay: ${es.policy.learning_rate_decay}
  learning_rate_limit: ${es.policy.learning_rate_limit}
  sigma_alpha: ${es.policy.sigma_alpha}
  sigma_decay: ${es.policy.sigma_decay}
  sigma_limit: ${es.policy.sigma_limit}
  sigma_max_change: ${es.policy.sigma_max_change}
  optimizer: ${es.policy.optimizer}
  beta1: ${es.policy.beta1}
  beta2: ${es.policy.beta2}
  momentum: ${es.policy.momentum}
options: {}
