# @package _global_
# Greedy test trials, figures and a GIF replay of a trained checkpoint (torch_ctrl/experiments/
# evaluate.py). The run is rebuilt from the checkpoint's run directory (.hydra/config.yaml):
#   python train.py experiment=evaluate evaluate.checkpoint=outputs/<date>/<time>/checkpoint.pt
defaults:
  - override /env: null
  - override /approximator: null
  - override /model: null
  - override /policy: null
  - override /learner: null
  - override /init: null
  - override /logger: null

task: evaluate
evaluate:
  checkpoint: ???     # path of a run's checkpoint.pt
  start: fixed        # fixed: the run's own test trial (the pendulum's (pi, 0); a Gymnasium
                      # run's test reset seed); random: the plant's random starts (random
                      # angles; a Gymnasium environment's seeded resets); or a list of start
                      # states ([theta, omega] for the pendulum), one test trial each
  seeds: [0]          # start=random: learner i of seed s draws its starts from seed s + i;
                      # docking: one fresh simulation population per seed
  trials: 1           # start=random: test trials per seed; docking: test run of trials x 400 s
  learner: 0          # the learner whose first test trial is drawn and replayed
  gif: true           # write replay.gif (a pendulum or cart-pole drawn, else the states)
  gif_fps: 10         # GIF frames per simulated second (played in real time)
