# @package _global_
# Study C, beyond the walker: MuJoCo Hopper-v5 with free limbs (the length and radius of the
# thigh, leg and foot, +-50 %) next to the original body (morphology=fixed), 3 seeds each:
#   python -m morph_rl.study study_c --publish results/study_c
#       (two runs at a time, one core each, then 100-episode evaluations of each run's best
#        genome on the test seeds, the report with the bodies drawn to scale and a video)
#   python train.py -m experiment=study_c   (the 6 runs one after the other, no report)
# Walker2d instead: python -m morph_rl.study study_c robot=walker2d stop_when_solved=false
#
# The budget: 20M env steps per run, the same for both arms. Its cost is not measured yet:
# results/benchmarks/mujoco.md measured the population env at 0.63-0.70k Hopper steps/s on one
# niced core while two training runs held both cores, which would make a run 8-9 h; an idle
# core is faster by an unmeasured factor. Hopper episodes last 1000 steps once the
# hopper stays up, so 20M steps are about 160 full-length generations of 128 members. A run stops
# earlier once solved (stop_when_solved): an evaluation of its top genome at or above 3800
# (gymnasium's reward threshold for Hopper-v5) confirmed over 100 check episodes.
# PEPG with Ha's values, as studies A and B, on the raw observations; the training fitness is the
# plain return (conf/robot/hopper.yaml: no fall penalty to replace, no solved bonus).
defaults:
  - override /robot: hopper
experiment_name: study_c
generations: 100000
max_env_steps: 20000000      # the budget of each run (see above)
stop_when_solved: true       # Hopper-v5 has a solved score (3800); Walker2d-v5 has none
tags: [study_c]
es:
  population_size: 128
eval:
  every: 10
  episodes: 16
hydra:
  sweeper:
    params:
      morphology: limbs,fixed
      seed: 0,1,2
