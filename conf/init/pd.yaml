# PD-shaped start (thesis 7.3): the value weights are fitted so that the greedy command equals the
# lateral PD law on a grid of the bounds (torch_ctrl/ct/shaping.py); every learner starts there.
kind: pd
bandwidth: ${env.loops.lateral.bandwidth}   # the PD design the controller starts as: w, rad/s
damping: ${env.loops.lateral.damping}       # ... and zeta
grid_points: 21       # fit grid per dimension over [-1, 1] (bounds)
value_weight: 1.0e-4  # lam of the fit: keeps V near zero where the command does not fix it
iterations: 30        # Levenberg-Marquardt steps at most (an NRBF converges in a few; an MLP over a 4-D state wants ~100)
model_gain: design    # a learned model=affine's gain b(x) starts as the design model's df/du (design) or at zero (zero)
fit_seed: 0           # the MLP's hidden layers start from this seed for every learner (a seed-free start)
