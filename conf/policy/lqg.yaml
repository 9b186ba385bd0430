# LQG lateral controllers (issue 12; docs/lqg.md), per axis: u = sat(K x_hat), K the sampled-data
# LQR gain at env.controller_dt, x_hat = (e, e_d) from a steady-state Kalman filter of the raw
# sensor measurement at env.sensor_period. Designed from env's mass, orbit rate, thrust limit,
# sensor noise and port motion by torch_ctrl.classic.lqg.design_lqg.
name: lqg
control_weight: 3.0e-5      # R of the cost integral x^T Q x + R F^2 dt, per N^2 (> 0); 3e-5 uses PD's fuel
state_weight: reward        # Q: reward (eq. 7.5's form, 42 [[1, 5], [5, 100]]) or error (42 e^2 alone)
measurement: rtrans         # raw error fed to the filter: rtrans (-delta_p + d_c rho) or p2p (-delta_p)
filter:
  process_noise_scale: 1.0  # x the saw-tooth's velocity random-walk density 2 dv^2 / T (> 0)
