"""Gymnasium environments of the thesis pendulum swing-up (chapter 5), on ``ODETrials``.

The physics, the reward and the trial rules are the library's own (``systems.pendulum``: eq. 5.2
integrated by Runge-Kutta 4, ``r = cos(theta)`` (eq. 5.6), 20 s trials from ``(pi, 0)``, and the
over-rotation rule: ``|theta| > 5 pi`` starts one second of reward ``-1``, then the trial ends);
these classes only translate them to Gymnasium's API:

- observation ``(cos theta, sin theta, omega)`` as ``float32``; ``omega`` is clipped to the box
  ``[-OMEGA_BOX, OMEGA_BOX]`` (only the observation: no reachable trial gets near it);
  ``info["state"]`` holds the plant state ``(theta unwrapped, omega)`` in float64;
- action in ``[-1, 1]``, scaled by ``u_max`` (5 N m); the reward of a step is ``r`` of that step
  (the thesis's return ``integral r dt`` is ``dt`` times the sum of the rewards);
- ``terminated``: the terminal second after an over-rotation is over (the MDP's end);
  ``truncated``: the 20 s are over (a time limit);
- ``info``: ``t_up`` (s with ``|theta| < pi/4`` so far) and ``success`` (``t_up > 10 s``), and at a
  trial end ``duration`` (s) and ``return`` (``integral r dt``).

``PendulumSwingUpVectorEnv`` steps a population of ``num_envs`` trials as one tensor batch
(docs/architecture.md: the population contract) with ``AutoresetMode.SAME_STEP``: a sub-environment whose trial ends starts its next
trial in the same ``step``; the returned observation is the new start, the last observation of the
finished trial is in ``info["final_obs"]`` and its info in ``info["final_info"]`` (masks
``info["_final_obs"]``, ``info["_final_info"]``), as in ``SyncVectorEnv``. Sub-environment ``i``
of ``reset(seed=s)`` equals the single environment reset with seed ``s + i``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from torch_ctrl.systems.pendulum import Pendulum
from torch_ctrl.systems.plant import ODETrials

OMEGA_BOX = 50.0   # rad/s: observation bound of omega (assumption, far above any trial)


class _Trials(ODETrials):
    """``ODETrials`` that keeps each learner's last state of a finished trial: ``step``
    auto-resets, and Gymnasium needs the final observation."""

    def reset(self, mask: torch.Tensor) -> None:
        self.final_x = self.x.clone()
        super().reset(mask)


def observe(x: torch.Tensor) -> np.ndarray:
    """``(cos theta, sin theta, omega)`` (P, 3) float32 of plant states ``x`` (P, 2)."""
    theta, omega = x[:, 0], x[:, 1].clamp(-OMEGA_BOX, OMEGA_BOX)
    obs = torch.stack([torch.cos(theta), torch.sin(theta), omega], 1)
    return obs.to(torch.float32).numpy()


def observation_space() -> spaces.Box:
    high = np.array([1.0, 1.0, OMEGA_BOX], dtype=np.float32)
    return spaces.Box(-high, high, dtype=np.float32)


class _Population:
    """The shared core of both environments: a ``_Trials`` batch, its generators, and the
    translation of one ``ODETrials.step`` into Gymnasium's outputs."""

    def __init__(self, system: Pendulum, population: int) -> None:
        self.system, self.P = system, population
        self.trials: _Trials | None = None

    def start(self, seed: int) -> None:
        """Fresh trials; learner ``i`` draws its random starts from a generator seeded
        ``seed + i``."""
        gens = [torch.Generator().manual_seed(seed + i) for i in range(self.P)]
        self.trials = _Trials(self.system, self.P, gens, torch.float64)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, ...]:
        """Apply ``action`` (P, 1) in ``[-1, 1]``; returns reward, terminated, truncated, the
        trial records, and the final states of the trials that ended."""
        tr = self.trials
        a = torch.as_tensor(np.asarray(action, dtype=np.float64).reshape(self.P, 1))
        u = a.clamp(-1.0, 1.0) * self.system.u_max
        penalty_before = tr.penalty_left > 0
        step = tr.step(u)
        reward, done, record = step.reward, step.ended, dict(step.metrics)
        record["success"] = record["success"].bool()
        final_x = tr.final_x if bool(done.any()) else tr.x
        over = final_x[:, 0].abs() > self.system.over_rotation
        terminated = done & (penalty_before | over)
        truncated = done & ~terminated
        return (reward.numpy().copy(), terminated.numpy().copy(), truncated.numpy().copy(),
                {k: v.numpy().copy() for k, v in record.items()}, final_x.clone())

    def running(self) -> dict[str, np.ndarray]:
        """``t_up`` and ``success`` of the trials in progress."""
        t_up = self.trials.t_goal.numpy().copy()
        return {"t_up": t_up, "success": t_up > self.system.success_time}


def _system(start: str, system: Pendulum | None) -> Pendulum:
    if start not in ("fixed", "random"):
        raise ValueError(f"start={start!r}: must be 'fixed' or 'random'")
    return replace(system or Pendulum(), start=start)


class PendulumSwingUpEnv(gym.Env):
    """The thesis swing-up as one Gymnasium environment (module docstring for the API).

    Args:
        start: ``"fixed"`` (thesis: from ``(pi, 0)``) or ``"random"`` (``theta ~ U[-pi, pi)``).
        system: physical parameters and trial rules (default: thesis section 5.1;
            ``system.start`` is replaced by ``start``).
    """

    metadata = {"render_modes": []}

    def __init__(self, start: str = "fixed", system: Pendulum | None = None) -> None:
        self.system = _system(start, system)
        self.dt = self.system.dt
        self.observation_space = observation_space()
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._pop = _Population(self.system, 1)
        self._fresh = False      # the last step ended a trial: the next one is already set up

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None or self._pop.trials is None:
            self._pop.start(seed if seed is not None
                            else int(self.np_random.integers(2 ** 31)))
        elif not self._fresh:
            self._pop.trials.reset(torch.ones(1, dtype=torch.bool))
        self._fresh = False
        return self._obs(self._pop.trials.x), self._info(self._pop.running())

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._pop.trials is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        reward, term, trunc, record, final_x = self._pop.step(action)
        ended = bool(term[0] or trunc[0])
        self._fresh = ended
        if ended:
            info = self._info({k: record[k] for k in ("t_up", "success")})
            info["duration"] = float(record["duration"][0])
            info["return"] = float(record["return"][0])
            info["state"] = final_x[0].numpy().copy()
            return self._obs(final_x), float(reward[0]), bool(term[0]), bool(trunc[0]), info
        return (self._obs(self._pop.trials.x), float(reward[0]), False, False,
                self._info(self._pop.running()))

    def _obs(self, x: torch.Tensor) -> np.ndarray:
        return observe(x)[0]

    def _info(self, values: dict[str, np.ndarray]) -> dict:
        return {"t_up": float(values["t_up"][0]), "success": bool(values["success"][0]),
                "state": self._pop.trials.x[0].numpy().copy()}


class PendulumSwingUpVectorEnv(VectorEnv):
    """``num_envs`` swing-up trials stepped as one population batch (SAME_STEP autoreset).

    Args: as ``PendulumSwingUpEnv``, and ``num_envs``, the population size.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, start: str = "fixed", system: Pendulum | None = None
                 ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be a positive integer")
        self.num_envs = num_envs
        self.system = _system(start, system)
        self.dt = self.system.dt
        self.single_observation_space = observation_space()
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pop = _Population(self.system, num_envs)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict]:
        """New trials for every sub-environment (sub-environment ``i`` seeded ``seed + i``)."""
        super().reset(seed=seed)
        self._pop.start(seed if seed is not None else int(self.np_random.integers(2 ** 31)))
        return observe(self._pop.trials.x), self._infos(self._pop.running())

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict]:
        if self._pop.trials is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        reward, term, trunc, record, final_x = self._pop.step(actions)
        infos = self._infos(self._pop.running())
        ended = term | trunc
        if ended.any():
            final_obs = observe(final_x)
            obs_array = np.full(self.num_envs, None, dtype=object)
            final = {"t_up": record["t_up"], "success": record["success"],
                     "duration": record["duration"], "return": record["return"],
                     "state": final_x.numpy().copy()}
            for i in np.flatnonzero(ended):
                obs_array[i] = final_obs[i]
            infos["final_obs"], infos["_final_obs"] = obs_array, ended.copy()
            infos["final_info"] = {**final, **{f"_{k}": ended.copy() for k in final}}
            infos["_final_info"] = ended.copy()
        return observe(self._pop.trials.x), reward, term, trunc, infos

    def _infos(self, values: dict[str, np.ndarray]) -> dict:
        mask = np.ones(self.num_envs, dtype=bool)
        out = {**values, "state": self._pop.trials.x.numpy().copy()}
        return {**out, **{f"_{k}": mask.copy() for k in out}}
