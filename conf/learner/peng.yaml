# Peng's Q(lambda) (Peng and Williams 1996), traces never cut (thesis 2.3: beyond its scope).
# Parameters as Watkins' Q(lambda) in thesis section 2.6, for a like-for-like comparison.
name: peng
algorithm: peng
alpha: 0.15
gamma: 0.9
epsilon: 0.1
lam: 0.9
