# First-visit Monte Carlo evaluation (thesis section 2.2.2, eq. 2.27) of the equiprobable policy.
name: mc
algorithm: monte_carlo
alpha: 1/n            # 1/n: sample average of the first-visit returns (eq. 2.29); or a constant in (0, 1]
gamma: 1.0            # as TD(0) in thesis section 2.6
