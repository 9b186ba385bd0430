# A control-affine ensemble f(x, u) = a(x) + B(x) u fitted to the population's own transitions
# (learner=fvi only; docs/fvi.md#models-fitted-to-data). Each learner acts in the plant every
# act_every iterations (exploring by act_noise, within trainer.env_steps), and the model is refit.
kind: fitted
act_every: 1            # iterations between acting in the plant
act_steps: null         # environment steps per learner each time (null: one trial's length, the
                        # plant's longest trial or a Gymnasium id's time limit)
act_noise: 0.3          # sigma of the white exploration in the greedy law's squash (eq. 3.37)
buffer_fraction: 0.5    # share of learner.samples drawn from the learner's replay buffer
members: 5              # networks per learner (their disagreement is the model's doubt)
hidden: [64, 64]        # tanh widths of each member's MLP over the state
integrator: euler       # euler | rk4: a member's prediction of the next state over env.dt
                        # (euler: the mean derivative over the step is learned; rk4 costs 4x)
lr: 0.001               # Adam's rate of the model's (and the reward model's) fit
fit_steps: 200          # minibatch steps after each trial in the plant
batch: 256              # transitions per minibatch
capacity: 100000        # transitions kept per learner (the oldest overwritten)
holdout: 10             # every holdout-th transition is kept out of the fit (the held-out error)
reward: auto            # known: the plant's reward(x, u); fitted: a reward network fitted too;
                        # auto: known where the plant (or env.design) has one
uncertainty_penalty: 1.0   # the target's reward rate less this times the members' disagreement
                        # (their spread of the next state in units of s dt) times the reward
                        # rates' RMS in the data: dimensionless
