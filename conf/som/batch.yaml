# Kohonen's batch map (thesis 4.2), Gaussian kernel (eq. 4.6) on a hexagonal lattice, PCA start.
rule: batch          # batch | online (eq. 4.3)
lattice: hexagonal   # hexagonal | rectangular
kernel: gaussian     # gaussian (eq. 4.6) | bubble (eq. 4.5)
init: pca            # pca | random (samples drawn with the learner's seed)
epochs: 20           # passes over the data
alpha:               # learning rate alpha(k), online rule only (the batch map has none)
  schedule: linear   # linear | exponential | inverse
  start: 0.5
  end: 0.0
width:               # sigma(k) of the Gaussian or epsilon(k) of the bubble, in lattice spacings
  schedule: linear
  start: 1.0
  end: 0.1
