# @package _global_
# MuJoCo Walker2d-v5 with evolvable limbs (morph_rl.robots.walker2d): the length and radius of the
# thigh, leg and foot of each leg separately (12 sizes), each within +-50 % of stock.
# 17 observations, 6 actuators, 1000 steps; gymnasium gives it no solved score.
#   python train.py robot=walker2d                        (free limbs)
#   python train.py robot=walker2d augmentation=symmetric (left against right)
defaults:
  - override /env: flat
  - override /morphology: limbs
robot:
  name: walker2d
# the training fitness is the plain (augmented) return: a MuJoCo fall has no penalty to replace,
# and the walker's solved bonus (+100 above 300) and action charge (matched to its motor cost)
# do not carry over; this file comes after conf/preset/ in the defaults, so a walker recipe's
# shaping (preset=ha2019, preset=fast) is replaced here
shaping:
  fall_penalty: null
  solved_bonus: 0.0
  action_cost: 0.0
media:
  video_max_steps: 1000
