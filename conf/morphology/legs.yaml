# The reference: width and height of the 4 leg segments, each within 25 %..175 % of stock.
name: legs
mapping: tanh   # tanh: bounded, the reference | lognormal: exp(gene) clipped to the bounds
evolve: joint   # joint: weights + body | policy: body fixed | body: weights fixed (policy_from)
bounds: {}      # per-parameter [low, high] in px, e.g. {leg1_top_h: [20, 60]}
