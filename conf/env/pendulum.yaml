# Pendulum swing-up, thesis section 5.1. Every key is documented in docs/config.md.
_target_: torch_ctrl.systems.pendulum.Pendulum
mass: 1.0             # m, kg
length: 1.0           # l, m
gravity: 9.8          # g, m/s^2
friction: 0.01        # mu, N m s
u_max: 5.0            # torque bound, N m
omega_max: 3.5       # omega range of the approximators, rad/s (assumption; docs/pendulum.md)
dt: 0.02              # learner/controller step, s
substeps: 1           # Runge-Kutta 4 substeps of the plant per controller step
trial_time: 20.0      # s
start: fixed          # fixed: (pi, 0); random: theta uniform in [-pi, pi), omega = 0
over_rotation: 15.707963267948966  # 5 pi: |theta| (unwrapped) that ends a trial
penalty_time: 1.0     # s of penalty_reward after over-rotation, then the trial ends
penalty_reward: -1.0  # thesis 5.1; null: derived from the reward (docs/plants.md, penalty_reward)
up_angle: 0.7853981633974483       # pi / 4: |theta| counted as "up" in t_up
success_time: 10.0    # a trial succeeds when t_up > success_time
