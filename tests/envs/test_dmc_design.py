"""``env.design`` (docs/gym.md, "The LQR start"): DeepMind Control's cart-pole in closed form
(torch_ctrl/systems/dmc_cartpole.py) against MuJoCo's own step and reward, the start it gives
``init=lqr`` on the Gymnasium plant, and the errors of a design model that does not fit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.classic import lqr
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import ct
from torch_ctrl.systems.dmc_cartpole import DMCCartPoleDesign
from torch_ctrl.systems.gym import GymPlant, make_env

DMC = "dm_control/cartpole-swingup-v0"


def rk4(f, x: torch.Tensor, u: torch.Tensor, h: float) -> torch.Tensor:
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3, u))


def test_the_design_model_is_mujocos_step_and_the_tasks_reward():
    """From 50 random states and actions inside the slider's range, one RK4 step of the design
    model's ``f`` lands where MuJoCo's step (RK4, 0.01 s) does, and its reward rate times ``dt``
    is the task's reward of that step."""
    design, env = DMCCartPoleDesign(), make_env(DMC)
    env.reset(seed=0)
    physics = env.unwrapped.physics      # dm_control's Environment.physics, through shimmy
    rng = np.random.default_rng(0)
    worst_f, worst_r = 0.0, 0.0
    for _ in range(50):
        q, qd = rng.uniform([-1.5, -np.pi], [1.5, np.pi]), rng.uniform([-3, -10], [3, 10])
        u = rng.uniform(-1, 1, size=1)
        with physics.reset_context():
            physics.data.qpos[:], physics.data.qvel[:] = q, qd
        _, r, *_ = env.step(u.astype(np.float32))
        after = torch.tensor([*physics.data.qpos, *physics.data.qvel], dtype=torch.float64)
        x = torch.tensor([[q[0], q[1], qd[0], qd[1]]], dtype=torch.float64)
        u_t = torch.tensor([[float(np.float32(u[0]))]], dtype=torch.float64)
        worst_f = max(worst_f, float((rk4(design.f, x, u_t, 0.01)[0] - after).abs().max()))
        worst_r = max(worst_r, abs(float(design.reward(after[None], u_t)[0]) * design.dt - r))
    env.close()
    assert worst_f < 1e-6 and worst_r < 1e-6
    # a push to +x tips the pole back (theta_dd < 0) and moves the cart (x_dd > 0)
    gain = design.f(torch.zeros(1, 4), torch.ones(1, 1)) - design.f(torch.zeros(1, 4),
                                                                   torch.zeros(1, 1))
    assert gain[0, 2] > 0 > gain[0, 3]


def test_the_preset_names_the_design_and_init_lqr_uses_it():
    """The preset's plant carries the design; ``init=lqr`` linearises it (the learned model's
    own start is untouched: zero), and the start's value peaks at the goal: the preset's grid
    (7 x 15 x 7 x 15) smooths the quadratic's peak ``tau_v r* = 100`` to about 60."""
    plant = GymPlant(DMC, max_episode_steps=5)
    assert isinstance(plant.design, DMCCartPoleDesign)
    assert lqr.design_model(plant) is plant.design
    assert GymPlant(DMC, design="none", max_episode_steps=5).design is None
    cfg = make_cfg("experiment=dmc_cartpole_swingup", "population=2", "env.max_episode_steps=5",
                   "init=lqr", "trainer.compile=false", "logger=none")
    ct.validate(cfg)
    trainer, _ = ct.build_run(cfg)
    value = trainer.learner.value
    goal = torch.zeros(2, 1, 4, dtype=value.weight.dtype)
    down = goal.clone()
    down[..., 1] = torch.pi
    top = float(cfg.learner.tau_v) / DMCCartPoleDesign.dt   # tau_v r*, r* = 1 per step
    peak = value(goal)[:, 0, 0]
    assert (peak > 0.5 * top).all() and (peak < top).all()
    tilted = goal.clone()
    tilted[..., 1] = 1.0
    assert (value(tilted)[:, 0, 0] < 0.8 * peak).all() and value(down).abs().max() < 0.01 * top
    weights = [w for net in trainer.policy.model.networks for w in net.parameters()]
    assert weights and all(float(w.detach().abs().max()) == 0.0 for w in weights)


def test_a_design_model_that_does_not_fit_is_refused():
    with pytest.raises(ConfigError, match=r"env.design=torch_ctrl.systems.dmc_cartpole."
                                          r"DMCCartPoleDesign: its state_dim is 4, the plant's "
                                          r"\(env.id=Pendulum-v1\) 2"):
        GymPlant("Pendulum-v1", design="torch_ctrl.systems.dmc_cartpole.DMCCartPoleDesign")
    with pytest.raises(ConfigError, match=r"env.design=no.such.Model: cannot make"):
        GymPlant(DMC, design="no.such.Model", max_episode_steps=5)
    with pytest.raises(ConfigError, match=r"env.design=3: a design model's class"):
        GymPlant(DMC, design=3, max_episode_steps=5)
    design = "torch_ctrl.systems.dmc_cartpole.DMCCartPoleDesign"
    with pytest.raises(ConfigError, match=r"its dt is 0.01, the plant's .* 0.02.*env.design=none"):
        GymPlant(DMC, dt=0.02, design=design, max_episode_steps=5)
    with pytest.raises(ConfigError, match=r"its periodic is \(False, True, False, False\)"):
        GymPlant(DMC, design=design, max_episode_steps=5,
                 state=[{"obs": 0}, {"obs": 3}, {"cos": 1, "sin": 2}, {"obs": 4}])
    # the preset's design is of the preset's state map and step: another one drops it
    assert GymPlant(DMC, dt=0.02, max_episode_steps=5).design is None
    with pytest.raises(ConfigError, match=r"env.design=collections.OrderedDict: a design model "
                                          r"needs state_dim"):
        GymPlant(DMC, design="collections.OrderedDict", max_episode_steps=5)
    cfg = make_cfg("experiment=dmc_cartpole_swingup", "env.design=none", "init=lqr")
    with pytest.raises(ConfigError, match=r"init.kind=lqr: plant .*cartpole-swingup-v0\): f is "
                                          r"missing.*env.design"):
        ct.validate(cfg)


class ThreeColumns(DMCCartPoleDesign):
    """A design whose ``f`` gives 3 of the 4 state derivatives."""

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return super().f(x, u)[..., :3]


def test_a_design_of_the_wrong_shape_and_model_known_are_refused():
    cfg = make_cfg("experiment=dmc_cartpole_swingup", f"env.design={__name__}.ThreeColumns",
                   "init=lqr")
    with pytest.raises(ConfigError, match=r"ThreeColumns\): f and reward must map a batch "
                                          r"\(1, 4\).*\(1, 3\)"):
        ct.validate(cfg)
    cfg = make_cfg("experiment=dmc_cartpole_swingup", "model=known")   # a design is not f
    with pytest.raises(ConfigError, match=r"model.kind=known: plant .* has no dynamics f"):
        ct.validate(cfg)
