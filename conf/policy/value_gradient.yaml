# Value-gradient greedy policy (eq. 3.20) with filtered exploration (eq. 3.37-3.38).
name: value_gradient  # which lateral controller a docking run uses (the pendulum reads only the keys below)
c: 0.1                # action cost weight of eq. 3.19
squash: atan          # atan: the thesis's sigmoid s; clip: plain saturation (thesis 7.3, the PD-shaped start)
action_cost: false    # subtract h(u) of eq. 3.19 from the reward (docs/fvi.md#the-action-cost; the thesis: false)
exploration:
  enabled: true
  tau_n: 0.5          # noise filter time constant, s
  sigma_0: 0.5        # maximal noise amplitude
  v0: -1.0            # value at (and below) which sigma = sigma_0
  v1: 1.0             # value at (and above) which sigma = 0
  # euler: thesis (stationary std 0.14 at dt 0.02); unit: unit-variance OU. Default: what the
  # model's config asks for (model.exploration.discretisation: learned models need excitation)
  discretisation: ${oc.select:model.exploration.discretisation,euler}
  schedule: value     # value: eq. 3.38; linear_decay: also times 1 - k/(trials-1), zero in the last trial (sec. 7.3); time_decay: also times 1 - t/decay_time
  decay_time: null    # time_decay: seconds of run time over which sigma falls to zero (null: the docking's env.duration; required for the pendulum)
