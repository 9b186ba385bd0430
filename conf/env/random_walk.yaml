# Thesis section 2.6: states B..F between terminals A (reward 0) and G (reward +1), start at C.
name: random_walk
n_states: 5           # non-terminal states (B..F); 19 gives Sutton and Barto's 19-state walk
start: C              # name of the start state (A, B, C, ... from the left terminal)
left_reward: 0.0      # reward on entering the left terminal A
right_reward: 1.0     # reward on entering the right terminal (G for 5 states)
