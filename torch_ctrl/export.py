"""Export the greedy controller of a checkpoint as a standalone TorchScript program.

    python -m torch_ctrl.export outputs/<run>/checkpoint.pt controller.pt [--learner 0]

The program is the value-gradient policy of thesis eq. 3.20 for one learner,

    u = u_max s((1/c) (df/du)^T dV/dx),    s(z) = (2/pi) atan(pi z / 2),

with the learner's trained value function inside and ``dV/dx`` taken by autograd inside the
program (no exploration; call it with grad mode on, the default). It loads with ``torch.jit.load``
in an interpreter that has only torch:

    import torch
    controller = torch.jit.load("controller.pt")
    u = controller(torch.tensor([[3.14, 0.0]], dtype=torch.float64))   # (B, n) -> (B, m)
    v, dv_dx = controller.value(x)                                     # V (B,) and dV/dx (B, n)

Inputs are computed in the run's dtype and the outputs returned in the input's floating dtype;
one state ``(n,)`` gives one command ``(m,)``. The model gain ``df/du`` at ``u = 0`` is carried
by the program as the run's policy had it: a constant where it does not depend on the state
(checked on a grid of states: the pendulum's ``(0, 1/(m l^2))``, the docking's lateral error
model's ``(0, -thrust_max / (m r_max))``), else the model itself, traced into the program and
differentiated there: a known plant's ``f`` (the cart-pole's), or a learned model's network of
that learner (``model=affine | nrbf | mlp``, whatever the plant).

A Gymnasium checkpoint (``env=gym``) exports a controller of the environment itself:
observation in (flattened, as ``torch_ctrl.systems.gym.make_env`` gives it), the environment's
action out (in its box), the state map (``atan2`` of an angle's cos and sin) inside:

    env = gymnasium.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    action = controller(torch.as_tensor(obs)).numpy()                  # (obs_dim,) -> (m,)
    controller.state(obs)                                              # the learner's state

Pendulum, cart-pole, a plant of your own, Gymnasium (and DeepMind Control) checkpoints of the
``ct`` task, fitted value iteration's (``learner=fvi``), and docking CT-RL checkpoints (one
lateral learner, normalised errors in, thrust fraction out, ``policy.squash`` kept).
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

EXAMPLE_BATCH = 4      # the batch of the example inputs a traced module is recorded with


def _trace(module: nn.Module, *example: torch.Tensor) -> torch.jit.ScriptModule:
    """``module`` traced on ``example`` (its Python shape checks are constants here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)   # TorchScript, deprecated in 2.13
        return torch.jit.trace(module, example, check_trace=False)


class ConstantGain(nn.Module):
    """``(df/du)^T dV/dx`` with a constant gain ``B`` (n, m): ``dV/dx @ B``."""

    def __init__(self, gain: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("gain", gain)

    def forward(self, x: torch.Tensor, dv_dx: torch.Tensor) -> torch.Tensor:
        return dv_dx @ self.gain


class ModelGain(nn.Module):
    """``(df/du)^T dV/dx`` at ``u = 0`` by autograd through ``dynamics(x (B, n), u (B, m)) ->
    (B, n)`` (a traced model: a known plant's ``f``, a learned model's network), as the run's
    policy takes it (``torch_ctrl.ct.model.gain_vjp``)."""

    def __init__(self, dynamics: nn.Module, action_dim: int) -> None:
        super().__init__()
        self.dynamics, self.action_dim = dynamics, int(action_dim)

    def forward(self, x: torch.Tensor, dv_dx: torch.Tensor) -> torch.Tensor:
        u = torch.zeros(x.shape[0], self.action_dim, dtype=x.dtype,
                        device=x.device).requires_grad_(True)
        y = self.dynamics(x.detach(), u)
        g = torch.autograd.grad([(y * dv_dx.detach()).sum()], [u])[0]
        assert g is not None
        return g


class GreedyController(nn.Module):
    """``u = u_max s((1/c) (df/du)^T dV/dx)`` with ``V`` a traced one-learner value
    approximator and the model gain ``gain``: a constant ``B`` (n, m) or a module
    ``(x, dV/dx) -> (df/du)^T dV/dx`` (``ModelGain``); ``dtype``: the run's (a constant gain's
    own where not given)."""

    def __init__(self, value: nn.Module, gain: torch.Tensor | nn.Module, u_max: float, c: float,
                 clip: bool = False, dtype: torch.dtype | None = None) -> None:
        super().__init__()
        self.value_net = value
        if isinstance(gain, torch.Tensor):
            dtype = dtype or gain.dtype
            gain = ConstantGain(gain)
        if dtype is None:
            raise ValueError("GreedyController: dtype is required with a gain module")
        self.gain = gain
        self.register_buffer("probe", torch.zeros(0, dtype=dtype))   # the run's dtype
        self.u_max, self.c, self.clip = float(u_max), float(c), bool(clip)

    def _value(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``V`` (B,) and ``dV/dx`` (B, n) in the run's dtype for states ``x`` (B, n)."""
        if not torch.is_grad_enabled():      # TorchScript has no enable_grad() to turn it on
            raise RuntimeError("the controller takes dV/dx by autograd: call it with grad mode "
                               "on (not inside torch.no_grad() or torch.inference_mode())")
        xg = x.detach().to(self.probe.dtype).requires_grad_(True)
        v = self.value_net(xg.unsqueeze(0))[0, :, 0]
        g = torch.autograd.grad([v.sum()], [xg])[0]
        assert g is not None
        return v.detach(), g

    def _as_batch(self, x: torch.Tensor) -> torch.Tensor:
        """States ``x`` as a batch (B, n): one state (n,) becomes (1, n)."""
        return x.unsqueeze(0) if x.dim() == 1 else x

    def _out_dtype(self, x: torch.Tensor) -> torch.dtype:
        """The dtype of the answers for input ``x``: its own where floating, else the run's."""
        return x.dtype if x.is_floating_point() else self.probe.dtype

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
        xb = self._as_batch(x)
        _, dv_dx = self._value(xb)
        z = self.gain(xb.detach().to(self.probe.dtype), dv_dx) / self.c
        if self.clip:                            # policy.squash=clip (the PD-shaped start)
            u = self.u_max * z.clamp(-1.0, 1.0)
        else:
            u = self.u_max * (2.0 / math.pi) * torch.atan((math.pi / 2.0) * z)
        u = u.to(self._out_dtype(x))
        return u[0] if x.dim() == 1 else u


class GymController(nn.Module):
    """A Gymnasium environment's controller: observation (B, obs_dim) or (obs_dim,) in, the
    environment's action (B, m) or (m,) out, in the observation's floating dtype. Inside: the
    plant's state map (an entry ``obs[k]``, or an angle ``atan2(obs[l], obs[k])``, in float64 then
    the run's dtype, as ``GymPlant.state``), the greedy controller of that state (``greedy``),
    and the scaling of its ``[-1, 1]^m`` onto the action box (``GymPlant.action``)."""

    def __init__(self, greedy: GreedyController, state_map: list[dict], act_low, act_high
                 ) -> None:
        super().__init__()
        self.greedy = greedy
        angle = [("cos" in e) for e in state_map]
        self.register_buffer("angle", torch.tensor(angle, dtype=torch.bool))
        self.register_buffer("obs_index", torch.tensor(
            [e["cos"] if "cos" in e else e["obs"] for e in state_map], dtype=torch.long))
        self.register_buffer("sin_index", torch.tensor(
            [e["sin"] if "cos" in e else e["obs"] for e in state_map], dtype=torch.long))
        self.register_buffer("act_low", torch.as_tensor(act_low, dtype=torch.float64))
        self.register_buffer("act_high", torch.as_tensor(act_high, dtype=torch.float64))

    @torch.jit.export
    def state(self, obs: torch.Tensor) -> torch.Tensor:
        """The learner's state of observations ``obs`` (..., obs_dim): (..., n), run's dtype."""
        o = obs.to(torch.float64)
        first, second = o.index_select(-1, self.obs_index), o.index_select(-1, self.sin_index)
        x = torch.where(self.angle, torch.atan2(second, first), first)
        return x.to(self.greedy.probe.dtype)

    @torch.jit.export
    def value(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``V`` and ``dV/dx`` at the state of ``obs`` (``GreedyController.value``)."""
        v, g = self.greedy.value(self.state(obs))
        dtype = obs.dtype if obs.is_floating_point() else self.greedy.probe.dtype
        return v.to(dtype), g.to(dtype)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        u = self.greedy(self.state(obs)).to(torch.float64).clamp(-1.0, 1.0)
        a = self.act_low + 0.5 * (u + 1.0) * (self.act_high - self.act_low)
        return a.to(obs.dtype if obs.is_floating_point() else torch.float64)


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


class _Dynamics(nn.Module):
    """``predict(x (B, n), u (B, m)) -> (B, n)`` as a module to trace (``networks``: the
    modules whose parameters it uses, registered)."""

    def __init__(self, predict, networks: list[nn.Module]) -> None:
        super().__init__()
        self.nets = nn.ModuleList(networks)
        self.predict = predict

    def forward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return self.predict(x, u)


def gain_of(model, learner: int, plant, dtype: torch.dtype) -> nn.Module:
    """The model gain of learner ``learner`` as the program carries it: ``known_gain`` of a
    known model on ``plant``, else ``learned_gain``; a model fitted to data is refused."""
    if type(model).__name__ == "FittedModel":
        raise ConfigError("a model=fitted run (learner=fvi) is not exported yet: its gain is an "
                          "ensemble per learner, which the exported program does not carry "
                          "(docs/fvi.md#what-is-not-done)")
    return learned_gain(model, learner, dtype) if model.learns else known_gain(model, plant,
                                                                                dtype)


def known_gain(model, plant, dtype: torch.dtype) -> nn.Module:
    """A known model's gain: ``ConstantGain`` where its ``df/du`` at ``u = 0`` is the same at 64
    states of the plant's region (the pendulum's), else ``ModelGain`` over the traced ``f`` (the
    cart-pole's)."""
    n, m = plant.state_dim, plant.action_dim
    low, high = torch.tensor(plant.state_low), torch.tensor(plant.state_high)
    states = (low + (high - low) * torch.rand(64, n, generator=torch.Generator()
                                              .manual_seed(0))).to(dtype)
    u = torch.zeros(states.shape[0], m, dtype=dtype)
    jac = torch.autograd.functional.jacobian(lambda u_: model.predict(states, u_).sum(0), u)
    gains = jac.permute(1, 0, 2)                                   # (N, n, m)
    if torch.allclose(gains, gains[:1].expand_as(gains), rtol=1e-12, atol=1e-12):
        return ConstantGain(gains[0])
    return _model_gain(_Dynamics(model.predict, []), n, m, dtype)


def learned_gain(model, learner: int, dtype: torch.dtype) -> nn.Module:
    """A learned model's gain: ``ModelGain`` over its prediction with learner ``learner``'s
    networks only (``model=affine``: ``b(x)`` evaluated inside the program)."""
    single = copy.copy(model)              # the same model, with the learner's networks only
    single.networks = [one_learner(net, learner).eval() for net in model.networks]
    dynamics = _Dynamics(lambda x, u: single.predict(x[None], u[None])[0], single.networks)
    return _model_gain(dynamics, model.state_dim, model.action_dim, dtype)


def _model_gain(dynamics: nn.Module, n: int, m: int, dtype: torch.dtype) -> ModelGain:
    traced = _trace(dynamics, torch.zeros(EXAMPLE_BATCH, n, dtype=dtype),
                    torch.zeros(EXAMPLE_BATCH, m, dtype=dtype))
    return ModelGain(traced, m)


def export_ct(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy controller of learner ``learner`` of a ``ct`` checkpoint (any plant, any
    model kind; the TD learner's or ``learner=fvi``'s), scripted: a ``GreedyController`` of the
    state, a ``GymController`` of the observation for a Gymnasium plant."""
    from torch_ctrl.experiments import _fvi, evaluate
    from torch_ctrl.experiments.ct import build_run
    from torch_ctrl.systems.gym import GymPlant

    checkpoint = Path(checkpoint)
    cfg = evaluate.run_config(checkpoint)
    if not 0 <= learner < cfg.population:
        raise ConfigError(f"learner={learner} is invalid: the checkpoint has population "
                          f"{cfg.population}")
    state = evaluate.load_checkpoint(checkpoint)["state"]["trainer"]
    if OmegaConf.select(cfg, "learner.kind") == "fvi":         # fitted value iteration's run
        trainer, _, policy = _fvi.build_run(cfg)
        trainer.load_state_dict(state)
        full, model = trainer.value, policy.model
    else:
        trainer, _ = build_run(cfg, shaped_start=False)
        evaluate.load_trained(trainer, state, checkpoint)
        full, model, policy = trainer.learner.value, trainer.model, trainer.policy
    plant = trainer.plant
    value = one_learner(full, learner).eval()
    dtype = next(value.parameters()).dtype
    traced = _trace(value, torch.zeros(1, EXAMPLE_BATCH, value.in_dim, dtype=dtype))
    greedy = GreedyController(traced, gain_of(model, learner, plant, dtype), policy.u_max,
                              policy.c, clip=policy.squash == "clip", dtype=dtype)
    program = (GymController(greedy, plant.state_map, plant.act_low, plant.act_high)
               if isinstance(plant, GymPlant) else greedy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.script(program)


def export_docking(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy lateral controller of learner ``learner`` of a docking CT-RL checkpoint. Per
    axis (learner ``2 i + a``: axis ``a`` of simulation ``i``): normalised ``(e_rtrans / 0.3,
    de_rtrans/dt / 0.03[, e_p2p, de_p2p/dt])`` in, thrust as a fraction of ``thrust_max`` out;
    ``controller=mimo`` (learner ``i``): the y block then the z block in (4-D or 8-D),
    ``(u_y, u_z)`` out. The known model's gain is the design's constant; a learned model goes
    into the program (``learned_gain``)."""
    from torch_ctrl.experiments import _docking_build, docking, evaluate

    cfg = evaluate.run_config(Path(checkpoint))
    if cfg.policy.name != "value_gradient":
        raise ConfigError(f"the export supports docking CT-RL runs (policy=value_gradient): "
                          f"policy={cfg.policy.name} has no value function to export")
    learners = cfg.population * (1 if cfg.controller.kind == "mimo" else 2)
    if not 0 <= learner < learners:
        raise ConfigError(f"learner={learner} is invalid: the checkpoint has {learners} "
                          f"lateral learners (controller.kind={cfg.controller.kind})")
    trainer = docking.build_run(cfg)[0]
    state = evaluate.load_checkpoint(Path(checkpoint))["state"]["trainer"]
    trainer.learner.value.load_state_dict(state["value"])
    value = one_learner(trainer.learner.value, learner).eval()
    dtype = next(value.parameters()).dtype
    traced = _trace(value, torch.zeros(1, EXAMPLE_BATCH, value.in_dim, dtype=dtype))
    model = trainer.model
    if model.learns:
        model.load_state_dict(state["model"])
        gain = learned_gain(model, learner, dtype)
    else:
        gain = ConstantGain(_docking_build._design_gain(model.system, dtype))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.script(GreedyController(traced, gain, trainer.policy.u_max,
                                                 trainer.policy.c, dtype=dtype,
                                                 clip=cfg.policy.squash == "clip"))


def export(checkpoint: Path, learner: int = 0) -> torch.jit.ScriptModule:
    """The greedy controller of learner ``learner`` of ``checkpoint`` (a ``ct`` or docking CT-RL
    run), scripted; ``ConfigError`` naming the problem for anything else."""
    from torch_ctrl.experiments import evaluate
    from torch_ctrl.experiments._legacy import with_legacy_defaults
    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: no such file")
    if not (checkpoint.parent / ".hydra" / "config.yaml").is_file():
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: its run directory has no "
                          f".hydra/config.yaml to rebuild the run from")
    task = with_legacy_defaults(OmegaConf.load(checkpoint.parent / ".hydra" / "config.yaml")
                                ).get("task")
    if task not in evaluate.TASKS:
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: a task={task} run has no greedy "
                          f"controller to export (the export writes a value-gradient law: "
                          f"tasks {list(evaluate.TASKS)})")
    return (export_docking if task == "docking" else export_ct)(checkpoint, learner)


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
