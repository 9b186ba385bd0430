# python train.py --help: what the program does, the groups and their options, the most used keys,
# where the docs are (issue 14). Hydra fills in $APP_CONFIG_GROUPS.
# The defaults list holds what every run of train.py adds to Hydra's own config, since
# conf/config.yaml selects this help config on every run: the sweep summary callback, and plain
# optuna logs where they are not a terminal (nothing changes where optuna is not the sweeper).
defaults:
  - /hydra/torch_ctrl_callbacks: sweep_summary
  - /hydra/torch_ctrl_optuna: plain

app_name: torch_ctrl

header: |
  torch_ctrl: continuous-time reinforcement learning after the thesis "Reinforcement learning
  applied to the docking of the Automated Transfer Vehicle". `python train.py` trains a population
  of learners on the task of an experiment preset and writes into its run directory
  (outputs/DATE/TIME/, multirun/DATE/TIME/N/ for sweeps): summary.json, TensorBoard events (tb/),
  figures/, checkpoint.pt, .hydra/config.yaml.

footer: |
  == More ==
  Every key: docs/config.md; the command line: docs/cli.md; your own plant:
  docs/plants.md; Gymnasium ids: docs/gym.md; per task: docs/pendulum.md,
  docs/docking.md, docs/tabular.md, docs/som.md, docs/mlp.md.
  The composed config of a command:   python train.py <overrides> --cfg job --resolve
  A key the task does not read, or a bad value, stops before the run (exit 2, the key named).
  Use --hydra-help for Hydra's own options (launchers, sweepers, output directories).

template: |
  ${hydra.help.header}
  == Usage ==
    python train.py [group=option ...] [key=value ...]       one run
    python train.py -m key=a,b,c [hydra/launcher=joblib]      a sweep (one job per value)
    python train.py -m hydra/sweeper=TASK key='interval(lo,hi)'     an optuna search, TASK one of
                   pendulum, random_walk, som_figures, docking (each sets its objective's direction)

  == Experiments (experiment=NAME, conf/experiment/) ==
    pendulum_thesis       pendulum swing-up of thesis chapter 5 (the default)
    random_walk_td0       tabular TD(0) on the random walk (thesis 2.6)
    random_walk_q         one-step Q-learning on the random walk (thesis 2.6)
    random_walk_watkins   Watkins' Q(lambda) against Q-learning (thesis 2.6)
    random_walk_control   every tabular control learner on the same seeds
    random_walk_mc        first-visit Monte Carlo prediction on the random walk (thesis 2.2.2)
    random_walk_dyna_q    Dyna-Q planning against Q-learning and Watkins (thesis 2.4)
    random_walk_q_kohen   SOM-based Q-learning (Q-KOHEN, thesis 2.5) against Q-learning
    docking_pd            ATV-ISS docking, lateral PD control (thesis chapter 7)
    docking_neurofuzzy    ATV-ISS docking, neuro-fuzzy n-step TD controllers (thesis 7.1)
    docking_ctrl          ATV-ISS docking, continuous-time RL on each lateral axis (thesis 7.2-7.3)
    docking_lqg           ATV-ISS docking, LQG lateral control (the best linear controller)
    docking_mimo          ATV-ISS docking, one continuous-time learner for both lateral axes (thesis 8.2)
    docking_fvi           ATV-ISS docking, the lateral controller planned by fitted value iteration (docs/docking_beyond.md)
    pendulum_tuned        pendulum swing-up with learning parameters tuned by a population search
    pendulum_fvi          pendulum swing-up by continuous fitted value iteration, goal-peaked value (docs/fvi.md)
    cartpole_fvi          cart-pole swing-up by continuous fitted value iteration, goal-peaked value (docs/fvi.md)
    cartpole_fitted       the same on a model fitted to 600 s of its own trials (model=fitted; docs/fvi.md)
    cartpole_swingup      cart-pole swing-up (Doya 2000), 4-D NRBF, 16 learners (docs/plants.md)
    gym_pendulum          Gymnasium's Pendulum-v1 with a learned model (docs/gym.md)
    gym_pendulum_fvi      Pendulum-v1 by fitted value iteration on a model fitted to 3,000 of its steps (docs/fvi.md)
    gym_mountaincar       Gymnasium's MountainCarContinuous-v0 with a learned model (docs/gym.md)
    dmc_cartpole_swingup  DeepMind Control's cartpole-swingup (pip install -e '.[dmc]'; docs/gym.md)
    dmc_cartpole_fvi      the same by fitted value iteration on its design model (docs/fvi.md)
    dmc_pendulum_swingup  DeepMind Control's pendulum-swingup (pip install -e '.[dmc]'; docs/gym.md)
    evaluate              greedy test trials, figures and a GIF of a checkpoint (evaluate.checkpoint=)
    som_figures           self-organising maps and projections of thesis figures 4.1-4.5

  == Groups (group=option; group=null drops one a task does not use) ==
    experiment     a preset of groups and keys reproducing one experiment (the list above)
    env            the plant: pendulum, cartpole, custom (env._target_=your_module.YourPlant,
                   docs/plants.md), random_walk, docking
    approximator   value function: nrbf (grid, appendix B), nrbf_4d (9^4 grid), mlp (appendix C), nrbf_som (SOM-placed), nrbf_additive (a sum of grids over groups of dimensions), goal_peaked (a value that peaks at the goal, docs/fvi.md)
    model          dynamics model for the policy gain: known, nrbf, affine, mlp (learned, 3.3.2)
    policy         controller: value_gradient (eq. 3.20), pd, lqg, neurofuzzy (docking)
    learner        ct_td (continuous-time TD, eq. 3.27-3.31), fvi (fitted value iteration, docs/fvi.md) or a tabular learner
    init           initial value weights: zero, random (thesis 7.2), pd (PD-shaped, thesis 7.3)
    controller     docking's learning controller layout: per_axis (one learner per lateral axis), mimo (one for both)
    logger         tensorboard (events, figures, checkpoints, progress) or none
    monitor        som: watch a learner through a self-organising map (thesis 4.3-4.4)
    som            map training of som_figures: batch, online

  == Options of each group (from conf/) ==
  $APP_CONFIG_GROUPS

  == Most used keys ==
    population=32          independent learners in one batch (learner i uses seed + i)
    trials=50              trials per learner
    seed=0                 first seed
    learner.eta_v=25       value learning rate (a number, or one per learner: [25,50,100])
    dtype=float64          exact comparisons (float32 by default); device=cuda for a GPU
    resume=PATH            continue a run from its checkpoint.pt

  ${hydra.help.footer}
