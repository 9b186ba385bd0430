# One-step Q-learning (thesis section 2.2.3; eq. 2.38-2.40 with lambda = 0), epsilon-greedy (2.26).
name: q_learning
algorithm: watkins
alpha: 0.1
gamma: 0.9
epsilon: 0.1          # exploration rate of epsilon-greedy, in [0, 1]
lam: 0.0
