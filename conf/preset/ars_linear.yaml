# @package _global_
# The solving preset (issue #20): ARS V2-t (Mania, Guy and Recht 2018) over a linear policy and
# the body genes: 32 antithetic directions, the top 16 kept, step 0.02, noise 0.03, one episode
# per member, the observation normalization of ARS V2. Screened on seeds 10 and 11 against the
# fast preset with and without a refinement phase (results/learning_speed/solve_screen/).
# The walker trains on the fast preset's fitness rule (no fall penalty, the solved bonus, a charge
# on |action|); the scores are the stock reward on the test seeds.
#   python train.py preset=ars_linear
defaults:
  - override /es: ars
  - override /policy: linear
preset_name: ars_linear
es:
  population_size: 64
  options:
    step_size: 0.02
    noise: 0.03
    top_directions: ${floordiv:${es.population_size},4}   # the top half of the directions: 16
evaluator:
  episodes_per_member: 1
# a run stops only once its genome's 100 check episodes clear 300 by two standard errors of
# their mean: under the plain check 4 of 17 solved runs scored below 300 on the test episodes;
# with the margin 7 of 7 on new seeds cleared it (results/learning_speed/ars_linear_margin2*/)
eval:
  solved_check_margin: 2.0
# the training fitness rule of this recipe is the walker's (tuned on it): any other robot trains
# on its own rule (its registry entry's fitness_rule); `shaping.<key>=...` still overrides
preset_shaping:
  bipedal_walker:
    fall_penalty: 0.0
    solved_bonus: 100.0
    action_cost: 0.028
