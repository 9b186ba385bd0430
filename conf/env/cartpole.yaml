# Cart-pole swing-up (Doya 2000; Barto, Sutton and Anderson 1983's plant). Every key is
# documented in docs/config.md (the plant: docs/plants.md); "assumption" marks a value no source gives.
_target_: torch_ctrl.systems.cartpole.CartPole
cart_mass: 1.0        # m_c, kg (Barto et al. 1983)
pole_mass: 0.1        # m_p, kg (Barto et al. 1983)
half_length: 0.5      # l, m: hinge to the pole's centre of mass (Barto et al. 1983)
gravity: 9.8          # g, m/s^2
u_max: 10.0           # force bound, N (Barto et al. 1983: bang-bang +-10 N)
track: 2.4            # |x| that ends a trial, m (Barto et al. 1983)
v_max: 3.0            # v range of the approximators, m/s (assumption)
omega_max: 8.0        # omega range of the approximators, rad/s (assumption: sqrt(3 g / l) = 7.7
                      # is the rate of a pole falling from upright to hanging)
dt: 0.02              # learner/controller step, s (Barto et al. 1983)
substeps: 1           # Runge-Kutta 4 substeps of the plant per controller step
trial_time: 20.0      # s (Doya 2000)
over_rotation: 15.707963267948966  # 5 pi: |theta| (unwrapped) that also ends a trial (the
                      # pendulum's rule, thesis 5.1: without it the learners spin the pole)
start: fixed          # fixed: hanging at rest, x = 0; random: theta uniform in [-pi, pi)
penalty_time: 1.0     # s of penalty_reward after leaving the track, then the trial ends
                      # (0: a one-off terminal reward penalty_reward); assumption
penalty_reward: -3.0  # assumption (measured: docs/results/cartpole.md); null: derived from the reward
track_cost: 0.0       # r = cos(theta) - track_cost (x / track)^2 (assumption; docs/results/cartpole.md)
up_angle: 0.7853981633974483       # pi / 4: |theta| counted as "up" in t_up (issue 19)
success_time: 10.0    # a trial succeeds when t_up > success_time (issue 19)
grids:                # this plant's NRBF centres per dimension (approximator=nrbf, model=nrbf | affine)
  value: [7, 7, 15, 15]      # (x, v, theta, omega): docs/plants.md, "the grid"
  full_model: [5, 5, 9, 9, 3]  # (x, v, theta, omega, u)
  affine_model: [3, 3, 7, 5]   # the drift and gain vary smoothly
