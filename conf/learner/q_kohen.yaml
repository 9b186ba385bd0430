# Q-KOHEN (thesis section 2.5): Q-learning in a SOM of state-action pairs (eq. 4.2-4.6).
# Q-learning's parameters of thesis section 2.6, for a like-for-like comparison.
name: q_kohen
algorithm: q_kohen
alpha: 0.1            # Q-learning rate at the winner (alpha * n_ci at its neighbours)
gamma: 0.9
epsilon: 0.1
rows: 3               # rectangular lattice of rows x cols neurons (21 for the walk's 10 pairs)
cols: 7
width_start: 3.0      # Gaussian kernel width sigma(k) (eq. 4.6), lattice units, decreasing ...
width_end: 0.1        # ... exponentially to this over som_steps steps, then constant
som_alpha_start: 0.5  # the map's learning rate alpha(k) (eq. 4.3, 4.6), likewise
som_alpha_end: 0.02
som_steps: 3000       # steps of each learner over which both schedules decrease
