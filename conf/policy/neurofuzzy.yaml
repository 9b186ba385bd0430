# Neuro-fuzzy n-step TD lateral controllers (thesis 7.1), reconstructed as fuzzy n-step
# Q-learning (Glorennec, Jouffe) started as the PD law; one per lateral axis (docs/docking.md).
name: neurofuzzy
init_bandwidth: ${env.loops.lateral.bandwidth}  # the PD law it starts from: w, rad/s
init_damping: ${env.loops.lateral.damping}      # ... and zeta
# triangular partition of (e_rtrans / error bound, de_rtrans/dt / rate bound)
e_vertices: [-1.0, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0]
ed_vertices: [-1.0, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0]
action_offsets: [-0.1, -0.05, 0.0, 0.05, 0.1]   # candidates: PD at the rule centre + offset * u_max
init_q: 0.0             # initial quality of the PD candidate
init_penalty: 0.5       # the other candidates start this much lower (PD greedy at the start)
n_steps: 5              # n of the n-step TD return
discount_time: 20.0     # s; gamma = exp(-controller_dt / discount_time) per controller step
learning_rate: 0.05     # eta of q += eta delta w
epsilon: 0.1            # exploration: probability a fired rule picks a random candidate
explore_until: 9600.0   # s; epsilon decays linearly to 0 here (thesis 7.3: decaying exploration)
