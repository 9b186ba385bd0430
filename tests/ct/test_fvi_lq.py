"""Fitted value iteration on a linear-quadratic plant: the value gradient against the
discounted Riccati solution (issue 31's first target).

The plant is ``systems.double_integrator.DoubleIntegrator`` (its docstring: with
``policy.squash=clip`` the problem is LQ, its value the discounted LQR value); ``u_max`` is large enough that the LQR law does not saturate over the compared box
``|x|, |v| <= 1``.
"""

from __future__ import annotations

import math

import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.classic import lqr
from torch_ctrl.experiments import _fvi
from torch_ctrl.systems.double_integrator import DoubleIntegrator

C, TAU_V = 4.0, 1.0          # R = c / (2 u_max) = 0.1


def test_fitted_value_gradient_is_within_2_percent_of_the_riccati_solution_for_every_learner():
    cfg = make_cfg("env=custom", "env._target_=torch_ctrl.systems.double_integrator.DoubleIntegrator", "learner=fvi",
                   "approximator=goal_peaked", "approximator.hidden=[32,32]", "population=3",
                   "policy.squash=clip", f"policy.c={C}", f"learner.tau_v={TAU_V}",
                   "learner.iterations=20", "learner.samples=2048", "learner.horizon=20",
                   "learner.test_every=0", "logger.figures=false", "logger.tensorboard=false",
                   "logger.progress_every=0", "dtype=float64")
    experiments.validate(cfg)
    trainer, _, _ = _fvi.build_run(cfg)
    trainer.run()
    plant = DoubleIntegrator()
    _, p = lqr.lqr_value(plant, C, TAU_V, floor=-math.inf)
    axis = torch.linspace(-1, 1, 21, dtype=torch.float64)
    law = (torch.cartesian_prod(axis, axis) @ p).abs().max() * plant.u_max / C
    assert float(law) < plant.u_max                             # the LQR law unsaturated here
    rms = lqr.gradient_error(trainer.value, plant, C, TAU_V, [1.0, 1.0])
    assert bool((rms < 0.02).all()), f"relative RMS error of dV/dx per learner: {rms.tolist()}"
