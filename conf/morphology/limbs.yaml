# A MuJoCo robot's limbs (Hopper, Walker2d): length and radius of each thigh, leg and foot,
# each within 50 %..150 % of stock.
name: limbs
mapping: tanh   # tanh: bounded | lognormal: exp(gene) clipped to the bounds
evolve: joint   # joint: weights + body | policy: body fixed | body: weights fixed (policy_from)
bounds: {}      # per-parameter [low, high] in m, e.g. {thigh_length: [0.3, 0.6]}
