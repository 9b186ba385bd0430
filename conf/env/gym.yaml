# A Gymnasium environment as the plant (docs/gym.md): env=gym env.id=<id>. Every key is
# documented in docs/config.md; null: the id's preset (torch_ctrl/systems/gym_presets.yaml),
# else what the environment itself gives.
_target_: torch_ctrl.systems.gym.GymPlant
id: ???               # a Gymnasium id: Pendulum-v1, MountainCarContinuous-v0, dm_control/cartpole-swingup-v0 (the dmc extra)
state: null           # the state map: a list of {obs: k} or {cos: k, sin: l} (an angle), one per state dimension
state_low: null       # the region the approximators cover (null: the observation space's bounds, if finite)
state_high: null
dt: null              # s (null: env.unwrapped.dt, else 1 / metadata render_fps)
success_return: null  # the return of a successful trial
max_episode_steps: null  # a time limit of that many steps (null: the id's own; short runs, tests)
design: null          # a design model for init=lqr, module.Class (null: the preset's; none: no design)
test_episodes: 10     # the final test's greedy episodes per learner, episode k from reset seed 2,000,000 + k (task ct)
