# Continuous-time TD with exponential eligibility traces (eq. 3.27-3.31).
tau_v: 1.0            # discount time constant, s
kappa: 0.1            # trace time constant, s (0 < kappa <= tau_v)
# value learning rate (a number, or a list of one per learner); by default the one the
# approximator's config recommends (approximator.learning.eta_v: NRBF 50, the thesis value)
eta_v: ${oc.select:approximator.learning.eta_v,50.0}
integrator: euler     # euler: thesis backward Euler; exact: exponential decay + exact trace integral
# none: thesis; vario_eta: per-parameter step / running RMS of dV/dw (default: approximator's)
normalise: ${oc.select:approximator.learning.normalise,none}
vario_decay: 0.999    # decay of the running mean of (dV/dw)^2 for vario_eta
on_divergence: freeze # freeze: a diverged learner keeps its last finite weights, the others finish; stop: end the run
early_stop: false     # stop when every learner has had a successful trial
test_trial: true      # after training, one test trial with learning and exploration off (fig 5.4)
