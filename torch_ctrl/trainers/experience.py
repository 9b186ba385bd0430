"""Acting in the plant and fitting the model: the data step of fitted value iteration on a model
fitted to transitions (``learner=fvi model=fitted``; docs/fvi.md, "Models fitted to data").

Every ``act_every`` iterations (from the first), before the value iteration, each learner acts
``steps`` steps in the plant (by default one trial's length: an ODE plant's longest trial, a
Gymnasium id's time limit; a trial that ends sooner, at a failure, restarts on its own, so every
learner acts the same steps whatever its trials do: the population contract and an exact
per-learner budget) under its greedy policy with exploration, ``u = u_max s(B^T dV/dx / c
+ sigma n)`` with ``n`` white and unit (eq. 3.20, 3.37), the model's gain ``B`` the fitted one (an
unfitted model has none: its first trial is exploration alone). Its transitions go into the
replay buffer, and the model (and the reward model, where the plant gives no reward) is fitted
to the buffer for ``fit_steps`` minibatch steps. Acting stops once ``env_steps`` environment steps
per learner are spent (``trainer.env_steps``; the last trial is cut there); the value iterations
go on, on the last model, to ``learner.iterations``.

A learner's trials start from its own draws: an ODE plant's random start from its generator, a
Gymnasium reset seed drawn from it. A step that ends a trial (terminated or truncated) is not
stored: its successor is the next trial's start (so a terminal reward, MountainCar's +100, is
never fitted: such plants are not served yet). Everything here is in ``state_dict`` (buffer, model, reward
model, their optimizers, the step count): a resume continues exactly.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import torch

from torch_ctrl.approximators import Approximator

from torch_ctrl.ct.fitted_model import FittedModel, FittedReward
from torch_ctrl.ct.fvi import value_and_gradient
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.replay import ReplayBuffer
from torch_ctrl.systems.plant import Plant

if TYPE_CHECKING:                        # the trainer that calls it (no import cycle at run time)
    from torch_ctrl.trainers.fvi_trainer import FVITrainer

SEED_RANGE = 2 ** 31     # a Gymnasium reset seed drawn from a learner's generator


class Experience:
    """The data step (module docstring), called by ``FVITrainer`` before an iteration.

    Args:
        plant: the plant, acted in through ``plant.trials``.
        policy: the greedy law on ``model``'s gain.
        model: the fitted dynamics; ``reward``: the fitted reward, or ``None`` (known).
        buffer: the replay buffer.
        optimizers: the model's (and the reward model's) optimizer.
        generators: one per learner (starts, noise, minibatches).
        act_every: iterations between acting in the plant.
        steps: environment steps per learner each time it acts.
        noise: ``sigma`` of the exploration, in the squash's input.
        fit_steps, fit_batch: the model fit's minibatch steps and size after each trial.
        env_steps: the budget of environment steps per learner, or ``None``.
    """

    def __init__(self, plant: Plant, policy: ValueGradientPolicy, model: FittedModel,
                 reward: FittedReward | None, buffer: ReplayBuffer,
                 optimizers: list[torch.optim.Optimizer], generators: list[torch.Generator],
                 act_every: int, steps: int, noise: float, fit_steps: int, fit_batch: int,
                 env_steps: int | None, dtype: torch.dtype, device: torch.device) -> None:
        self.plant, self.policy, self.model, self.reward = plant, policy, model, reward
        self.buffer, self.optimizers, self.generators = buffer, optimizers, generators
        self.act_every, self.steps, self.noise = act_every, steps, noise
        self.fit_steps, self.fit_batch, self.budget = fit_steps, fit_batch, env_steps
        self.dtype, self.device = dtype, device
        self.P = len(generators)
        self.env_steps = 0           # per learner (every learner acts the same steps)
        self.trials = 0              # times acted
        self.act_s = 0.0

    @property
    def spent(self) -> bool:
        return self.budget is not None and self.env_steps >= self.budget

    def due(self, iteration: int) -> bool:
        return not self.spent and iteration % self.act_every == 0

    def __call__(self, trainer: FVITrainer) -> dict[str, torch.Tensor]:
        """One trial per learner and the fits (module docstring): per learner, the trial's
        return (``explore_return``) and the model's held-out error (``model_error``)."""
        start = time.perf_counter()
        ret = self.act(trainer.value)
        for net, opt in zip((self.model, self.reward), self.optimizers):
            net.fit(self.buffer, opt, self.fit_steps, self.fit_batch, self.generators)
        held_out = self.buffer.sample(self.generators, 512, fit=False)
        out = {"explore_return": ret, "model_error": self.model.error(held_out).cpu().double()}
        if self.reward is not None:
            out["reward_error"] = self.reward.error(held_out).cpu().double()
        self.act_s += time.perf_counter() - start
        return out

    def _seeded(self) -> list[torch.Generator]:
        """Each learner's trial generator, seeded from its own (a Gymnasium reset seed)."""
        return [torch.Generator().manual_seed(int(torch.randint(SEED_RANGE, (1,), generator=g)))
                for g in self.generators]

    def act(self, value: Approximator) -> torch.Tensor:
        """``steps`` steps of every learner into the buffer (cut at the budget): their return
        ``(P,)``, the reward rates times ``dt`` and a failure's one-off penalty as it is."""
        env = self.plant.trials(self.P, self._seeded(), self.dtype, self.device)
        m = self.policy.model.action_dim
        ret = torch.zeros(self.P, dtype=torch.float64)
        everyone = torch.ones(self.P, dtype=torch.bool, device=self.device)
        try:
            for _ in range(self.steps):
                if self.spent:
                    break
                x = env.x
                _, g = value_and_gradient(value, x[:, None, :])
                n = torch.stack([torch.randn(m, generator=gen, dtype=torch.float64)
                                 for gen in self.generators]).to(self.dtype).to(self.device)
                u = self.policy.act(x, g[:, 0], self.noise * n).detach()
                tr = env.step(u, everyone)
                self.buffer.add(x, u, tr.reward, env.x, ~tr.restarted)
                r = tr.reward.detach().cpu().double()
                ret += torch.where(tr.terminated.cpu(), r, r * self.plant.dt)
                self.env_steps += 1
        finally:
            if hasattr(env, "close"):         # a Gymnasium plant's vector environment
                env.close()
        self.trials += 1
        return ret

    def state_dict(self) -> dict:
        return {"buffer": self.buffer.state_dict(), "model": self.model.state_dict(),
                "reward": None if self.reward is None else self.reward.state_dict(),
                "optimizers": [o.state_dict() for o in self.optimizers],
                "env_steps": self.env_steps, "trials": self.trials, "act_s": self.act_s}

    def load_state_dict(self, state: dict) -> None:
        self.buffer.load_state_dict(state["buffer"])
        self.model.load_state_dict(state["model"])
        if self.reward is not None:
            self.reward.load_state_dict(state["reward"])
        for o, s in zip(self.optimizers, state["optimizers"]):
            o.load_state_dict(s)
        self.env_steps, self.trials = int(state["env_steps"]), int(state["trials"])
        self.act_s = float(state["act_s"])
