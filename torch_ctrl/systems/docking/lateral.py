"""The two lateral docking loops as a population of learners (thesis 7.2; docs/docking.md).

``LateralTrials`` puts one learner on each lateral axis of each simulation: learner ``j = 2 i + a``
is axis ``a`` (0: y, 1: z) of simulation ``i`` (the ``2P`` layout). The range and attitude loops
stay under the given PD array. A learner's state is a view of the navigation output, normalised
by the bounds (thesis 7.2): ``(e_rtrans / e_max, de_rtrans/dt / r_max)`` of its axis, or, with
``input_dim=4`` (eq. 7.1), also ``(e_p2p / e_max, de_p2p/dt / r_max)``. Its action is the lateral
thrust of its axis as a fraction of ``thrust_max``, in ``[-1, 1]``.

How trials end (``Transition``): when a simulation leaves its bounds (at a sensor instant), the
learner of each axis that crossed is ``terminated`` with the reward's one-off penalty (7.4: -15,
7.5/7.6: -25, which the simulator puts on both loops of a failed simulation, ``Step.reward``) and
both learners of that simulation restart (the other one without a terminal update: it was not
at fault, and its reward is not used). When a simulation has stayed inside for ``success_time`` its
trial is closed (``ended``) and goes on from the same state: no restart, traces and noise go on.
The trial metrics of each learner are those of its own axis (``TRIAL_METRICS``), sampled at every
plant step from the true port-to-port error, its rate and the applied force. Every transition
carries the simulator's ``Step`` as its ``info``: the record the docking's hooks and policies
read (the recorder, the LQG filter).

``LateralErrorModel`` is the known model of a learner: the continuous-time dynamics of its
normalised errors under its normalised thrust, evaluated through the simulator's design model
``f`` (so ``df/du`` comes from autograd through the dynamics, docs/architecture.md#gradients-by-autograd): the nominal parameters,
never the plant's departures ``p.mismatch``. The error ``e = guidance - chaser``
falls under the chaser's acceleration: ``d(de/dt)/dt = -(y_dd)``; the guidance point's own motion
(the disturbance) is not in the model, nor is the attitude's share of ``e_p2p``.
"""

from __future__ import annotations

from typing import Protocol

import torch

from torch_ctrl.systems.docking import geometry
from torch_ctrl.systems.docking.simulator import DockingSim, Step
from torch_ctrl.systems.docking.trials import METRICS, IntervalStats
from torch_ctrl.systems.transition import Transition

TRIAL_METRICS = METRICS + ("success",)


class Loops(Protocol):
    """The control law of the six loops (``geometry.LOOPS``), built above this layer (the
    R-control PD array, ``torch_ctrl.classic.pd.PD``): a function of the errors and rates, with
    no state of its own (``LateralTrials`` computes it once per navigation output)."""

    def act(self, e: torch.Tensor, e_d: torch.Tensor) -> torch.Tensor:
        """Commands (P, 6) for the loops' errors and rates (P, 6)."""


def axis_onehots(population: int, dtype: torch.dtype, device: torch.device
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One-hot rows (2P, 12), (2P, 12), (2P, 6) picking each learner's lateral position, its
    rate and its force in the plant's state and input (learner ``2 i + a`` is axis ``a``)."""
    axis = torch.arange(2 * population, device=device) % 2
    lat = torch.arange(12, device=device)[geometry.LATERAL][axis]                    # 1 or 2
    eye12 = torch.eye(12, dtype=dtype, device=device)
    return eye12[lat], eye12[lat + 6], torch.eye(6, dtype=dtype, device=device)[lat]


class LateralErrorModel:
    """Known dynamics of the learners' normalised lateral errors, through the design ``f``: the
    plant protocol's physics (``torch_ctrl.systems.plant.Plant``) of a per-axis learner, whose
    trials are ``LateralTrials`` (the reward comes from the simulator's port-to-port error, not
    from the learner's state)."""

    action_dim = 1
    u_max = 1.0

    def __init__(self, sim: DockingSim, input_dim: int = 2) -> None:
        if input_dim not in (2, 4):
            raise ValueError(f"input_dim must be 2 or 4, got {input_dim}")
        self.sim, self.state_dim = sim, input_dim
        self.periodic = (False,) * input_dim
        self.state_low, self.state_high = [-1.0] * input_dim, [1.0] * input_dim
        p = sim.p
        self.error_bound, self.rate_bound, self.thrust = p.error_bound, p.rate_bound, p.thrust_max
        self._pos, self._vel, self._force = axis_onehots(sim.population, sim.dtype, sim.device)

    @property
    def dt(self) -> float:
        """The learner's step: the controller's, s."""
        return self.sim.p.controller_dt

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``dx/dt`` (2P, n) of the normalised errors ``x`` (2P, n) under thrust ``u`` (2P, 1)."""
        e, e_d = x[:, 0] * self.error_bound, x[:, 1] * self.rate_bound
        state = -e[:, None] * self._pos - e_d[:, None] * self._vel        # chaser vs guidance
        force = (u[:, 0] * self.thrust)[:, None] * self._force
        xd = self.sim.f(state, force)
        e_dd = -(xd * self._vel).sum(1)
        rate = x[:, 1] * (self.rate_bound / self.error_bound)
        accel = e_dd / self.rate_bound
        parts = [rate, accel]
        if self.state_dim == 4:
            parts += [x[:, 3] * (self.rate_bound / self.error_bound), accel]
        return torch.stack(parts, 1)


class LateralTrials:
    """Population environment of the lateral learners (module docstring).

    Args:
        sim: the docking simulator (``P`` simulations).
        loops: the control law of all six loops; its lateral commands are replaced by the learners'.
        input_dim: 2 (thesis 7.2) or 4 (eq. 7.1).
    """

    metrics = TRIAL_METRICS
    learners_per_simulation = 2
    host_clock = True   # the step decides on Python ticks: torch.compile does not trace it

    def __init__(self, sim: DockingSim, loops: Loops, input_dim: int = 2) -> None:
        if input_dim not in (2, 4):
            raise ValueError(f"input_dim must be 2 or 4, got {input_dim}")
        self.sim, self.loops, self.input_dim = sim, loops, input_dim
        self.P = 2 * sim.population
        self.dt = sim.p.controller_dt
        self.dtype, self.device = sim.dtype, sim.device
        self.trial = IntervalStats(self.P, sim.dtype, sim.device)
        self._no = torch.zeros(self.P, dtype=torch.bool, device=sim.device)
        self._x: torch.Tensor | None = None
        # the PD array's commands, computed once per navigation output (``sim.e`` is rebound
        # whenever it changes): (that ``sim.e``, range command, attitude commands)
        self._held: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None

    def axis_x(self) -> torch.Tensor:
        """Per-axis states (2P, input_dim): the normalised navigated errors of each axis."""
        sim, p, lat = self.sim, self.sim.p, geometry.LATERAL
        parts = [sim.e[:, lat] / p.error_bound, sim.e_d[:, lat] / p.rate_bound]
        if self.input_dim == 4:
            parts += [sim.e_p2p / p.error_bound, sim.e_p2p_d / p.rate_bound]
        return torch.stack(parts, -1).reshape(2 * sim.population, self.input_dim)

    def kernels(self) -> list[tuple[object, str, object]]:
        """The step's tensor kernels that ``trainer.compile`` compiles (the host keeps the
        clock): the simulator's. A controller step within a plant step stays eager: its few
        operations take less time than a compiled call (docs/performance.md)."""
        return self.sim.kernels()

    def _state(self) -> torch.Tensor:
        """Learner states (2P, input_dim): the normalised navigated errors of each axis."""
        return self.axis_x()

    @property
    def x(self) -> torch.Tensor:
        """The learner states (``_state``), recomputed after a plant step (between plant steps
        the navigation output is held, and so are the states)."""
        if self._x is None:
            self._x = self._state()
        return self._x

    @property
    def time(self) -> float:
        return self.sim.time

    def _hold(self, thrust: torch.Tensor) -> None:
        """The six loops' commands of this controller step, lateral thrust fractions
        ``thrust`` (P, 2) and the PD array's range and attitude commands (the same between
        navigation updates: computed once for each), held by the simulator."""
        sim = self.sim
        if self._held is None or self._held[0] is not sim.e:   # the navigation output moved
            cmd = self.loops.act(sim.e, sim.e_d)
            self._held = (sim.e, cmd[:, :1], cmd[:, 3:])
        _, range_cmd, attitude_cmd = self._held
        sim.hold(torch.cat([range_cmd, thrust * sim.p.thrust_max, attitude_cmd], 1))

    def _apply(self, thrust: torch.Tensor) -> Step:
        """One controller step of the plant with lateral thrust fractions ``thrust`` (P, 2)."""
        self._hold(thrust)
        step = self.sim.advance()
        if step.plant_step:
            self._x = None
        return step

    def _quiet(self, reward: torch.Tensor, step: Step) -> Transition:
        """The transition of a controller step within a plant step: the plant did not move,
        no trial ended."""
        no = self._no
        return Transition(reward, no, no, no, {}, step)

    def _trial_metrics(self, ended: torch.Tensor, failed: torch.Tensor
                       ) -> dict[str, torch.Tensor]:
        """The closed trials' metrics (empty when no trial ended); starts their next trial."""
        if not bool(ended.any()):
            return {}
        metrics = dict(self.trial.values())
        metrics["success"] = (~failed).to(self.dtype)
        metrics = {k: v.clone() for k, v in metrics.items()}
        self.trial.clear(ended)
        return metrics

    def step(self, u: torch.Tensor, active: torch.Tensor | None = None) -> Transition:
        """Apply the learners' thrust fractions ``u`` (2P, 1) for one controller step (every
        learner steps: the plant clock is shared, ``active`` is not used)."""
        sim = self.sim
        step = self._apply(u.reshape(sim.population, 2))
        reward = step.reward.reshape(self.P)      # the penalty where a bound was crossed
        if not step.plant_step:
            return self._quiet(reward, step)
        failed = step.failed.repeat_interleave(2)
        ended = (step.failed | step.succeeded).repeat_interleave(2)
        terminated = step.crossed.reshape(self.P)
        err = step.errors
        self.trial.add(err["e_real"].reshape(self.P, 1), err["e_real_d"].reshape(self.P, 1),
                       err["force"].reshape(self.P, 1), sim.p.plant_dt)
        return Transition(reward, ended, terminated, failed, self._trial_metrics(ended, failed),
                          step)

    def state_dict(self) -> dict:
        return {"sim": self.sim.state_dict(),
                "trial": {k: v.clone() for k, v in vars(self.trial).items()}}

    def load_state_dict(self, state: dict) -> None:
        self.sim.load_state_dict(state["sim"])
        self._x = None
        for k, v in state["trial"].items():
            setattr(self.trial, k, v.to(self.device).clone())
