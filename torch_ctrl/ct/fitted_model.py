"""A control-affine model fitted to the population's transitions (``model=fitted``; docs/fvi.md,
"Models fitted to data"): the model-based path of issue 32, beside the thesis's online learned
models (``ct.learned_model``, updated by LMS along one trajectory).

Each learner holds an ensemble of ``E`` members, member ``e`` the tanh network

    f_e(x, u) = s * (a_e(x) + B_e(x) u / u_max),

``a_e`` and ``B_e`` the ``n + n m`` outputs of one MLP over the state (periodic states as
cos/sin), ``s`` a per-dimension scale of the state derivative set from the data at the first
fit. The output layers start at zero, so an unfitted model has no gain and the first actions
are the exploration alone. The model is the ensemble mean ``f = mean_e f_e``; its gain
``df/du = s B(x) / u_max`` is what the value-gradient policy needs (eq. 3.20, ``gain_vjp``).
A prediction of the next state integrates a member over the plant's ``dt`` with the action held
(``integrator``: ``euler``, then the network learns the step's mean derivative, or ``rk4``), the
model's next state is the members' mean, and the fit minimises, by minibatch Adam over the
replay buffer, the squared error of every member's prediction against the observed next state
(periodic differences wrapped), each dimension in units of ``s dt``, each member on its own
minibatch. The members differ by their initial weights and their data; where they disagree
(``disagreement``: the standard deviation over members of the predicted next state, in the same
units, averaged over dimensions) the model is unsure, and the value target says so: its reward
rate is lowered by ``model.uncertainty_penalty`` times the disagreement in units of the reward
rates' RMS in the data (``doubt``; MOPO's choice, Yu et al. 2020).

Every learner's members use only that learner's generator and data: the population contract.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import torch

from torch_ctrl.approximators.base import wrap_angle
from torch_ctrl.approximators.mlp import MLP
from torch_ctrl.ct.replay import ReplayBuffer
from torch_ctrl.systems.plant import rk4

INTEGRATORS = ("euler", "rk4")


class FittedNetwork:
    """What the fitted dynamics and the fitted reward share: a population MLP (``network``), an
    output scale set from the data at the first fit (``set_scale``), and the minibatch fit of
    its per-learner loss (``loss``) over the replay buffer."""

    network: MLP
    scale: torch.Tensor
    fitted: bool
    P: int

    def parameters(self) -> Iterator[torch.nn.Parameter]:
        return self.network.parameters()

    def set_scale(self, buffer: ReplayBuffer, generators: Sequence[torch.Generator]) -> None:
        raise NotImplementedError

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(P,)``: each learner's mean squared error on ``batch``, in the scale's units."""
        raise NotImplementedError

    batch_factor = 1     # transitions drawn per minibatch, in units of ``batch``

    def train_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The loss a fit step minimises (``batch_factor`` times the minibatch drawn)."""
        return self.loss(batch)

    def error(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``loss`` without gradients (a held-out batch)."""
        with torch.no_grad():
            return self.loss(batch)

    def fit(self, buffer: ReplayBuffer, optimizer: torch.optim.Optimizer, steps: int,
            batch: int, generators: Sequence[torch.Generator]) -> torch.Tensor:
        """``steps`` minibatch steps of ``optimizer`` on ``loss``, each learner's minibatches from
        its own generator (the scale set at the first fit). Returns each learner's loss at the
        last step ``(P,)``."""
        if not self.fitted:
            self.set_scale(buffer, generators)
            self.fitted = True
        loss = torch.zeros(self.P)
        for _ in range(steps):
            per_learner = self.train_loss(buffer.sample(generators, batch * self.batch_factor))
            optimizer.zero_grad(set_to_none=True)
            per_learner.sum().backward()       # a sum: each learner's gradient its own
            optimizer.step()
            loss = per_learner.detach().cpu()
        return loss

    def state_dict(self) -> dict:
        return {"network": self.network.state_dict(), "scale": self.scale,
                "fitted": self.fitted}

    def load_state_dict(self, state: dict) -> None:
        self.network.load_state_dict(state["network"])
        self.scale = state["scale"].clone()
        self.fitted = bool(state["fitted"])


class FittedModel(FittedNetwork):
    """``P`` learners' ensembles of ``E`` control-affine networks (module docstring).

    Args:
        population, members: ``P``, ``E``.
        low, high, periodic: the state region (the networks' input scaling) and the angles.
        action_dim, u_max: ``m`` and the action bound.
        dt: the plant's step, s.
        hidden: the MLP's tanh widths.
        integrator: ``"euler"`` or ``"rk4"``.
        generators: one per learner: member ``e`` of learner ``i`` is drawn from generator
            ``i`` after members ``0..e-1``.
    """

    learns = False          # not updated by the TD learner's step: fitted in batches (``fit``)

    def __init__(self, population: int, members: int, low: Sequence[float],
                 high: Sequence[float], periodic: Sequence[bool], action_dim: int, u_max: float,
                 dt: float, hidden: Sequence[int], integrator: str,
                 generators: Sequence[torch.Generator], dtype: torch.dtype,
                 device: torch.device) -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if members < 1:
            raise ValueError(f"members must be >= 1, got {members}")
        n, m = len(low), action_dim
        self.P, self.E, self.state_dim, self.action_dim = population, members, n, m
        self.u_max, self.dt, self.integrator = float(u_max), float(dt), integrator
        self.periodic = torch.tensor(list(periodic), dtype=torch.bool, device=device)
        self.network = MLP(population * members, low, high, out_dim=n + n * m, hidden=hidden,
                           periodic=periodic, output_init="zero").to(dtype).to(device)
        self.network.reset_parameters([g for g in generators for _ in range(members)])
        self.scale = torch.ones(population, n, dtype=dtype, device=device)
        self.reward_rms = torch.ones(population, dtype=dtype, device=device)
        self.fitted = False
        self._last: tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]] | None = None

    # --- the dynamics -----------------------------------------------------------------------
    def _decode(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The networks' outputs ``(P, E, B, n + n m)`` as every member's ``s a_e``
        ``(P, E, B, n)`` and ``s B_e / u_max`` ``(P, E, B, n, m)``."""
        n, m = self.state_dim, self.action_dim
        s = self.scale[:, None, None, :]
        return s * out[..., :n], s[..., None] * out[..., n:].view(*out.shape[:-1], n, m) \
            / self.u_max

    def _outputs(self, xe: torch.Tensor) -> torch.Tensor:
        """The networks at member ``e``'s states ``xe[:, e]`` ``(P, E, B, n)``."""
        flat = xe.reshape(self.P * self.E, -1, self.state_dim)
        return self.network(flat).view(self.P, self.E, flat.shape[1], -1)

    def drift_and_gain(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's ``s a_e(x)`` ``(P, E, B, n)`` and ``s B_e(x) / u_max``
        ``(P, E, B, n, m)`` at ``x (P, ..., n)`` (``B`` the flattened ``...``). Outside autograd
        the last state's are kept: a roll-out asks for the gain, the step and the disagreement
        at each state."""
        last = self._last
        if last is not None and last[0] is x and not torch.is_grad_enabled():
            return last[1]
        xe = x.reshape(self.P, 1, -1, self.state_dim).expand(-1, self.E, -1, -1)
        result = self._decode(self._outputs(xe))
        self._last = None if torch.is_grad_enabled() else (x, result)
        return result

    def member_derivatives(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``f_e(x, u)`` of every member: ``(P, E, B, n)``."""
        a, b = self.drift_and_gain(x)
        um = u.reshape(self.P, 1, -1, self.action_dim)
        return a + (b @ um[..., None])[..., 0]

    def predict(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The ensemble mean ``f(x, u)`` in ``x``'s shape ``(P, ..., n)``."""
        return self.member_derivatives(x, u).mean(1).reshape(x.shape)

    f = predict

    def gain_vjp(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """``(df/du)^T a`` ``(P, ..., m)`` for a covector ``a (P, ..., n)`` (eq. 3.20): the
        control-affine gain itself, no backward pass."""
        with torch.no_grad():
            _, b = self.drift_and_gain(x)
            g = (b.mean(1) * a.detach().reshape(self.P, -1, self.state_dim, 1)).sum(-2)
        return g.reshape(*x.shape[:-1], self.action_dim)

    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The state after ``dt`` with ``u`` held, the mean of the members' predictions:
        ``(P, ..., n)``."""
        return self.member_steps(x, u).mean(1).reshape(x.shape)

    def member_steps(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Every member's state after ``dt`` with ``u`` held, all from the same states
        ``x (P, ..., n)``: ``(P, E, B, n)``."""
        if self.integrator == "euler":
            return x.reshape(self.P, 1, -1, self.state_dim) + self.dt * \
                self.member_derivatives(x, u)
        return self.own_steps(
            x.reshape(self.P, 1, -1, self.state_dim).expand(-1, self.E, -1, -1),
            u.reshape(self.P, 1, -1, self.action_dim).expand(-1, self.E, -1, -1))

    def own_steps(self, xe: torch.Tensor, ue: torch.Tensor) -> torch.Tensor:
        """Member ``e``'s state after ``dt`` from its own states ``xe[:, e]`` ``(P, E, B, n)``
        with ``ue[:, e]`` held."""

        def f(xx: torch.Tensor, uu: torch.Tensor) -> torch.Tensor:   # members on their own
            a, b = self._decode(self._outputs(xx))
            return a + (b @ uu[..., None])[..., 0]

        if self.integrator == "euler":
            return xe + self.dt * f(xe, ue)
        return rk4(f, xe, ue, self.dt)

    def disagreement(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The members' spread of the next state, in units of ``s dt``, averaged over the
        dimensions: ``(P, ...)`` (0 with one member)."""
        if self.E == 1:
            return x.new_zeros(x.shape[:-1])
        steps = self.member_steps(x, u)
        spread = steps.std(1) / (self.scale[:, None, :] * self.dt)
        return spread.mean(-1).reshape(x.shape[:-1])

    # --- the fit ----------------------------------------------------------------------------
    def _residual(self, predicted: torch.Tensor, observed: torch.Tensor) -> torch.Tensor:
        """``predicted - observed`` ``(P, E, B, n)`` (``observed`` per member, or ``(P, B, n)``
        for all), periodic dimensions wrapped, in units of ``s dt``."""
        d = predicted - (observed if observed.dim() == 4 else observed[:, None])
        d = torch.where(self.periodic, wrap_angle(d), d)
        return d / (self.scale[:, None, None, :] * self.dt)

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(P,)``: every member's mean squared residual (``_residual``) on ``batch`` (the
        replay buffer's ``sample``), averaged over members and dimensions."""
        r = self._residual(self.member_steps(batch["x"], batch["u"]), batch["x_next"])
        return (r ** 2).mean((1, 2, 3))

    @property
    def batch_factor(self) -> int:
        return self.E

    def train_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``loss`` with each member on its own minibatch (``E`` minibatches drawn): the members
        differ by their data as well as their start (a bootstrap of the buffer)."""
        own = {k: v.reshape(self.P, self.E, -1, *v.shape[2:]) for k, v in batch.items()}
        r = self._residual(self.own_steps(own["x"], own["u"]), own["x_next"])
        return (r ** 2).mean((1, 2, 3))

    def set_scale(self, buffer: ReplayBuffer, generators: Sequence[torch.Generator],
                  n: int = 4096) -> None:
        """``s``: each dimension's RMS finite-difference derivative over the learner's
        transitions (at least 1e-3 of the largest, so a still dimension does not divide by 0);
        and the reward rates' RMS, the unit of the doubt (``doubt``)."""
        batch = buffer.sample(generators, n)
        d = batch["x_next"] - batch["x"]
        d = torch.where(self.periodic, wrap_angle(d), d) / self.dt
        rms = (d ** 2).mean(1).sqrt()
        self.scale = torch.maximum(rms, 1e-3 * rms.amax(-1, keepdim=True)).clamp(min=1e-9)
        self.reward_rms = (batch["r"] ** 2).mean(1).sqrt().clamp(min=1e-9)

    def doubt(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The disagreement in units of the learner's reward rates (their RMS in the data):
        ``(P, ...)``, what ``model.uncertainty_penalty`` weighs against the reward rate."""
        d = self.disagreement(x, u)
        return d * self.reward_rms.view(self.P, *[1] * (d.dim() - 1))

    def state_dict(self) -> dict:
        return {**super().state_dict(), "reward_rms": self.reward_rms}

    def fit(self, buffer: ReplayBuffer, optimizer: torch.optim.Optimizer, steps: int,
            batch: int, generators: Sequence[torch.Generator]) -> torch.Tensor:
        self._last = None                  # the weights change: no kept outputs
        return super().fit(buffer, optimizer, steps, batch, generators)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.reward_rms = state["reward_rms"].clone()
        self._last = None


class FittedReward(FittedNetwork):
    """A reward rate ``r(x, u)`` fitted to the transitions' rewards, for a plant that does not
    give its own (a Gymnasium environment without ``env.design``): one tanh MLP per learner over
    ``(x, u)``, its output in units of the rates' RMS (set at the first fit), by minibatch Adam
    on the squared error."""

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float],
                 periodic: Sequence[bool], action_dim: int, u_max: float,
                 hidden: Sequence[int], generators: Sequence[torch.Generator],
                 dtype: torch.dtype, device: torch.device) -> None:
        m = action_dim
        self.P = population
        self.network = MLP(population, [*low, *[-u_max] * m], [*high, *[u_max] * m],
                           hidden=hidden, periodic=[*periodic, *[False] * m],
                           output_init="zero").to(dtype).to(device)
        self.network.reset_parameters(generators)
        self.scale = torch.ones(population, 1, dtype=dtype, device=device)
        self.fitted = False

    def __call__(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``r(x, u)`` ``(P, ...)`` for ``x (P, ..., n)``, ``u (P, ..., m)``."""
        z = torch.cat([x, u], -1)
        flat = z.reshape(self.P, -1, z.shape[-1])
        return (self.network(flat)[..., 0] * self.scale).reshape(x.shape[:-1])

    reward = __call__        # a design's member name (``_ct_build.reward_rate``)

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(P,)``: the mean squared error on ``batch`` in units of the rates' RMS."""
        return (((self(batch["x"], batch["u"]) - batch["r"]) / self.scale) ** 2).mean(1)

    def set_scale(self, buffer: ReplayBuffer, generators: Sequence[torch.Generator],
                  n: int = 4096) -> None:
        """The rates' RMS over the learner's transitions."""
        r = buffer.sample(generators, n)["r"]
        self.scale = (r ** 2).mean(1, keepdim=True).sqrt().clamp(min=1e-9)
