"""Fuzzy n-step Q-learning controller (a reconstruction of the thesis's original controllers, 7.1).

Fuzzy Q-learning after Glorennec and Jouffe: every rule ``r`` of a fuzzy partition of the
(normalised) state holds ``J`` candidate consequents ``a_{r j}`` (forces) with quality ``q_{r j}``.
For a state that fires rules with strengths ``w_r`` (summing to 1), each fired rule picks a
candidate ``j_r`` (greedy in ``q``, or at random with probability ``epsilon``) and

    u = sum_r w_r a_{r j_r},   Q(x, u) = sum_r w_r q_{r j_r},   V(x) = sum_r w_r max_j q_{r j}.

The n-step TD error of the step taken at ``t`` (the thesis's controllers were n-step TD),

    delta = sum_{k<n} gamma^k r_{t+k} + gamma^n V(x_{t+n}) - Q(x_t, u_t),

(truncated without bootstrap when the trial fails first) updates the chosen qualities,
``q_{r j_r} += eta delta w_r``. The candidates are the PD law at the rule's centre plus fixed
offsets, the PD candidate starting ``init_penalty`` above the others, so the greedy controller
starts as the PD law, exactly inside the unsaturated region (the bilinear interpolation of a
linear law is that law; where PD saturates the interpolated clamped corners fall short of the
limit, e.g. about 141 N instead of 150 N), and only moves away where another candidate has earned
a higher quality. The caller passes the running reward times the controller step (a reward
rate integrated over the step, consistent with ``gamma = exp(-dt / discount_time)``) and the
one-off failure penalty as it is.

Shapes: P learners, A independent axes (the y and z controllers), R rules, J candidates.
"""

from __future__ import annotations

import torch

from torch_ctrl.fuzzy.partition import TriangularGrid

RANDOM_BLOCK = 1024  # controller steps of exploration randomness drawn per learner at a time


class FuzzyQController:
    """A population of fuzzy n-step Q-learning controllers, one per learner and axis."""

    def __init__(self, grid: TriangularGrid, consequents: torch.Tensor, q0: torch.Tensor,
                 population: int, gamma: float, n_steps: int, learning_rate: float,
                 epsilon: float, explore_until: float, generators: list[torch.Generator]) -> None:
        self.grid = grid
        self.axes, self.n_rules, self.n_cand = consequents.shape
        self.cons = consequents.reshape(self.axes, -1).expand(population, -1, -1)  # (P, A, R*J)
        self.q = q0.reshape(self.axes, -1).expand(population, -1, -1).clone()       # (P, A, R*J)
        self.gamma, self.n, self.eta = gamma, n_steps, learning_rate
        self.epsilon, self.explore_until = epsilon, explore_until
        self._gens = generators
        dtype, dev = consequents.dtype, consequents.device
        lag = torch.arange(n_steps, device=dev)
        diff = lag[:, None] - lag[None, :]                     # l - m
        self._returns = torch.where(diff >= 0, gamma ** diff.clamp_min(0).to(dtype),
                                    torch.zeros((), dtype=dtype, device=dev))
        self._boot = gamma ** (n_steps - lag).to(dtype)          # gamma^(n - m)
        self._oldest = lag == 0
        p, a = population, self.axes
        self._flat = torch.zeros(p, a, n_steps, 4, dtype=torch.long, device=dev)
        self._w = torch.zeros(p, a, n_steps, 4, dtype=dtype, device=dev)
        self._r = torch.zeros(p, a, n_steps, dtype=dtype, device=dev)
        self._valid = torch.zeros(p, n_steps, dtype=torch.bool, device=dev)
        self._rand = torch.empty(0)
        self._rand_at = 0
        self._fired: tuple[torch.Tensor, torch.Tensor] | None = None
        self._last: tuple[torch.Tensor, torch.Tensor] | None = None

    def epsilon_at(self, time: float) -> float:
        """Exploration probability, decaying linearly to 0 at ``explore_until`` (thesis 7.3)."""
        return self.epsilon * max(0.0, 1.0 - time / self.explore_until)

    def greedy(self, x: torch.Tensor) -> torch.Tensor:
        """Greedy action (P, A) at normalised state ``x`` (P, A, 2)."""
        idx, w = self.grid(x)
        j = self._qualities(idx).argmax(-1)
        return (w * self.cons.gather(2, self._flatten(idx, j).flatten(2)).view_as(w)).sum(-1)

    def act(self, x: torch.Tensor, time: float) -> torch.Tensor:
        """Action (P, A) at normalised state ``x`` (P, A, 2); explores with ``epsilon_at(time)``."""
        idx, w = self._fired if self._fired is not None else self.grid(x)
        self._fired = None              # the rules of x_next, computed once in learn
        j = self._qualities(idx).argmax(-1)
        eps = self.epsilon_at(time)
        if eps > 0:
            rnd = self._draw()
            j = torch.where(rnd[..., 0] < eps, (rnd[..., 1] * self.n_cand).long()
                            .clamp_max(self.n_cand - 1), j)
        flat = self._flatten(idx, j)
        self._last = (flat, w)
        return (w * self.cons.gather(2, flat.flatten(2)).view_as(w)).sum(-1)

    def learn(self, reward: torch.Tensor, done: torch.Tensor, x_next: torch.Tensor) -> None:
        """n-step TD update after the step of the last ``act``: ``reward`` (P, A), ``done`` (P,)
        (the trial failed: no bootstrap, the buffer restarts), ``x_next`` (P, A, 2)."""
        flat, w = self._last
        self._flat = torch.cat([self._flat[:, :, 1:], flat[:, :, None]], 2)
        self._w = torch.cat([self._w[:, :, 1:], w[:, :, None]], 2)
        self._r = torch.cat([self._r[:, :, 1:], reward[:, :, None]], 2)
        self._valid = torch.cat([self._valid[:, 1:], torch.ones_like(self._valid[:, :1])], 1)
        idx_n, w_n = self._fired = self.grid(x_next)
        v_next = (w_n * self._qualities(idx_n).amax(-1)).sum(-1)                     # (P, A)
        target = ((self._r[..., None] * self._returns).sum(-2)
                  + (~done)[:, None, None] * v_next[..., None] * self._boot)
        q_taken = (self._w * self.q.gather(2, self._flat.flatten(2)).view_as(self._w)).sum(-1)
        update = self._valid & (done[:, None] | self._oldest)                         # (P, n)
        delta = (target - q_taken) * update[:, None, :]
        self.q.scatter_add_(2, self._flat.flatten(2), (self.eta * delta[..., None] * self._w)
                            .flatten(2))
        self._valid = self._valid & ~done[:, None]
        self._r = self._r * self._valid[:, None, :]

    def _qualities(self, idx: torch.Tensor) -> torch.Tensor:
        """Qualities (P, A, 4, J) of the fired rules ``idx`` (P, A, 4)."""
        cand = torch.arange(self.n_cand, device=idx.device)
        flat = (idx[..., None] * self.n_cand + cand).flatten(2)
        return self.q.gather(2, flat).view(*idx.shape, self.n_cand)

    def _flatten(self, idx: torch.Tensor, j: torch.Tensor) -> torch.Tensor:
        return idx * self.n_cand + j

    def _draw(self) -> torch.Tensor:
        """Uniforms (P, A, 4, 2) of the next step, from each learner's own generator."""
        if self._rand_at >= self._rand.shape[0]:
            self._rand = torch.stack([torch.rand(RANDOM_BLOCK, self.axes, 4, 2, generator=g,
                                                 dtype=torch.float64) for g in self._gens], 1)
            self._rand = self._rand.to(self.q)
            self._rand_at = 0
        self._rand_at += 1
        return self._rand[self._rand_at - 1]

    # ------------------------------------------------------------------ checkpoints
    _STATE = ("q", "_flat", "_w", "_r", "_valid", "_rand", "_rand_at", "_fired", "_last")

    def state_dict(self) -> dict:
        """Qualities, n-step buffers, the pending rule firings and the exploration stream."""
        clone = lambda v: (tuple(t.clone() for t in v) if isinstance(v, tuple)  # noqa: E731
                           else v.clone() if isinstance(v, torch.Tensor) else v)
        return {**{k: clone(getattr(self, k)) for k in self._STATE},
                "generators": [g.get_state() for g in self._gens]}

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            v = state[k]
            setattr(self, k, tuple(t.clone() for t in v) if isinstance(v, tuple)
                    else v.clone() if isinstance(v, torch.Tensor) else v)
        for g, s in zip(self._gens, state["generators"]):
            g.set_state(s)
