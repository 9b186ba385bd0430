"""Build the parts of a docking run from a validated config (the experiment layer).

Every lateral controller runs through the one trainer (``CTTrainer``) on ``LateralTrials``:
``policy=pd``, ``policy=lqg`` and ``policy=neurofuzzy`` as policies without a value learner, ``policy=
value_gradient`` as the continuous-time learner of chapter 3 (thesis 7.2) with its value
function, model, exploration and start (``init``). ``build`` returns the parts as one typed
``DockingParts``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from torch_ctrl.approximators import Approximator
from torch_ctrl.approximators.base import uniform_per_learner_
from torch_ctrl.classic.lqg import LQG, STATE_WEIGHTS, design_lqg
from torch_ctrl.classic.lqg_policy import LQGLateralPolicy
from torch_ctrl.classic.pd import PD, NormalisedPD, pd_gains
from torch_ctrl.config import torch_dtype
from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.ct.learned_model import ControlAffineModel
from torch_ctrl.ct.shaping import fit_command, sum_of_blocks
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.experiments import _ct_build as ct_build
from torch_ctrl.experiments import _docking_config as docking_config
from torch_ctrl.experiments import _docking_fvi as docking_fvi
from torch_ctrl.experiments._docking_fvi import LateralPlan
from torch_ctrl.experiments._docking_config import from_config, nrbf_block
from torch_ctrl.fuzzy.fql import FuzzyQController
from torch_ctrl.fuzzy.partition import TriangularGrid
from torch_ctrl.fuzzy.policy import FuzzyLateralPolicy
from torch_ctrl.systems.docking.lateral import LateralErrorModel, LateralTrials
from torch_ctrl.systems.docking.mimo import JointAxes, MimoErrorModel, MimoTrials
from torch_ctrl.systems.docking.params import DockingParams, Loop
from torch_ctrl.systems.docking.simulator import DockingSim
from torch_ctrl.trainers.fvi_trainer import FVITrainer

LOOP_DESIGNS = ("range", "lateral", "lateral", "attitude", "attitude", "attitude")
NOISE_BLOCK_S = 400.0   # seconds of exploration noise drawn per learner at a time


@dataclass
class DockingParts:
    """The built parts of a docking run, for the trainer (``build``)."""

    env: LateralTrials                  # the learners' trials (``MimoTrials`` for controller=mimo)
    policy: object                      # ``act(x, grad_x, noise)``; ``observe`` where it learns
    learner: ValueLearner | None = None  # the value learner of policy=value_gradient
    noise: FilteredNoise | None = None  # its exploration
    fallback: object | None = None      # the law that flies frozen learners (the lateral PD)
    generators: list[torch.Generator] = field(default_factory=list)  # the learners' own draws,
    # saved with a checkpoint
    pd_fit_error: float | None = None   # init=pd: the largest command error on the fit grid
    planner: FVITrainer | None = None   # learner=fvi: plans ``learner.value`` before the run
    plan: LateralPlan | None = None     # learner=fvi: the planner's plant

    @property
    def params(self) -> DockingParams:
        """The simulator's parameters: the one source of the run's times and bounds."""
        return self.env.sim.p


def loop_pd(p: DockingParams, lateral_bandwidth: float, lateral_damping: float,
            u_max: torch.Tensor) -> PD:
    """The R-control array of six PD loops (``geometry.LOOPS``), lateral design given."""
    inertia = [p.mass] * 3 + [p.inertia[0], p.inertia[2], p.inertia[1]]
    design = {**p.loops, "lateral": Loop(lateral_bandwidth, lateral_damping)}
    t = lambda v: torch.tensor(v, dtype=u_max.dtype, device=u_max.device)  # noqa: E731
    kp, kd = pd_gains(t(inertia), t([design[k].bandwidth for k in LOOP_DESIGNS]),
                      t([design[k].damping for k in LOOP_DESIGNS]))
    return PD(kp, kd, u_max)


def lateral_pd(p: DockingParams, bandwidth: float, damping: float, learners: int,
               dtype: torch.dtype, device: torch.device) -> NormalisedPD:
    """The lateral PD law on the learners' normalised errors (``u`` a fraction of thrust)."""
    kp, kd = pd_gains(torch.tensor(p.mass, dtype=dtype), torch.tensor(bandwidth, dtype=dtype),
                      torch.tensor(damping, dtype=dtype))
    k_e = (kp * p.error_bound / p.thrust_max).to(device).expand(learners, 1)
    k_r = (kd * p.rate_bound / p.thrust_max).to(device).expand(learners, 1)
    return NormalisedPD(k_e, k_r)


def controller_seed(seed: int, *stream: int) -> int:
    """Seed of a learner's controller generator, independent of its simulator stream."""
    return int(np.random.SeedSequence([seed, 1, *stream]).generate_state(1, np.uint64)[0] >> 1)


def learner_generators(seed: int, population: int, mimo: bool = False
                       ) -> list[torch.Generator]:
    """Generator of learner ``2 i + a`` (axis ``a`` of simulation ``i``), or with ``mimo`` of
    learner ``i`` (both axes of simulation ``i``), from ``seed + i`` only (docs/architecture.md#population-contract)."""
    if mimo:
        return [torch.Generator().manual_seed(controller_seed(seed + i, 3))
                for i in range(population)]
    return [torch.Generator().manual_seed(controller_seed(seed + i, 2, a))
            for i in range(population) for a in range(2)]


def build_neurofuzzy(cfg: DictConfig, p: DockingParams, env: LateralTrials
                     ) -> FuzzyLateralPolicy:
    """Fuzzy n-step Q-learning lateral controllers started as the lateral PD law."""
    pol, sim = cfg.policy, env.sim
    dtype, dev = sim.dtype, sim.device
    kp, kd = pd_gains(torch.tensor(p.mass, dtype=dtype), torch.tensor(pol.init_bandwidth,
                                                                      dtype=dtype),
                      torch.tensor(pol.init_damping, dtype=dtype))
    grid = TriangularGrid(torch.tensor(list(pol.e_vertices), dtype=dtype, device=dev),
                          torch.tensor(list(pol.ed_vertices), dtype=dtype, device=dev))
    centre = grid.vertices()                                                    # (R, 2)
    u_max = p.thrust_max
    pd_at = (kp * p.error_bound * centre[:, 0] + kd * p.rate_bound * centre[:, 1]
             ).clamp(-u_max, u_max).expand(2, -1)                               # (2, R)
    offsets = torch.tensor(list(pol.action_offsets), dtype=dtype, device=dev)
    cons = (pd_at[..., None] + offsets * u_max).clamp(-u_max, u_max)           # (2, R, J)
    q0 = torch.where(offsets == 0, torch.tensor(float(pol.init_q), dtype=dtype),
                     torch.tensor(float(pol.init_q - pol.init_penalty), dtype=dtype))
    gens = [torch.Generator().manual_seed(controller_seed(cfg.seed + i))
            for i in range(cfg.population)]
    fuzzy = FuzzyQController(grid, cons, q0.expand_as(cons).to(dev), cfg.population,
                             gamma=math.exp(-p.controller_dt / pol.discount_time),
                             n_steps=pol.n_steps, learning_rate=pol.learning_rate,
                             epsilon=pol.epsilon, explore_until=pol.explore_until,
                             generators=gens)
    return FuzzyLateralPolicy(fuzzy, env, u_max)


def output_parameters(value: Approximator) -> list[torch.Tensor]:
    """The parameters of the value's output layer (NRBF: its weights; MLP: the last layer)."""
    if hasattr(value, "weights"):
        return [value.weights[-1], value.biases[-1]]
    return [value.weight]


def constant_output_(net: Approximator, value: torch.Tensor) -> None:
    """Set ``net``'s output to the constant ``value`` (``(out,)``) for every learner and input:
    a grid NRBF's weights all ``value`` (its normalised features sum to 1), an MLP's last layer
    and skip map zero with ``value / output_scale`` as its bias."""
    params = output_parameters(net)
    with torch.no_grad():
        if len(params) == 1:
            params[0].copy_(value.to(params[0]).expand_as(params[0]))
            return
        params[0].zero_()
        if getattr(net, "skip", None) is not None:
            net.skip.zero_()
        bias = value / float(net.output_scale)
        params[1].copy_(bias.to(params[1]).expand_as(params[1]))


def value_grid(input_dim: int, points: int, dtype: torch.dtype) -> torch.Tensor:
    """States ``(points^n, n)`` on a regular grid over the bounds ``[-1, 1]^n``."""
    g = torch.linspace(-1.0, 1.0, points, dtype=dtype)
    return torch.stack(torch.meshgrid(*[g] * input_dim, indexing="ij"), -1).reshape(-1, input_dim)


_PD_STARTS: dict[str, tuple[list[torch.Tensor], float]] = {}   # fits of this process, by inputs


ErrorModel = LateralErrorModel | MimoErrorModel


def pd_start(cfg: DictConfig, p: DockingParams, system: ErrorModel,
             value: Approximator) -> float:
    """``init=pd``: fit one learner's value so that the greedy command is the lateral PD law
    (``ct.shaping``), from a start that does not depend on the seed, and give every learner
    those weights; returns the largest pre-squash command error on the fit grid. The fit
    depends only on the approximator, the PD design, ``c``, the grid and the plant, so a process
    fits each combination once."""
    ini = cfg.init
    key = repr((OmegaConf.to_container(cfg.approximator, resolve=True),
                OmegaConf.to_container(ini, resolve=True), float(cfg.policy.c),
                system.state_low, system.state_high, system.action_dim, p))
    if key not in _PD_STARTS:
        _PD_STARTS[key] = _fit_pd_start(cfg, p, system)
    fitted, err = _PD_STARTS[key]
    with torch.no_grad():
        for mine, t in zip(value.parameters(), fitted):
            mine.copy_(t.to(mine).expand_as(mine))
    return err


def _fit_pd_start(cfg: DictConfig, p: DockingParams, system: ErrorModel
                  ) -> tuple[list[torch.Tensor], float]:
    """The PD-shaped weights of one learner and the fit's largest command error. A MIMO grid
    NRBF whose two blocks are alike is the sum of one block's fit (``shaping.sum_of_blocks``,
    exact); any other value is fitted over its whole state."""
    block = nrbf_block(cfg.approximator, system.axis.state_dim) \
        if isinstance(system, MimoErrorModel) else None
    if block is not None:
        weights, err = _fit_pd_start(OmegaConf.merge(cfg, {"approximator": block}), p,
                                     system.axis)
        counts = tuple(int(c) for c in block["counts"])
        return [sum_of_blocks(weights[0][0], counts, 2)[None]], err
    ini, dtype = cfg.init, torch.float64
    one = ct_build.build_approximator(cfg.approximator, 1, system.state_low, system.state_high,
                                      system.periodic, 1,
                                      [torch.Generator().manual_seed(int(ini.fit_seed))], dtype,
                                      torch.device("cpu"))
    for t in output_parameters(one):
        with torch.no_grad():
            t.zero_()
    law = lateral_pd(p, ini.bandwidth, ini.damping, 1, dtype, torch.device("cpu"))
    states = value_grid(system.state_dim, int(ini.grid_points), dtype)
    block = system.state_dim // system.action_dim        # each action's block of the state
    z_target = torch.cat([law.k_e[0] * states[:, b:b + 1] + law.k_r[0] * states[:, b + 1:b + 2]
                          for b in range(0, system.state_dim, block)], 1)
    gain = _design_gain(system, dtype)
    err = fit_command(one, gain, cfg.policy.c, states, z_target,
                      value_weight=float(ini.value_weight), iterations=int(ini.iterations))
    return [t.detach().clone() for t in one.parameters()], err


def _design_gain(system: ErrorModel, dtype: torch.dtype) -> torch.Tensor:
    """``df/du`` (n, m) of the design model at the origin (learner 0's; every learner's gain is
    the same: the lateral error dynamics are linear and the axes alike)."""
    axis = system.axis if isinstance(system, MimoErrorModel) else system
    rows = 2 * axis.sim.population // system.action_dim      # the learners of the population
    x = torch.zeros(rows, system.state_dim, dtype=axis.sim.dtype, device=axis.sim.device)
    u = torch.zeros(rows, system.action_dim, dtype=x.dtype, device=x.device, requires_grad=True)
    gain = [torch.autograd.grad(system.f(x, u)[0, k], u)[0][0] for k in range(system.state_dim)]
    return torch.stack(gain).to(dtype).cpu()


def apply_init(cfg: DictConfig, p: DockingParams, system: ErrorModel,
               value: Approximator, gens: list[torch.Generator]) -> float | None:
    """The value's start: ``zero`` (output layer at zero), ``random`` (output layer uniform in
    ``[-init.scale, init.scale]``, thesis 7.2) or ``pd`` (section 7.3); returns the PD fit's
    error for ``pd``."""
    kind = cfg.init.kind
    if kind == "pd":
        return pd_start(cfg, p, system, value)
    for t in output_parameters(value):
        with torch.no_grad():
            t.zero_()
        if kind == "random":
            uniform_per_learner_(t, gens, float(cfg.init.scale))
    return None


def build_ct(cfg: DictConfig, p: DockingParams, env: LateralTrials) -> DockingParts:
    """Value learner, value-gradient policy and exploration of ``policy=value_gradient``:
    per axis (``LateralTrials``, learner ``2 i + a``) or MIMO (``MimoTrials``, learner ``i``);
    frozen learners fly the lateral PD law."""
    if docking_fvi.is_fvi(cfg):
        return build_fvi(cfg, p, env)
    sim, n = env.sim, env.P
    dtype, device = sim.dtype, sim.device
    mimo = isinstance(env, MimoTrials)
    system = MimoErrorModel(sim, env.input_dim) if mimo else LateralErrorModel(sim, env.input_dim)
    rng = float(cfg.controller.value_range)
    for s in (system, system.axis) if mimo else (system,):
        s.state_low, s.state_high = [-rng] * s.state_dim, [rng] * s.state_dim
    gens = learner_generators(cfg.seed, cfg.population, mimo)
    model = ct_build.build_model(cfg, system, n, gens, dtype, device)
    if cfg.init.kind == "pd" and cfg.init.model_gain == "design" \
            and isinstance(model, ControlAffineModel):
        constant_output_(model.networks[1], _design_gain(system, dtype).flatten())
    value = ct_build.build_approximator(cfg.approximator, n, system.state_low, system.state_high,
                                        system.periodic, 1, gens, dtype, device)
    fit_error = apply_init(cfg, p, system, value, gens)
    learner = ct_build.build_value_learner(cfg, value, p.controller_dt)
    policy = ct_build.build_policy(cfg, system, model)     # u_max = 1: normalised thrust
    noise = _build_noise(cfg, p, n, system.action_dim, gens, dtype, device)
    design = p.loops["lateral"]
    fallback = lateral_pd(p, design.bandwidth, design.damping, 2 * cfg.population, dtype, device)
    return DockingParts(env, policy, learner, noise,
                        JointAxes(fallback, env.input_dim) if mimo else fallback, gens, fit_error)


def build_fvi(cfg: DictConfig, p: DockingParams, env: LateralTrials) -> DockingParts:
    """``learner=fvi``: the planner of every per-axis learner's value on the known lateral
    error model (``_docking_fvi``), and the docking's learner on the same value with its
    learning off (the trainer runs with ``learn=False``; no exploration): the run flies the
    value-gradient law of the planned value. Frozen learners (none: nothing learns in the
    docking) would fly the lateral PD law."""
    sim = env.sim
    system = LateralErrorModel(sim, env.input_dim)
    rng = float(cfg.controller.value_range)
    system.state_low, system.state_high = [-rng] * system.state_dim, [rng] * system.state_dim
    gens = learner_generators(cfg.seed, cfg.population)
    planner, policy, plan = docking_fvi.build_planner(cfg, p, system, gens)
    tau_v = float(cfg.learner.tau_v)
    learner = ValueLearner(planner.value, dt=p.controller_dt, tau_v=tau_v, kappa=tau_v,
                           eta_v=0.0, integrator="exact")
    design = p.loops["lateral"]
    fallback = lateral_pd(p, design.bandwidth, design.damping, 2 * cfg.population, sim.dtype,
                          sim.device)
    return DockingParts(env, policy, learner, None, fallback, gens, planner=planner, plan=plan)


def _build_noise(cfg: DictConfig, p: DockingParams, learners: int, action_dim: int,
                 gens: list[torch.Generator], dtype: torch.dtype, device: torch.device
                 ) -> FilteredNoise | None:
    """Exploration (eq. 3.37-3.38) with per-axis value thresholds ``v0``, ``v1``: a MIMO
    learner, whose value is that of both axes, is given their sums."""
    ex = cfg.policy.exploration
    if not ex.enabled:
        return None
    per_sim = cfg.population
    if action_dim == 1:
        per_axis = lambda v: torch.tensor(  # noqa: E731
            docking_config.per_axis(v), dtype=dtype, device=device).repeat(per_sim)
    else:
        per_axis = lambda v: torch.full(  # noqa: E731
            (per_sim,), sum(docking_config.per_axis(v)), dtype=dtype, device=device)
    return FilteredNoise(learners, action_dim, p.controller_dt, ex.tau_n, ex.sigma_0,
                         per_axis(ex.v0), per_axis(ex.v1), round(NOISE_BLOCK_S / p.controller_dt),
                         gens, dtype, device, schedule=ex.schedule,
                         discretisation=ex.discretisation,
                         decay_time=p.duration if ex.decay_time is None else ex.decay_time)


def build(cfg: DictConfig) -> DockingParts:
    """The parts of a run: environment, policy and, for ``policy=value_gradient``, its learner."""
    p = from_config(cfg.env)
    sim = DockingSim(p, cfg.population, cfg.seed, torch_dtype(cfg), cfg.device)
    pol = cfg.policy
    bandwidth = pol.bandwidth if pol.name == "pd" else p.loops["lateral"].bandwidth
    damping = pol.damping if pol.name == "pd" else p.loops["lateral"].damping
    loops = loop_pd(p, bandwidth, damping, sim.u_max)
    controller = cfg.get("controller")
    input_dim = int(controller.input) if controller is not None else 2
    mimo = pol.name == "value_gradient" and controller is not None and controller.kind == "mimo"
    trials = MimoTrials if mimo else LateralTrials
    env = trials(sim, loops, input_dim)
    if pol.name == "pd":
        return DockingParts(env, lateral_pd(p, bandwidth, damping, 2 * cfg.population,
                                            sim.dtype, sim.device))
    if pol.name == "neurofuzzy":
        return DockingParts(env, build_neurofuzzy(cfg, p, env))
    if pol.name == "lqg":
        design = design_lqg(p, pol.control_weight, pol.filter.process_noise_scale,
                            pol.measurement, STATE_WEIGHTS[pol.state_weight]())
        lqg = LQG(design, cfg.population, sim.dtype, sim.device)
        return DockingParts(env, LQGLateralPolicy(lqg, p.port_arm, pol.measurement))
    return build_ct(cfg, p, env)
