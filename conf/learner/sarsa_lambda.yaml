# On-policy Sarsa(lambda) with accumulating traces (beyond the thesis's scope; Sutton and Barto 7.5).
# Parameters as Watkins' Q(lambda) in thesis section 2.6, for a like-for-like comparison.
name: sarsa_lambda
algorithm: sarsa_lambda
alpha: 0.15
gamma: 0.9
epsilon: 0.1
lam: 0.9
