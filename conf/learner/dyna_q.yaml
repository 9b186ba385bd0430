# Dyna-Q (thesis section 2.4): Q-learning on real steps, a learned model, planning steps from it.
# Direct RL as Q-learning in thesis section 2.6, for a like-for-like comparison.
name: dyna_q
algorithm: dyna_q
alpha: 0.1
gamma: 0.9
epsilon: 0.1
planning_steps: 5     # simulated steps per real step (0: Q-learning)
