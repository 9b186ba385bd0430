"""Tabular learners for a population of ``P`` independent learners (thesis sections 2.2-2.4).

Each learner owns a table with a leading population dimension (``V``: ``(P, S)``, ``Q``:
``(P, S, A)``) and accumulating eligibility traces of the same shape. ``act`` chooses the actions of
the batch, ``update`` applies one step of experience ``(x, u, r, x', u')`` to every learner whose
``active`` flag is 1. Terminal rows of the tables stay 0 (they are never traced), so
``max_u Q(x', u) = V(x') = 0`` when ``x'`` ends the episode; traces are cleared there.

- ``TDLambda``: TD(lambda) evaluation of a fixed policy, eq. (2.35)-(2.37); TD(0) (2.28) at
  lambda = 0.
- ``MonteCarlo``: first-visit Monte Carlo evaluation of a fixed policy (section 2.2.2, eq. 2.27),
  with a constant step or the sample average ``alpha_k = 1/k`` (which satisfies eq. 2.29).
- ``WatkinsQ``: Watkins' Q(lambda), eq. (2.38)-(2.40): traces cut to 0 after an exploratory action;
  one-step Q-learning at lambda = 0.
- ``SarsaLambda``: on-policy Sarsa(lambda) (Sutton and Barto 1998, section 7.5).
- ``PengQ``: Peng's Q(lambda) (Peng and Williams 1996), the hybrid the thesis leaves out of scope.
- ``DynaQ``: model-based planning (section 2.4, Sutton and Barto's tabular Dyna-Q): Q-learning on
  real steps (direct RL), a model learned from them, and planning steps on simulated experience.

The SOM-based Q-KOHEN of section 2.5 is in ``torch_ctrl.tabular.q_kohen``.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP
from torch_ctrl.systems.finite_mdp import sample_categorical
from torch_ctrl.tabular.policy import epsilon_greedy, pick, sample_policy
from torch_ctrl.tabular.uniforms import LEARNER_STREAM, PerLearnerUniforms


class TabularLearner:
    """Shared state and trace arithmetic of the tabular learners.

    Args:
        mdp: the MDP (its sizes shape the tables).
        population: number of independent learners ``P``.
        alpha, gamma, lam: learning rate (``None``: a per-state sample average, Monte Carlo
            only), discount factor and trace decay.
        table_shape: ``(S,)`` for state values, ``(S, A)`` for action values.
    """

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float | None, gamma: float,
                 lam: float, table_shape: tuple[int, ...]) -> None:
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


class PolicyEvaluation(TabularLearner):
    """A state-value learner ``V`` (``(P, S)``) of the fixed policy ``pi`` (``(S, A)``), whose
    actions it draws (eq. 2.7)."""

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float | None, gamma: float,
                 lam: float, pi: torch.Tensor) -> None:
        super().__init__(mdp, population, alpha, gamma, lam, (mdp.n_states,))
        self.pi = pi

    def act(self, x: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
        return sample_policy(self.pi[x], rand[:, 0])

    def values(self) -> torch.Tensor:
        return self.table


class TDLambda(PolicyEvaluation):
    """TD(lambda) evaluation of the fixed policy ``pi`` (``(S, A)``), eq. (2.35)-(2.37)."""

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        v = self.table
        delta = r + self.gamma * v[self.rows, x_next] - v[self.rows, x]  # (2.36)
        self._traced_update((x,), delta, active, ~done)


class MonteCarlo(PolicyEvaluation):
    """First-visit Monte Carlo evaluation of ``pi`` (thesis section 2.2.2).

    At the end of each episode every state ``x`` visited in it moves towards the return that
    followed its first visit at step ``t``, ``R_t = r_{t+1} + gamma r_{t+2} + ...`` (eq. 2.5):
    ``V(x) <- V(x) + alpha_k [R_t - V(x)]`` (eq. 2.27). ``alpha`` a number: a constant step;
    ``alpha=None``: ``alpha_k = 1/k`` for the ``k``-th episode that visits ``x``, the sample
    average of its first-visit returns (the step sizes of eq. 2.29).

    ``trace(x)`` holds ``gamma^(k - t)`` from the first visit on (the lambda = 1 trace of eq.
    2.35, set once rather than incremented on later visits), so the return of every visited
    state accumulates step by step: ``ret += trace * r``.
    """

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float | None, gamma: float,
                 pi: torch.Tensor) -> None:
        super().__init__(mdp, population, alpha, gamma, 1.0, pi)
        self.visited = torch.zeros_like(self.table, dtype=torch.bool)
        self.ret = torch.zeros_like(self.table)
        self.visits = torch.zeros_like(self.table)  # episodes that visited each state (1/k)

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        first = ~self.visited[self.rows, x]
        self.visited[self.rows, x] = True
        self.trace[self.rows, x] = torch.where(first, torch.ones_like(r),
                                               self.trace[self.rows, x])
        self.ret += self.trace * r.unsqueeze(-1)
        self.trace = self.trace * self.gamma
        learn = self.visited & (done & (active > 0)).unsqueeze(-1)
        self.visits += learn.to(self.visits)
        step = (self.alpha if self.alpha is not None
                else 1.0 / self.visits.clamp_min(1.0))
        self.table += torch.where(learn, step * (self.ret - self.table),
                                  torch.zeros_like(self.table))
        ended = done.unsqueeze(-1)
        self.visited &= ~ended
        self.ret = torch.where(ended, torch.zeros_like(self.ret), self.ret)
        self.trace = torch.where(ended, torch.zeros_like(self.trace), self.trace)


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


class DynaQ(WatkinsQ):
    """Dyna-Q (thesis section 2.4; Sutton and Barto 1998, section 9.2): every real step
    ``(x, u, r, x')`` is used twice, for direct reinforcement learning (one-step Q-learning, eq.
    2.39-2.40 with lambda = 0) and for model learning; then ``planning_steps`` simulated steps
    (indirect reinforcement learning, planning) each apply the same Q-learning backup to an
    experience drawn from the model.

    The model counts the transitions seen, ``N(x, u, x')``, and sums their rewards: a simulated
    step picks a state seen before and an action taken there (each uniformly), draws
    ``x' ~ N(x, u, .)`` and returns the mean reward of ``(x, u, x')``, the maximum-likelihood
    model (on a deterministic MDP, the last transition seen, as in Sutton and Barto's Dyna-Q).
    The three uniforms of each planning step come from the learner's own stream, seeded
    ``seed + i + LEARNER_STREAM`` for learner ``i``. ``planning_steps = 0`` is Q-learning.
    """

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float, gamma: float,
                 epsilon: float, planning_steps: int, seed: int) -> None:
        super().__init__(mdp, population, alpha, gamma, 0.0, epsilon)
        s, a = mdp.n_states, mdp.n_actions
        self.counts = torch.zeros(population, s, a, s, dtype=self.table.dtype,
                                  device=self.table.device)
        self.reward_sums = torch.zeros_like(self.counts)
        self.planning_steps = planning_steps
        self.planning = PerLearnerUniforms(seed + LEARNER_STREAM, population, 3 * planning_steps,
                                           device=self.table.device)

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        super().update(x, u, r, x_next, u_next, done, active)  # direct RL
        self.counts[self.rows, x, u, x_next] += active  # model learning
        self.reward_sums[self.rows, x, u, x_next] += active * r
        rand = self.planning.next()
        seen_pairs = self.counts.sum(-1) > 0                         # (P, S, A)
        for j in range(self.planning_steps):
            self._plan(rand[:, 3 * j:3 * j + 3], active, seen_pairs)

    def _plan(self, rand: torch.Tensor, active: torch.Tensor, seen_pairs: torch.Tensor) -> None:
        """One simulated step and its Q-learning backup for every active learner (an active
        learner has seen at least the real step just taken); ``seen_pairs``: the ``(x, u)``
        the model has seen, ``(P, S, A)``."""
        xs = pick(seen_pairs.any(-1), rand[:, 0])
        us = pick(seen_pairs[self.rows, xs], rand[:, 1])
        n = self.counts[self.rows, xs, us]                           # (P, S)
        xn = sample_categorical(n / n.sum(-1, keepdim=True), rand[:, 2])
        r = self.reward_sums[self.rows, xs, us, xn] / n[self.rows, xn]
        q = self.table
        delta = r + self.gamma * q[self.rows, xn].max(-1).values - q[self.rows, xs, us]
        self.table[self.rows, xs, us] += torch.where(active > 0, self.alpha * delta,
                                                     torch.zeros_like(delta))


ALGORITHMS = ("td_lambda", "monte_carlo", "watkins", "sarsa_lambda", "peng", "dyna_q")
PREDICTION = ("td_lambda", "monte_carlo")
TRACED = {"td_lambda": TDLambda, "watkins": WatkinsQ, "sarsa_lambda": SarsaLambda,
          "peng": PengQ}


def make_learner(algorithm: str, mdp: FiniteMDP, population: int, alpha: float | None,
                 gamma: float, lam: float | None = None, epsilon: float | None = None,
                 pi: torch.Tensor | None = None, planning_steps: int | None = None,
                 seed: int = 0) -> TabularLearner:
    """The learner named ``algorithm`` (one of ``ALGORITHMS``): the prediction learners
    (``PREDICTION``) need the evaluated policy ``pi``, the control learners ``epsilon``, the
    traced ones (``TRACED``) ``lam``, ``dyna_q`` ``planning_steps`` and the ``seed`` of its
    planning stream; ``alpha=None`` is the sample average of ``monte_carlo``."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm={algorithm!r} is unknown: must be one of {list(ALGORITHMS)}")
    if algorithm in TRACED and lam is None:
        raise ValueError(f"{algorithm} needs lam")
    if algorithm not in TRACED and lam is not None:
        raise ValueError(f"{algorithm} has no trace decay: pass no lam")
    if alpha is None and algorithm != "monte_carlo":
        raise ValueError(f"{algorithm} needs alpha (only monte_carlo averages)")
    if algorithm in PREDICTION:
        if pi is None:
            raise ValueError(f"{algorithm} evaluates a fixed policy: pass pi")
        if algorithm == "monte_carlo":
            return MonteCarlo(mdp, population, alpha, gamma, pi)
        return TDLambda(mdp, population, alpha, gamma, lam, pi)
    if epsilon is None:
        raise ValueError(f"{algorithm} needs epsilon")
    if algorithm == "dyna_q":
        if planning_steps is None:
            raise ValueError("dyna_q needs planning_steps")
        return DynaQ(mdp, population, alpha, gamma, epsilon, planning_steps, seed)
    return TRACED[algorithm](mdp, population, alpha, gamma, lam, epsilon)
