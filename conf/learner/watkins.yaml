# Watkins' Q(lambda) (thesis eq. 2.38-2.40): traces cut to 0 after an exploratory action.
name: watkins
algorithm: watkins
alpha: 0.15
gamma: 0.9
epsilon: 0.1
lam: 0.9
