# Continuous-time TD with exponential eligibility traces (eq. 3.27-3.31).
tau_v: 1.0            # discount time constant, s
kappa: 0.1            # trace time constant, s (0 < kappa <= tau_v)
eta_v: 50.0           # value learning rate (a number, or a list of one per learner)
integrator: euler     # euler: thesis backward Euler; exact: exponential decay + exact trace integral
normalise: none       # none: thesis; vario_eta: per-parameter step / running RMS of dV/dw
vario_decay: 0.999    # decay of the running mean of (dV/dw)^2 for vario_eta
early_stop: false     # stop when every learner has had a successful trial
test_trial: true      # after training, one test trial with learning and exploration off (fig 5.4)
