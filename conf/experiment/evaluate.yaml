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
  start: fixed        # fixed: from (pi, 0), the run's own test trial; random: random angles;
                      # or a list of [theta, omega] start states, one test trial each
  seeds: [0]          # start=random: learner i of seed s draws its starts from seed s + i;
                      # docking: one fresh simulation population per seed
  trials: 1           # start=random: test trials per seed; docking: test run of trials x 400 s
  learner: 0          # the learner whose first test trial is drawn and replayed
  gif: true           # write replay.gif (the pendulum swinging up)
  gif_fps: 10         # GIF frames per simulated second (played in real time)
