# @package _global_
# The thesis pendulum swing-up (experiment=pendulum_thesis) with its five learning parameters
# tuned by `python benchmarks/tune_pendulum.py` (256 settings x 4 seeds in one population, the
# best 8 validated on 32 other seeds; docs/ecosystem.md section 6). On 32 held-out seeds
# (20000-20031, 10 trials) the median first success is trial 2 (thesis parameters: 5).
defaults:
  - pendulum_thesis

learner:
  eta_v: 141.0        # thesis 50
  kappa: 0.131        # thesis 0.1
policy:
  c: 0.0927           # thesis 0.1
  exploration:
    sigma_0: 0.215    # thesis 0.5
    tau_n: 0.124      # thesis 0.5
