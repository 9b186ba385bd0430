# Learned model f^(x, u): tanh MLP over (theta, omega, u) with a linear skip (docs/mlp.md).
kind: full
eta_m: 0.01              # eq. 3.35; the step in f^ grows as eta_m output_scale^2: 5 diverges
rule: lms                # lms: eq. 3.35 with eta_m; nlms: normalised LMS with nlms_step
nlms_step: 0.5           # fraction of the error removed per sample with rule=nlms, in (0, 2)
network:
  _target_: torch_ctrl.approximators.MLP
  hidden: [64, 64]
  output_init: zero        # f^ and its gain start at 0: the first actions are exploration only
  output_scale: 10.0       # state derivatives reach ~10 rad/s^2
  skip: true               # linear map of (cos theta, sin theta, omega, u): eq. 5.2 is linear in it
