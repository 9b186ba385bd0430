"""Continuous-time TD learning of the value function with exponential eligibility traces
(thesis sections 3.2.1 and 3.3.1).

The learner updates the *past* estimate: at time ``t`` it knows ``x(t - dt)`` and ``x(t)`` and
uses the weights ``w(t - dt)``:

- TD error, eq. 3.27 (Algorithm 3.1 misprints ``1 - dt/tau_v`` as ``1 - 1/dt``)::

      delta = r(t) + ((1 - dt/tau_v) V(x(t)) - V(x(t - dt))) / dt

- trace, eq. 3.29-3.30: ``e += dt (-e / kappa + dV(x(t - dt))/dw)``
- weights, eq. 3.28 and 3.31: ``w += dt eta_v delta e``

``integrator="exact"`` (section 7.3's proposal) integrates the same ODEs in continuous time over
the step, holding the reward and ``dV/dw`` constant across it: the discount becomes
``exp(-dt/tau_v)`` with the reward weighted by ``tau_v (1 - exp(-dt/tau_v)) / dt``; the trace
decays exactly, ``e(t) = a e(t-dt) + kappa (1 - a) g`` with ``a = exp(-dt/kappa)``; and the
weight ODE ``dw/dt = eta_v delta e(t)`` is integrated with the exact integral of the trace over
the step (second order in ``dt`` where Euler is first). As ``dt -> 0`` both integrators agree.

``normalise="vario_eta"`` divides each parameter's step by the running RMS of its gradient
``dV/dw_i`` (Coulom's vario-eta, section 7.3's MLP proposal): parameters of very different
sensitivity, as in an MLP's layers, then learn at comparable speeds. ``eta_v`` is then the step
in units of gradient RMS.

Gradients come from autograd through the approximator (docs/architecture.md#gradients-by-autograd),
so the learner does not know whether it holds an NRBF or an MLP. Per-learner hyperparameters may be
tensors of shape ``(P,)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_ctrl.approximators import Approximator


@dataclass
class ValueEstimate:
    """What one evaluation of the value network gives the learner and the policy."""

    value_prev: torch.Tensor       # V(x(t - dt)), (P,)
    value: torch.Tensor            # V(x(t)), (P,)
    grad_w_prev: list[torch.Tensor]  # dV(x(t - dt))/dw, one tensor per parameter, (P, ...)
    grad_x: torch.Tensor           # dV(x(t))/dx, (P, n)
    # compiled NRBF: the factors of Phi~(x(t)) (5.9), those of x(t - dt) at the next step
    reuse: list[torch.Tensor] | None = None


class ValueLearner:
    """TD(lambda)-like learner of ``V(x)`` in continuous time (eq. 3.27-3.31).

    Args:
        value: the value approximator (any ``Approximator`` with ``out_dim == 1``).
        dt: learner step in seconds.
        tau_v: discount time constant.
        kappa: eligibility-trace time constant, ``0 < kappa <= tau_v``.
        eta_v: learning rate, a float or a ``(P,)`` tensor.
        integrator: ``"euler"`` (thesis, backward Euler) or ``"exact"`` (section 7.3).
    """

    def __init__(self, value: Approximator, dt: float, tau_v: float, kappa: float,
                 eta_v: float | torch.Tensor, integrator: str = "euler",
                 normalise: str = "none", vario_decay: float = 0.999,
                 vario_eps: float = 1e-8) -> None:
        if integrator not in ("euler", "exact"):
            raise ValueError(f"integrator must be 'euler' or 'exact', got {integrator!r}")
        if normalise not in ("none", "vario_eta"):
            raise ValueError(f"normalise must be 'none' or 'vario_eta', got {normalise!r}")
        self.value, self.dt, self.tau_v, self.kappa = value, dt, tau_v, kappa
        self._value_modules = list(value.modules())   # whose buffers ``features_key`` reads
        self.integrator = integrator
        self.params = list(value.parameters())
        # features of the last x(t), reused as those of x(t - dt) at the next step (NRBF)
        self._features: tuple[torch.Tensor, torch.Tensor, tuple] | None = None
        ref = self.params[0]
        self.eta_v = torch.as_tensor(eta_v, dtype=ref.dtype, device=ref.device).expand(
            value.population).clone()
        self.traces = [torch.zeros_like(p) for p in self.params]
        self.normalise, self.vario_decay, self.vario_eps = normalise, vario_decay, vario_eps
        self.grad_sq = [torch.zeros_like(p) for p in self.params] if normalise != "none" else []
        self.vario_steps = torch.zeros(value.population, dtype=ref.dtype, device=ref.device)
        if integrator == "euler":
            self.discount, self.reward_weight = 1 - dt / tau_v, 1.0
            self.trace_decay, self.trace_gain = 1 - dt / kappa, dt
            self.trace_integral = (dt, 0.0)
        else:
            a = math.exp(-dt / kappa)
            self.discount = math.exp(-dt / tau_v)
            self.reward_weight = tau_v * (1 - self.discount) / dt
            self.trace_decay, self.trace_gain = a, kappa * (1 - a)
            # integral over the step of e(s) = a(s) e0 + kappa (1 - a(s)) g, a(s) = exp(-s/kappa)
            self.trace_integral = (kappa * (1 - a), kappa * dt - kappa ** 2 * (1 - a))

    def evaluate(self, x_prev: torch.Tensor, x: torch.Tensor,
                 reuse: list[torch.Tensor] | None = None) -> ValueEstimate:
        """``V`` at ``x(t - dt)`` and ``x(t)``, ``dV/dw`` at ``x(t - dt)`` (trace input, eq. 3.29)
        and ``dV/dx`` at ``x(t)`` (value gradient for the policy, eq. 3.20), all by autograd
        (``torch.func.vjp`` inside ``torch.compile``). Compiled, ``reuse`` is the ``reuse`` of
        the estimate whose ``x(t)`` is this ``x_prev`` (or ``reusable(x_prev)``), where the
        caller has it."""
        if torch.compiler.is_compiling():
            if self.value.linear_in_features:
                return self._evaluate_features_func(x_prev, x, reuse)
            return self._evaluate_func(x_prev, x)
        if self.value.linear_in_features:
            return self._evaluate_features(x_prev, x)
        x = x.detach().requires_grad_(True)
        v = self.value(torch.stack([x_prev.detach(), x], dim=1))[..., 0]   # (P, 2)
        grad_w = torch.autograd.grad(v[:, 0].sum(), self.params, retain_graph=True)
        (grad_x,) = torch.autograd.grad(v[:, 1].sum(), x)
        return ValueEstimate(v[:, 0].detach(), v[:, 1].detach(), list(grad_w), grad_x)

    def _evaluate_features(self, x_prev: torch.Tensor, x: torch.Tensor) -> ValueEstimate:
        """``evaluate`` for ``V = Phi~(x) w`` (NRBF, B.8): ``dV/dw`` at ``x(t - dt)`` is
        ``Phi~(x(t - dt))``, the features computed for ``x(t)`` at the last step when ``x_prev``
        is that very tensor (and the centres have not moved since); ``dV/dx`` by autograd."""
        net = self.value
        key = self.features_key()
        cached = self._features
        if cached is not None and cached[0] is x_prev and cached[2] == key:
            phi_prev = cached[1]
        else:
            phi_prev = net.features(x_prev.detach()[:, None])
        x_now = x.detach().requires_grad_(True)
        phi = net.features(x_now[:, None])
        v = torch.bmm(torch.cat([phi_prev, phi], 1), net.weight)[..., 0]     # (P, 2)
        (grad_x,) = torch.autograd.grad(v[:, 1].sum(), x_now)
        self._features = (x, phi.detach(), key)
        return ValueEstimate(v[:, 0].detach(), v[:, 1].detach(), [phi_prev[:, 0, :, None]],
                             grad_x)

    def _evaluate_features_func(self, x_prev: torch.Tensor, x: torch.Tensor,
                                reuse: list[torch.Tensor] | None) -> ValueEstimate:
        """``_evaluate_features`` inside ``torch.compile``, by the factors of the features
        (5.9): ``dV/dw`` at ``x(t - dt)`` is ``Phi~(x(t - dt))``, from the factors of the last
        step's ``x(t)`` (``reuse``) where given; ``V`` contracts the weights with the factors
        (no gather per basis function); ``dV/dx`` by ``torch.func.vjp`` (a pullback of ``dV/dw``
        through ``bmm`` would cost several times the rest of the evaluation)."""
        net = self.value
        weight = net.weight.detach()
        prev = reuse if reuse is not None else net.factors(x_prev.detach()[:, None])

        def v_of(x_now: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
            factors = net.factors(x_now[:, None])
            return net.contract(factors, weight)[:, 0, 0], [g.detach() for g in factors]

        value, pull, factors = torch.func.vjp(v_of, x.detach(), has_aux=True)
        (grad_x,) = pull(torch.ones_like(value))
        value_prev = net.contract(prev, weight)[:, 0, 0]
        return ValueEstimate(value_prev, value, [net.outer(prev)[:, 0, :, None]], grad_x,
                             factors)

    def features_key(self) -> tuple:
        """What the features depend on besides the state: the approximator's buffers (the
        centres, which SOM placement moves), by identity and version."""
        return tuple((id(b), b._version) for m in self._value_modules for b in m._buffers.values()
                     if b is not None)

    def reusable(self, x_prev: torch.Tensor) -> list[torch.Tensor] | None:
        """``reuse`` for ``evaluate`` computed for ``x_prev`` itself (NRBF: the factors of its
        features; ``None`` for an approximator that reuses nothing), for a compiled step that
        has no estimate of the last step to take it from."""
        if not self.value.linear_in_features:
            return None
        with torch.no_grad():
            return self.value.factors(x_prev.detach()[:, None])

    def _evaluate_func(self, x_prev: torch.Tensor, x: torch.Tensor) -> ValueEstimate:
        """``evaluate`` by ``torch.func``: each state its own forward pass and one pullback,
        ``dV/dw`` at ``x(t - dt)`` and ``dV/dx`` at ``x(t)`` (no gradient computed that is not
        used)."""
        names = [n for n, _ in self.value.named_parameters()]
        params = tuple(p.detach() for p in self.params)

        def v_of(ps: tuple[torch.Tensor, ...], xs: torch.Tensor) -> torch.Tensor:
            return torch.func.functional_call(self.value, dict(zip(names, ps)),
                                              (xs[:, None],))[:, 0, 0]

        value_prev, pull_w = torch.func.vjp(lambda ps: v_of(ps, x_prev.detach()), params)
        value, pull_x = torch.func.vjp(lambda xs: v_of(params, xs), x.detach())
        (grad_w,) = pull_w(torch.ones_like(value_prev))
        (grad_x,) = pull_x(torch.ones_like(value))
        return ValueEstimate(value_prev, value, list(grad_w), grad_x)

    def td_error(self, reward: torch.Tensor, est: ValueEstimate) -> torch.Tensor:
        """Continuous TD error (eq. 3.27, or its exact-discount form): ``(P,)``."""
        return (self.reward_weight * reward
                + (self.discount * est.value - est.value_prev) / self.dt)

    def update(self, delta: torch.Tensor, est: ValueEstimate, mask: torch.Tensor) -> None:
        """Advance traces and weights of the learners in ``mask`` by one step (eq. 3.28-3.31).
        Learners outside ``mask`` keep their state exactly, whatever values (even NaN) the step
        computed for them (masks select with ``torch.where``, they do not multiply)."""
        step = torch.where(mask, self.eta_v * delta, 0.0)
        c_old, c_new = self.trace_integral
        if self.normalise == "vario_eta":       # bias-corrected running mean of g^2 (as Adam)
            self.vario_steps += mask.to(self.vario_steps.dtype)
            debias = 1 - self.vario_decay ** self.vario_steps.clamp(min=1)
        with torch.no_grad():
            for k, (p, e, g) in enumerate(zip(self.params, self.traces, est.grad_w_prev)):
                shape = (-1,) + (1,) * (p.dim() - 1)
                mm = mask.view(shape)
                e_new = self.trace_decay * e + self.trace_gain * g
                if self.integrator == "euler":
                    dw = self.dt * e_new          # w += dt eta delta e(t), eq. 3.31
                else:
                    dw = c_old * e + c_new * g    # exact integral of e over the step
                if self.normalise == "vario_eta":
                    v = self.grad_sq[k]
                    v.copy_(torch.where(mm, self.vario_decay * v + (1 - self.vario_decay) * g * g,
                                        v))
                    dw = dw / ((v / debias.view(shape)).sqrt() + self.vario_eps)
                e.copy_(torch.where(mm, e_new, e))
                p.add_(torch.where(mm, step.view(shape) * dw, 0.0))

    def state_dict(self) -> dict[str, list[torch.Tensor] | torch.Tensor]:
        """The learner's own state (traces and vario-eta statistics; the weights live in the
        approximator)."""
        return {"traces": self.traces, "grad_sq": self.grad_sq, "vario_steps": self.vario_steps}

    def load_state_dict(self, state: dict) -> None:
        """Copy ``state`` into the learner's own tensors (the loaded tensors are not kept, so
        updating the learner never changes them)."""
        for mine, saved in zip(self.traces + self.grad_sq,
                               list(state["traces"]) + list(state["grad_sq"])):
            mine.copy_(saved)
        self.vario_steps.copy_(state["vario_steps"])

    def reset_traces(self, mask: torch.Tensor) -> None:
        """Zero the eligibility traces of the learners in ``mask`` (start of a trial); a
        ``torch.where``, so an all-false mask costs no host sync."""
        for e in self.traces:
            e.copy_(torch.where(mask.view((-1,) + (1,) * (e.dim() - 1)), 0.0, e))
