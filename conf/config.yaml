# Root config. Every key is documented in docs/config.md.
defaults:
  - env: pendulum
  - approximator: nrbf
  - model: known
  - policy: value_gradient
  - learner: ct_td
  - init: zero
  - logger: tensorboard
  - monitor: null       # monitor=som: watch a learner through a self-organising map
  - controller: null    # docking's learning controller layout (experiment=docking_ctrl: per_axis)
  - _self_
  - experiment: pendulum_thesis
  - override hydra/help: torch_ctrl   # python train.py --help (conf/hydra/help/torch_ctrl.yaml)

task: ct              # which module of torch_ctrl/experiments runs (ct: the learner on env)
seed: 0               # learner i of the population uses seed + i
population: 1         # independent learners run as one tensor batch
trials: 20            # trials per learner
device: cpu
dtype: float32        # float64 for exact comparisons
threads: 1            # torch intra-op threads (0: torch's default); small populations run fastest on 1
trainer:
  compile: auto       # the learner step as torch.compile graphs: auto (where it pays), true, false
  env_steps: null     # a budget of environment steps per learner in place of trials (task ct)
eval:                 # the greedy test during training (task ct; null: none)
  every: null         # trials between tests (env steps where trainer.env_steps bounds the run)
  episodes: null      # test trials per learner at each test (null: 1)

hydra:
  job:
    chdir: false
  job_logging:
    loggers:          # third-party INFO lines (matplotlib.animation's "Animation.save using ...")
      matplotlib:
        level: WARNING
resume: null          # path of a checkpoint.pt to continue from
