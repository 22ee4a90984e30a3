# @package _global_
# MuJoCo Hopper-v5 with evolvable limbs (morph_rl.robots.hopper): the length and radius of the
# thigh, leg and foot, each within +-50 % of stock. 11 observations, 3 actuators, 1000 steps,
# solved at 3800 (gymnasium's reward threshold).
#   python train.py robot=hopper                      (free limbs)
#   python train.py robot=hopper morphology=fixed     (the stock body)
#   python train.py robot=hopper augmentation=small   (small | tall; symmetric needs two legs)
defaults:
  - override /env: flat
  - override /morphology: limbs
robot:
  name: hopper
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
