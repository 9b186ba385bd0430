# Presets of env=gym (torch_ctrl.systems.gym.GymPlant), one per Gymnasium id; a key given on
# the command line (env.state=..., env.state_low=...) wins over its preset. Keys (docs/gym.md):
#   state: the learner's state from the (flattened) observation, one entry per dimension:
#          {obs: k} (entry k) or {cos: k, sin: l} (the angle atan2(obs[l], obs[k]), periodic);
#          absent: the observation itself
#   state_low, state_high: the region the approximators cover (absent: the observation space's
#          bounds, which must then be finite; an angle spans [-pi, pi))
#   dt: the step in s (absent: env.unwrapped.dt, else 1 / metadata render_fps)
#   success_return: the return that counts as a successful trial (benchmarks/gym_vs_sac.py's
#          first threshold)
#   model: the learned model that works here (named in the model=known error: no f to use)
#   design: a design model (module.Class: f, reward, goal_state in this state) for init=lqr only;
#          the learner still learns its own model (docs/gym.md, "The LQR start")
Pendulum-v1:                       # obs (cos theta, sin theta, omega); theta = 0 upright
  state: [{cos: 0, sin: 1}, {obs: 2}]   # (theta, omega); region [-pi, pi) x [-8, 8] (obs space)
  success_return: -200.0
  model: affine
MountainCarContinuous-v0:          # obs (position, velocity), a finite box
  dt: 0.05                         # assumption: the environment has no time step (render_fps
                                   # 30 is a display rate); 0.05 s makes 999 steps 50 s
  success_return: 90.0
  model: affine
dm_control/cartpole-swingup-v0:    # obs position (x, cos, sin), velocity (v, omega); dt 0.01 s
  state: [{obs: 0}, {cos: 1, sin: 2}, {obs: 3}, {obs: 4}]   # (x, theta, v, omega)
  state_low: [-2.0, -3.141592653589793, -5.0, -15.0]        # measured: |x| < 1.91, |v| < 3.9,
  state_high: [2.0, 3.141592653589793, 5.0, 15.0]           # |omega| < 13 under bang-bang pushes
  success_return: 800.0
  model: affine
  design: torch_ctrl.systems.dmc_cartpole.DMCCartPoleDesign  # cartpole.xml in closed form
dm_control/pendulum-swingup-v0:    # obs orientation (cos, sin), velocity (omega); dt 0.02 s
  state: [{cos: 0, sin: 1}, {obs: 2}]   # (theta, omega)
  state_low: [-3.141592653589793, -10.0]  # measured: |omega| < 9.2 under bang-bang pushes
  state_high: [3.141592653589793, 10.0]
  success_return: 800.0
  model: affine
