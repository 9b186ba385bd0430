"""Tabular temporal-difference learners for a population of ``P`` independent learners
(thesis sections 2.2.3 and 2.3).

Each learner owns a table with a leading population dimension (``V``: ``(P, S)``, ``Q``:
``(P, S, A)``) and accumulating eligibility traces of the same shape. ``act`` chooses the actions of
the batch, ``update`` applies one step of experience ``(x, u, r, x', u')`` to every learner whose
``active`` flag is 1. Terminal rows of the tables stay 0 (they are never traced), so
``max_u Q(x', u) = V(x') = 0`` when ``x'`` ends the episode; traces are cleared there.

- ``TDLambda``: TD(lambda) evaluation of a fixed policy, eq. (2.35)-(2.37); TD(0) (2.28) at
  lambda = 0.
- ``WatkinsQ``: Watkins' Q(lambda), eq. (2.38)-(2.40): traces cut to 0 after an exploratory action;
  one-step Q-learning at lambda = 0.
- ``SarsaLambda``: on-policy Sarsa(lambda) (Sutton and Barto 1998, section 7.5).
- ``PengQ``: Peng's Q(lambda) (Peng and Williams 1996), the hybrid the thesis leaves out of scope.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP
from torch_ctrl.tabular.policy import epsilon_greedy, sample_policy


class TabularLearner:
    """Shared state and trace arithmetic of the tabular learners.

    Args:
        mdp: the MDP (its sizes shape the tables).
        population: number of independent learners ``P``.
        alpha, gamma, lam: learning rate, discount factor and trace decay.
        table_shape: ``(S,)`` for state values, ``(S, A)`` for action values.
    """

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float, gamma: float, lam: float,
                 table_shape: tuple[int, ...]) -> None:
        dtype, device = mdp.transitions.dtype, mdp.transitions.device
        self.alpha, self.gamma, self.lam = alpha, gamma, lam
        self.table = torch.zeros(population, *table_shape, dtype=dtype, device=device)
        self.trace = torch.zeros_like(self.table)
        self.rows = torch.arange(population, device=device)

    @property
    def population(self) -> int:
        return self.table.shape[0]

    def _broadcast(self, per_learner: torch.Tensor) -> torch.Tensor:
        return per_learner.view(-1, *([1] * (self.table.dim() - 1)))

    def _traced_update(self, index: tuple[torch.Tensor, ...], delta: torch.Tensor,
                       active: torch.Tensor, keep: torch.Tensor) -> None:
        """``e(index) += 1`` (2.35/2.38), ``table += alpha delta e`` (2.37/2.40), then
        ``e <- gamma lambda e`` where ``keep`` is true and ``e <- 0`` elsewhere."""
        self.trace[(self.rows, *index)] += active
        self.table += self.alpha * self._broadcast(delta) * self.trace
        self.trace = self.trace * (self.gamma * self.lam) * self._broadcast(keep.to(self.trace))

    def act(self, x: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
        """Actions ``(P,)`` in states ``x`` from uniforms ``rand`` (``(P, 2)``)."""
        raise NotImplementedError

    def update(self, x: torch.Tensor, u: torch.Tensor, r: torch.Tensor, x_next: torch.Tensor,
               u_next: torch.Tensor, done: torch.Tensor, active: torch.Tensor) -> None:
        """Learn from one step of every learner (``active``: ``(P,)`` 1.0 or 0.0)."""
        raise NotImplementedError

    def values(self) -> torch.Tensor:
        """State values ``(P, S)``: ``V`` itself, or ``max_u Q(x, u)``."""
        raise NotImplementedError


class TDLambda(TabularLearner):
    """TD(lambda) evaluation of the fixed policy ``pi`` (``(S, A)``), eq. (2.35)-(2.37)."""

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float, gamma: float, lam: float,
                 pi: torch.Tensor) -> None:
        super().__init__(mdp, population, alpha, gamma, lam, (mdp.n_states,))
        self.pi = pi

    def act(self, x: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
        return sample_policy(self.pi[x], rand[:, 0])

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        v = self.table
        delta = r + self.gamma * v[self.rows, x_next] - v[self.rows, x]  # (2.36)
        self._traced_update((x,), delta, active, ~done)

    def values(self) -> torch.Tensor:
        return self.table


class ControlLearner(TabularLearner):
    """An action-value learner with epsilon-greedy behaviour (2.26)."""

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float, gamma: float, lam: float,
                 epsilon: float) -> None:
        super().__init__(mdp, population, alpha, gamma, lam, (mdp.n_states, mdp.n_actions))
        self.epsilon = epsilon

    def act(self, x: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
        return epsilon_greedy(self.table[self.rows, x], self.epsilon, rand[:, 0], rand[:, 1])

    def values(self) -> torch.Tensor:
        return self.table.max(-1).values


class WatkinsQ(ControlLearner):
    """Watkins' Q(lambda), eq. (2.38)-(2.40); Q-learning when ``lam = 0``."""

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        q = self.table
        best_next = q[self.rows, x_next].max(-1).values
        greedy_next = q[self.rows, x_next, u_next] == best_next  # u' ties for the max: u* = u'
        delta = r + self.gamma * best_next - q[self.rows, x, u]  # (2.39)
        self._traced_update((x, u), delta, active, greedy_next & ~done)


class SarsaLambda(ControlLearner):
    """Sarsa(lambda): ``delta = r + gamma Q(x', u') - Q(x, u)`` with accumulating traces."""

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        q = self.table
        delta = r + self.gamma * q[self.rows, x_next, u_next] - q[self.rows, x, u]
        self._traced_update((x, u), delta, active, ~done)


class PengQ(ControlLearner):
    """Peng's Q(lambda) (Peng and Williams 1996): traced pairs learn from
    ``r + gamma V(x') - V(x)``, the current pair from the one-step Q-learning error, and traces are
    never cut; ``V(x) = max_u Q(x, u)``."""

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        q = self.table
        target = r + self.gamma * q[self.rows, x_next].max(-1).values
        delta_pair = target - q[self.rows, x, u]
        delta_traced = target - q[self.rows, x].max(-1).values
        self.trace = self.trace * (self.gamma * self.lam)
        self.table += self.alpha * self._broadcast(delta_traced) * self.trace
        self.table[self.rows, x, u] += self.alpha * delta_pair * active
        self.trace[self.rows, x, u] += active
        self.trace = self.trace * self._broadcast((~done).to(self.trace))


ALGORITHMS = ("td_lambda", "watkins", "sarsa_lambda", "peng")
CONTROL = {"watkins": WatkinsQ, "sarsa_lambda": SarsaLambda, "peng": PengQ}


def make_learner(algorithm: str, mdp: FiniteMDP, population: int, alpha: float, gamma: float,
                 lam: float, epsilon: float | None = None,
                 pi: torch.Tensor | None = None) -> TabularLearner:
    """The learner named ``algorithm`` (one of ``ALGORITHMS``): ``td_lambda`` needs the evaluated
    policy ``pi``, the control learners ``epsilon``."""
    if algorithm == "td_lambda":
        if pi is None:
            raise ValueError("td_lambda evaluates a fixed policy: pass pi")
        return TDLambda(mdp, population, alpha, gamma, lam, pi)
    if algorithm not in CONTROL:
        raise ValueError(f"algorithm={algorithm!r} is unknown: must be one of {list(ALGORITHMS)}")
    if epsilon is None:
        raise ValueError(f"{algorithm} needs epsilon")
    return CONTROL[algorithm](mdp, population, alpha, gamma, lam, epsilon)
