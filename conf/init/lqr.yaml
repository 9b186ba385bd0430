# LQR-shaped start (thesis 7.3's proposal generalised to any plant with f, a reward and a
# goal_state; torch_ctrl/classic/lqr.py): the value starts as the discounted LQR value of the plant
# linearised at its goal, V = max(floor, tau_v r* - 1/2 d^T P d); every learner starts there.
kind: lqr
floor: null           # the start's value where the quadratic falls below it; null: 0 (the zero start's)
                      # where the reward at goal_state is positive, else tau_v times the lowest reward
                      # on the region's check states (a reward at most 0, 0 at the goal)
grid_points: 7        # check states per dimension, over the region and over the quadratic's box (a value other than a grid NRBF, e.g. an MLP, is fitted on them; a grid NRBF takes the target at its centres)
iterations: 50        # Levenberg-Marquardt steps at most (an MLP's fit)
fit_seed: 0           # the MLP's hidden layers start from this seed for every learner (a seed-free start)
