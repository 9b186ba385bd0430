"""Q-KOHEN: Q-learning in a self-organising map of state-action pairs (thesis section 2.5, after
Touzet; the SOM of sections 4.1-4.2).

"The neurons of the SOM represent state-action pairs. The SOM takes the state-action pairs as
inputs" (2.5): neuron ``i`` of a lattice holds a reference vector ``m_i`` in the space of
state-action inputs ``z(x, u) = (state coordinates of x, move of u)`` (``FiniteMDP``'s
``state_coordinates`` and ``action_coordinates``) and an action value ``q_i``. The pair
``(x, u)`` is quantized to its winner ``c(x, u)``, the nearest reference vector (eq. 4.2), and
``Q(x, u) = q_c(x, u)``; several pairs sharing a neuron is the map's quantization error (2.5:
"an extra quantization error that degrades the system performance").

One step ``(x, u, r, x')`` with winner ``c = c(x, u)`` and the Gaussian neighbourhood
``n_ci = exp(-||r_c - r_i||^2 / (2 sigma(k)^2))`` of the lattice (eq. 4.4, 4.6) does

- neighbourhood Q-learning: ``q_i <- q_i + alpha n_ci [r + gamma max_u' Q(x', u') - q_i]``
  (eq. 2.39-2.40 with lambda = 0 at the winner, spread to its lattice neighbours);
- Kohonen's update of the map: ``m_i <- m_i + alpha_m(k) n_ci [z(x, u) - m_i]`` (eq. 4.3 with
  ``h_ci = alpha_m(k) n_ci``, eq. 4.6),

where ``sigma(k)`` and ``alpha_m(k)`` decrease exponentially over the learner's first ``som_steps``
steps and then stay at their end values. Once ``sigma`` is small (``n_ci`` about 0 for
``i != c``) and every non-terminal pair has a neuron of its own, this is tabular Q-learning and
converges to ``Q*``. The initial reference vectors are uniform in the box spanned by the inputs,
drawn from learner ``i``'s own stream (seed ``seed + i + LEARNER_STREAM``).
"""

from __future__ import annotations

import torch

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.schedules import Schedule
from torch_ctrl.systems.finite_mdp import FiniteMDP
from torch_ctrl.tabular.learners import ControlLearner
from torch_ctrl.tabular.uniforms import LEARNER_STREAM


def pair_inputs(mdp: FiniteMDP) -> torch.Tensor:
    """The SOM inputs ``z(x, u)``: state coordinates next to the action's move, ``(S, A, d)``."""
    if mdp.state_coordinates is None or mdp.action_coordinates is None:
        raise ValueError("Q-KOHEN needs an MDP with state_coordinates and action_coordinates")
    s, a = mdp.n_states, mdp.n_actions
    return torch.cat((mdp.state_coordinates.unsqueeze(1).expand(s, a, -1),
                      mdp.action_coordinates.unsqueeze(0).expand(s, a, -1)), dim=-1)


class QKohen(ControlLearner):
    """Q-KOHEN for a population (module docstring).

    Args:
        lattice: the map's lattice of ``M`` neurons.
        width: the kernel width ``sigma(k)`` (eq. 4.6), in lattice units.
        som_alpha: the map's learning rate ``alpha_m(k)`` (eq. 4.3, 4.6).
        som_steps: steps over which both decrease from their start to their end values.
        seed: learner ``i`` draws its initial map from seed ``seed + i + LEARNER_STREAM``.

    Attributes:
        weights: reference vectors ``m_i``, ``(P, M, d)``.
        q: neuron action values ``q_i``, ``(P, M)``.
        winners: ``c(x, u)`` per learner, ``(P, S, A)``; ``table`` is ``q`` read through it,
            with terminal rows 0.
        steps: steps each learner has learned from, ``(P,)``.
    """

    def __init__(self, mdp: FiniteMDP, population: int, alpha: float, gamma: float,
                 epsilon: float, lattice: Lattice, width: Schedule, som_alpha: Schedule,
                 som_steps: int, seed: int) -> None:
        super().__init__(mdp, population, alpha, gamma, 0.0, epsilon)
        dtype, device = self.table.dtype, self.table.device
        self.inputs = pair_inputs(mdp).to(device, dtype)
        self.inner = ~mdp.terminal
        seen = self.inputs[self.inner].flatten(0, -2)
        low, high = seen.min(0).values, seen.max(0).values
        draws = torch.stack([
            torch.rand(lattice.size, seen.shape[-1], dtype=torch.float64,
                       generator=torch.Generator().manual_seed(seed + i + LEARNER_STREAM))
            for i in range(population)]).to(device, dtype)
        self.weights = low + (high - low) * draws
        self.q = torch.zeros(population, lattice.size, dtype=dtype, device=device)
        self.lattice_d2 = lattice.distances2(dtype, device)
        self.width = width.values(som_steps).to(device, dtype)
        self.som_alpha = som_alpha.values(som_steps).to(device, dtype)
        self.steps = torch.zeros(population, dtype=torch.long, device=device)
        self.winners = torch.zeros(population, mdp.n_states, mdp.n_actions, dtype=torch.long,
                                   device=device)
        self.quantize()

    def quantize(self) -> None:
        """Winners ``c(x, u)`` of every pair (eq. 4.2) and the table they give (after a change
        of ``weights`` or ``q``)."""
        d2 = ((self.inputs.unsqueeze(0).unsqueeze(-2)
               - self.weights.unsqueeze(1).unsqueeze(1)) ** 2).sum(-1)  # (P, S, A, M)
        self.winners = d2.argmin(-1)
        table = torch.gather(self.q, 1, self.winners.flatten(1)).view_as(self.table)
        self.table = torch.where(self.inner.view(1, -1, 1), table, torch.zeros_like(table))

    def neighbourhood(self, winner: torch.Tensor) -> torch.Tensor:
        """``n_ci = exp(-||r_c - r_i||^2 / (2 sigma(k)^2))`` of each learner's winner ``c``
        (eq. 4.6 without its learning rate), ``(P, M)``."""
        sigma = self.width[self.steps.clamp_max(self.width.shape[0] - 1)]
        return torch.exp(self.lattice_d2[winner] * (-0.5 / sigma.square()).unsqueeze(-1))

    def update(self, x, u, r, x_next, u_next, done, active) -> None:
        target = r + self.gamma * self.table[self.rows, x_next].max(-1).values  # (2.39)
        c = self.winners[self.rows, x, u]
        n = self.neighbourhood(c) * active.unsqueeze(-1)
        self.q += self.alpha * n * (target.unsqueeze(-1) - self.q)
        rate = self.som_alpha[self.steps.clamp_max(self.som_alpha.shape[0] - 1)]
        z = self.inputs[x, u]                                                   # (P, d)
        self.weights += (rate.unsqueeze(-1) * n).unsqueeze(-1) * (z.unsqueeze(1) - self.weights)
        self.steps += (active > 0).long()
        self.quantize()

    def shared_pairs(self) -> torch.Tensor:
        """Per learner, the non-terminal state-action pairs whose winner also wins another
        non-terminal pair (aliased pairs: 0 when the map resolves every pair), ``(P,)``."""
        winners = self.winners[:, self.inner].flatten(1)                        # (P, pairs)
        same = winners.unsqueeze(-1) == winners.unsqueeze(-2)
        return (same.sum(-1) > 1).sum(-1)
