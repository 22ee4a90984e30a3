# The seed's controller: 24 -> 40 -> 40 -> 4, tanh on every layer (2804 weights).
hidden: [40, 40]
activation: tanh
output_activation: tanh
body_conditioned: false  # true: the normalized body is appended to the observation
