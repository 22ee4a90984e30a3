# No evolvable body: the stock walker (or morphology.fixed_body), policy-only baselines.
name: fixed
evolve: policy
