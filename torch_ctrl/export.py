"""Export the greedy controller of a checkpoint as a standalone TorchScript program.

    python -m torch_ctrl.export outputs/<run>/checkpoint.pt controller.pt [--learner 0]

The program is the value-gradient policy of thesis eq. 3.20 for one learner,

    u = u_max s((1/c) (df/du)^T dV/dx),    s(z) = (2/pi) atan(pi z / 2),

with the learner's trained value function inside and ``dV/dx`` taken by autograd inside the
program (no exploration; call it with grad mode on, the default). It loads with ``torch.jit.load`` in an interpreter that has only torch:

    import torch
    controller = torch.jit.load("controller.pt")
    u = controller(torch.tensor([[3.14, 0.0]], dtype=torch.float64))   # (B, n) -> (B, m)
    v, dv_dx = controller.value(x)                                     # V (B,) and dV/dx (B, n)

Inputs are computed in the run's dtype and the outputs returned in the input's floating dtype;
one state ``(n,)`` gives one command ``(m,)``. The model gain ``df/du`` at ``u = 0`` is stored as a
constant: exported runs use the known model (``model=known``) of a system whose gain does not
depend on the state, which the export checks on a grid of states (the pendulum's gain is
``(0, 1/(m l^2))``; the docking's lateral error model has ``(0, -thrust_max / (m r_max))``).
Pendulum checkpoints and docking CT-RL checkpoints (one lateral learner, normalised errors in,
thrust fraction out, ``policy.squash`` kept).
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import warnings
from pathlib import Path

import torch
from omegaconf import OmegaConf
from torch import nn

from torch_ctrl.approximators import Approximator
from torch_ctrl.errors import CheckpointError, ConfigError


class GreedyController(nn.Module):
    """``u = u_max s((1/c) (dV/dx) B)`` with ``V`` a traced one-learner value approximator and
    ``B`` (n, m) the constant model gain."""

    def __init__(self, value: nn.Module, gain: torch.Tensor, u_max: float, c: float,
                 clip: bool = False) -> None:
        super().__init__()
        self.value_net = value
        self.register_buffer("gain", gain)
        self.u_max, self.c, self.clip = float(u_max), float(c), bool(clip)

    def _value(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``V`` (B,) and ``dV/dx`` (B, n) in the run's dtype for states ``x`` (B, n)."""
        if not torch.is_grad_enabled():      # TorchScript has no enable_grad() to turn it on
            raise RuntimeError("the controller takes dV/dx by autograd: call it with grad mode "
                               "on (not inside torch.no_grad() or torch.inference_mode())")
        xg = x.detach().to(self.gain.dtype).requires_grad_(True)
        v = self.value_net(xg.unsqueeze(0))[0, :, 0]
        g = torch.autograd.grad([v.sum()], [xg])[0]
        assert g is not None
        return v.detach(), g

    def _as_batch(self, x: torch.Tensor) -> torch.Tensor:
        """States ``x`` as a batch (B, n): one state (n,) becomes (1, n)."""
        return x.unsqueeze(0) if x.dim() == 1 else x

    def _out_dtype(self, x: torch.Tensor) -> torch.dtype:
        """The dtype of the answers for input ``x``: its own where floating, else the run's."""
        return x.dtype if x.is_floating_point() else self.gain.dtype

    @torch.jit.export
    def value(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``V(x)`` (B,) and ``dV/dx`` (B, n) for states ``x`` (B, n), or ``()`` and ``(n,)``
        for one state ``(n,)``, in ``x``'s floating dtype (autograd)."""
        v, g = self._value(self._as_batch(x))
        dtype = self._out_dtype(x)
        v, g = v.to(dtype), g.to(dtype)
        return (v[0], g[0]) if x.dim() == 1 else (v, g)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Greedy command (B, m) for states (B, n), or (m,) for one state (n,) (eq. 3.20), in
        ``x``'s floating dtype (computed in the run's)."""
        _, dv_dx = self._value(self._as_batch(x))
        z = (dv_dx @ self.gain) / self.c
        if self.clip:                            # policy.squash=clip (the PD-shaped start)
            u = self.u_max * z.clamp(-1.0, 1.0)
        else:
            u = self.u_max * (2.0 / math.pi) * torch.atan((math.pi / 2.0) * z)
        u = u.to(self._out_dtype(x))
        return u[0] if x.dim() == 1 else u


def one_learner(value: Approximator, learner: int) -> Approximator:
    """A copy of ``value`` holding only learner ``learner``'s parameters (population 1): every
    parameter of an approximator carries the population as its leading dimension (docs/architecture.md#population-contract)."""
    single = copy.deepcopy(value)
    for name, p in list(single.named_parameters()):
        module_name, _, attr = name.rpartition(".")
        owner = single.get_submodule(module_name) if module_name else single
        setattr(owner, attr, nn.Parameter(p.detach()[learner:learner + 1].clone(),
                                          requires_grad=False))
    for name, b in list(single.named_buffers()):     # per-learner buffers (SOM-placed centres)
        if b.dim() >= 2 and b.shape[0] == value.population and value.population > 1:
            module_name, _, attr = name.rpartition(".")
            owner = single.get_submodule(module_name) if module_name else single
            owner.register_buffer(attr, b[learner:learner + 1].clone())
    for module in single.modules():                  # nested approximators (GoalPeaked's MLP)
        if isinstance(module, Approximator):
            module.population = 1
    return single


def constant_gain(model, states: torch.Tensor, action_dim: int) -> torch.Tensor:
    """``df/du`` (n, m) at ``u = 0`` of ``model.predict``, checked equal at every state of
    ``states`` (N, n); ``ConfigError`` when it depends on the state."""
    u = torch.zeros(states.shape[0], action_dim, dtype=states.dtype)
    jac = torch.autograd.functional.jacobian(lambda u_: model.predict(states, u_).sum(0), u)
    gains = jac.permute(1, 0, 2)                                   # (N, n, m)
    if not torch.allclose(gains, gains[:1].expand_as(gains), rtol=1e-12, atol=1e-12):
        raise ConfigError("model: the export needs a model gain df/du that does not depend on "
                          "the state (the known model of the pendulum)")
    return gains[0]


def export_pendulum(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy controller of learner ``learner`` of a pendulum checkpoint, scripted."""
    from torch_ctrl.experiments import _fvi, evaluate
    from torch_ctrl.experiments.ct import build_run

    cfg = evaluate.run_config(Path(checkpoint))
    if cfg.model.kind != "known":
        raise ConfigError(f"model.kind={cfg.model.kind!r}: the export supports the known model")
    if not 0 <= learner < cfg.population:
        raise ConfigError(f"learner={learner} is invalid: the checkpoint has population "
                          f"{cfg.population}")
    state = evaluate.load_checkpoint(Path(checkpoint))["state"]["trainer"]
    if OmegaConf.select(cfg, "learner.kind") == "fvi":         # fitted value iteration's run
        trainer, _, policy = _fvi.build_run(cfg)
        trainer.load_state_dict(state)
        full, model = trainer.value, policy.model
    else:
        trainer, _ = build_run(cfg)
        trainer.load_state_dict(state)
        full, model, policy = trainer.learner.value, trainer.model, trainer.policy
    value = one_learner(full, learner).eval()
    dtype = next(value.parameters()).dtype
    example = torch.zeros(1, 4, value.in_dim, dtype=dtype)
    with warnings.catch_warnings():   # the approximators' Python shape checks are constants here
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)   # TorchScript, deprecated in 2.13
        traced = torch.jit.trace(value, example, check_trace=False)
    system = model.system
    low, high = torch.tensor(system.state_low), torch.tensor(system.state_high)
    states = (low + (high - low) * torch.rand(64, len(low), generator=torch.Generator()
                                              .manual_seed(0))).to(dtype)
    gain = constant_gain(model, states, system.action_dim)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.script(GreedyController(traced, gain, policy.u_max, policy.c))


def export_docking(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy lateral controller of learner ``learner`` of a docking CT-RL checkpoint. Per
    axis (learner ``2 i + a``: axis ``a`` of simulation ``i``): normalised ``(e_rtrans / 0.3,
    de_rtrans/dt / 0.03[, e_p2p, de_p2p/dt])`` in, thrust as a fraction of ``thrust_max`` out;
    ``controller=mimo`` (learner ``i``): the y block then the z block in (4-D or 8-D),
    ``(u_y, u_z)`` out."""
    from torch_ctrl.experiments import _docking_build, docking, evaluate

    cfg = evaluate.run_config(Path(checkpoint))
    if cfg.policy.name != "value_gradient" or cfg.model.kind != "known":
        raise ConfigError("the export supports docking CT-RL runs (policy=value_gradient) with "
                          "the known model")
    learners = cfg.population * (1 if cfg.controller.kind == "mimo" else 2)
    if not 0 <= learner < learners:
        raise ConfigError(f"learner={learner} is invalid: the checkpoint has {learners} "
                          f"lateral learners (controller.kind={cfg.controller.kind})")
    trainer = docking.build_run(cfg)[0]
    trainer.learner.value.load_state_dict(
        evaluate.load_checkpoint(Path(checkpoint))["state"]["trainer"]["value"])
    value = one_learner(trainer.learner.value, learner).eval()
    dtype = next(value.parameters()).dtype
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        traced = torch.jit.trace(value, torch.zeros(1, 4, value.in_dim, dtype=dtype),
                                 check_trace=False)
        gain = _docking_build._design_gain(trainer.model.system, dtype)
        return torch.jit.script(GreedyController(traced, gain, trainer.policy.u_max,
                                                 trainer.policy.c,
                                                 clip=cfg.policy.squash == "clip"))


def export(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy controller of learner ``learner`` of ``checkpoint`` (a pendulum or docking
    CT-RL run), scripted; ``ConfigError`` naming the problem for anything else."""
    from torch_ctrl.experiments import evaluate
    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: no such file")
    if not (checkpoint.parent / ".hydra" / "config.yaml").is_file():
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: its run directory has no "
                          f".hydra/config.yaml to rebuild the run from")
    task = evaluate.run_config(checkpoint).task
    return (export_docking if task == "docking" else export_pendulum)(checkpoint, learner)


def main(argv: list[str] | None = None) -> None:
    """``python -m torch_ctrl.export CHECKPOINT OUT [--learner N]``; bad input: one line on
    stderr naming the problem, exit 2 (as ``train.py``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--learner", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        program = export(args.checkpoint, args.learner)
    except (ConfigError, CheckpointError) as exc:
        print(f"export error: {exc}", file=sys.stderr)
        sys.exit(2)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    program.save(str(args.out))
    print(f"exported learner {args.learner} of {args.checkpoint} to {args.out}")


if __name__ == "__main__":
    main()
