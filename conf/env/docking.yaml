# ATV-ISS docking simulator (thesis chapters 6-7; docs/docking.md). Units: m, s, kg, N, N m, rad.
# Sources of every number: docs/docking.md ("assumption" where the thesis gives none).
name: docking
orbit_rate: 1.1314e-3       # mean motion n of a ~400 km circular orbit, rad/s
mass: 20000.0               # ATV mass at docking, kg (assumption: launch mass about 20 t)
inertia: [5.0e4, 2.0e5, 2.0e5]  # chaser (roll, pitch, yaw) inertia, kg m^2 (solid cylinder, assumption)
port_arm: 5.0               # chaser CoM to its docking port, m (assumption)
target_arm: 30.0            # ISS CoM to its docking port, m (assumption)
hold_distance: 40.0         # port-to-port hold distance on the docking axis, m (thesis 7)
thrust_max: 150.0           # translation thrust limit per axis, N (thesis 7: u_max = 150 N)
torque_max: 500.0           # attitude torque limit per axis, N m (assumption)
disturbance:                # ISS port motion, a saw-tooth by its Fourier series (thesis 6.6)
  amplitude: [0.10, 0.08]   # port lateral amplitude (y, z), m (assumption)
  period: [250.0, 300.0]    # saw-tooth period (y, z), s (assumption)
  rise_fraction: [0.65, 0.65]  # fraction of a period spent rising (0.5: triangle) (assumption)
  harmonics: 10             # Fourier terms (thesis 6.6: the first ten harmonics)
  random_phase: true        # each learner's phases from its seed (false: zero phase)
sensor:                     # rendezvous sensor and navigation filter (thesis 6.2.1, 6.4)
  position_noise: 0.005     # 1-sigma white noise on range and port-to-port position, m (assumption)
  angle_noise: 3.5e-4       # 1-sigma white noise on relative attitude, rad (0.02 deg, assumption)
  alpha: 0.5                # alpha-beta filter position gain (assumption)
  beta: 0.15                # alpha-beta filter velocity gain (assumption)
plant_dt: 1.0               # plant integration step, s (thesis 7.3: the rest of the system at 1 s)
sensor_period: 1.0          # sensor period, s; a whole multiple of plant_dt
controller_dt: 1.0          # controller step, s; plant_dt is a whole multiple of it (thesis: 0.02)
bounds:                     # trial bounds (thesis 7, 7.2)
  error: 0.3                # |e_rtrans|, |e_p2p| < 0.3 m
  rate: 0.03                # |d e_rtrans/dt|, |d e_p2p/dt| < 0.03 m/s
success_time: 400.0         # a trial succeeds after 400 s inside the bounds, s (thesis 7.2)
duration: 10000.0           # length of the run, s (thesis 7.1: a simulation lasts 10000 s)
reward: saddle              # linear (eq. 7.4), saddle (eq. 7.5) or sqrt (eq. 7.6)
loops:                      # PD designs: gains K_p = M w^2, K_d = 2 zeta w M (M: mass or inertia)
  range: {bandwidth: 0.1, damping: 0.7}     # x range hold (assumption)
  attitude: {bandwidth: 0.3, damping: 0.7}  # roll, pitch, yaw (assumption)
  lateral: {bandwidth: 0.2, damping: 0.7}   # y, z lateral PD design (assumption, docs/docking.md)
mismatch:                   # the plant departs from the design model (issue 12; docs/docking_beyond.md)
  mass: 0.0                 # relative change of the plant's chaser mass (0.3: +30 %)
  thrust: 1.0               # fraction of the commanded lateral thrust the thrusters deliver
  disturbance: [1.0, 1.0]   # factors of the port motion's amplitude and period
