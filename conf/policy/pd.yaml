# PD lateral controllers (thesis 6.5, 7.1): u = sat(K_p e_rtrans + K_d de_rtrans/dt), per axis,
# K_p = m w^2, K_d = 2 zeta w m. Default: the lateral design of the env (docs/docking.md).
name: pd
bandwidth: ${env.loops.lateral.bandwidth}   # closed-loop natural frequency w, rad/s
damping: ${env.loops.lateral.damping}       # damping ratio zeta
