# Tabular TD(0) policy evaluation (thesis eq. 2.28) of the equiprobable left/right policy.
name: td0             # label used in tables, TensorBoard tags and figures
algorithm: td_lambda  # one of td_lambda, watkins, sarsa_lambda, peng
alpha: 0.1            # learning rate, in (0, 1]
gamma: 1.0            # discount factor, in [0, 1]
lam: 0.0              # trace decay lambda, in [0, 1]; 0 is TD(0)
