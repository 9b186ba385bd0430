"""The pendulum's fitted value against the HJB's value by a fine-grid dynamic-programming solver
(``classic.hjb_grid``): a check of fitted value iteration independent of learning (issue 31).
``benchmarks/fvi_vs_grid.py`` is the 16-learner measure (docs/fvi.md)."""

from __future__ import annotations

import math

import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.classic import hjb_grid
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _fvi


def test_the_fitted_pendulum_value_is_near_the_grid_solution():
    cfg = make_cfg("experiment=pendulum_fvi", "population=2", "learner.test_every=0",
                   "logger.figures=false", "logger.tensorboard=false", "logger.progress_every=0")
    experiments.validate(cfg)
    trainer, _, _ = _fvi.build_run(cfg)
    plant = trainer.plant
    theta = torch.linspace(-math.pi, math.pi, 61, dtype=torch.float64)
    omega = torch.linspace(-3.0, 3.0, 61, dtype=torch.float64)    # inside the region's +-7
    x = torch.cartesian_prod(theta, omega)

    def error() -> torch.Tensor:
        """Per learner: the mean |V - V_grid| over the box, a share of V_grid's range there."""
        with torch.no_grad():
            v = trainer.value(x[None].expand(trainer.P, -1, -1).float())[..., 0].double()
        return (v - ref).abs().mean(1) / float(ref.max() - ref.min())

    grid = hjb_grid.solve(plant.f, build.reward_rate(cfg, plant, plant.u_max),
                          [-math.pi, -2 * plant.omega_max], [math.pi, 2 * plant.omega_max],
                          plant.periodic, plant.u_max, float(cfg.learner.tau_v),
                          points=(96, 97))
    ref = grid(x)
    before = error()
    trainer.run()
    after = error()
    assert bool((before > 0.3).all()), before          # the start is far from it
    assert bool((after < 0.08).all()), after            # measured 0.05 at 16 learners (docs)
