"""Build the parts of a docking run from a validated config (the experiment layer).

Every lateral controller runs through the one trainer (``CTTrainer``) on ``LateralTrials``:
``policy=pd``, ``policy=lqg`` and ``policy=neurofuzzy`` as policies without a value learner, ``policy=
value_gradient`` as the continuous-time learner of chapter 3 (thesis 7.2) with its value
function, model, exploration and start (``init``).
"""

from __future__ import annotations

import math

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
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.shaping import fit_command
from torch_ctrl.experiments import _ct_build as ct_build
from torch_ctrl.experiments import _docking_config as docking_config
from torch_ctrl.experiments._docking_config import from_config
from torch_ctrl.fuzzy.fql import FuzzyQController
from torch_ctrl.fuzzy.partition import TriangularGrid
from torch_ctrl.fuzzy.policy import FuzzyLateralPolicy
from torch_ctrl.systems.docking.lateral import LateralErrorModel, LateralTrials
from torch_ctrl.systems.docking.params import DockingParams, Loop
from torch_ctrl.systems.docking.simulator import DockingSim

LOOP_DESIGNS = ("range", "lateral", "lateral", "attitude", "attitude", "attitude")
NOISE_BLOCK_S = 400.0   # seconds of exploration noise drawn per learner at a time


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


def learner_generators(seed: int, population: int) -> list[torch.Generator]:
    """Generator of learner ``2 i + a`` (axis ``a`` of simulation ``i``), from ``seed + i``
    only (DESIGN 2.1)."""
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
    return FuzzyLateralPolicy(fuzzy, env, u_max, sim.penalty)


def output_parameters(value: Approximator) -> list[torch.Tensor]:
    """The parameters of the value's output layer (NRBF: its weights; MLP: the last layer)."""
    if hasattr(value, "weights"):
        return [value.weights[-1], value.biases[-1]]
    return [value.weight]


def value_grid(input_dim: int, points: int, dtype: torch.dtype) -> torch.Tensor:
    """States ``(points^n, n)`` on a regular grid over the bounds ``[-1, 1]^n``."""
    g = torch.linspace(-1.0, 1.0, points, dtype=dtype)
    return torch.stack(torch.meshgrid(*[g] * input_dim, indexing="ij"), -1).reshape(-1, input_dim)


_PD_STARTS: dict[str, tuple[list[torch.Tensor], float]] = {}   # fits of this process, by inputs


def pd_start(cfg: DictConfig, p: DockingParams, system: LateralErrorModel,
             value: Approximator) -> float:
    """``init=pd``: fit one learner's value so that the greedy command is the lateral PD law
    (``ct.shaping``), from a start that does not depend on the seed, and give every learner
    those weights; returns the largest pre-squash command error on the fit grid. The fit
    depends only on the approximator, the PD design, ``c``, the grid and the plant, so a process
    fits each combination once."""
    ini = cfg.init
    key = repr((OmegaConf.to_container(cfg.approximator, resolve=True),
                OmegaConf.to_container(ini, resolve=True), float(cfg.policy.c),
                system.state_low, system.state_high, p))
    if key not in _PD_STARTS:
        _PD_STARTS[key] = _fit_pd_start(cfg, p, system)
    fitted, err = _PD_STARTS[key]
    with torch.no_grad():
        for mine, t in zip(value.parameters(), fitted):
            mine.copy_(t.to(mine).expand_as(mine))
    return err


def _fit_pd_start(cfg: DictConfig, p: DockingParams, system: LateralErrorModel
                  ) -> tuple[list[torch.Tensor], float]:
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
    z_target = law.k_e[0] * states[:, :1] + law.k_r[0] * states[:, 1:2]
    gain = _design_gain(system, dtype)
    err = fit_command(one, gain, cfg.policy.c, states, z_target,
                      value_weight=float(ini.value_weight))
    return [t.detach().clone() for t in one.parameters()], err


def _design_gain(system: LateralErrorModel, dtype: torch.dtype) -> torch.Tensor:
    """``df/du`` (n, 1) of the design model (learner 0's axis; both axes have the same gain)."""
    x = torch.zeros(2 * system.sim.population, system.state_dim, dtype=system.sim.dtype,
                    device=system.sim.device)
    u = torch.zeros(x.shape[0], 1, dtype=x.dtype, device=x.device, requires_grad=True)
    rows = [torch.autograd.grad(system.f(x, u)[0, k], u)[0][0] for k in range(system.state_dim)]
    return torch.stack(rows).to(dtype).cpu()


def apply_init(cfg: DictConfig, p: DockingParams, system: LateralErrorModel,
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


def build_ct(cfg: DictConfig, p: DockingParams, env: LateralTrials
             ) -> tuple[object, ValueGradientPolicy, FilteredNoise | None, dict]:
    """Value learner, value-gradient policy and exploration of ``policy=value_gradient``."""
    sim, n = env.sim, 2 * cfg.population
    dtype, device = sim.dtype, sim.device
    rng = float(cfg.controller.value_range)
    system = LateralErrorModel(sim, env.input_dim)
    system.state_low, system.state_high = [-rng] * env.input_dim, [rng] * env.input_dim
    gens = learner_generators(cfg.seed, cfg.population)
    model = ct_build.build_model(cfg, system, n, gens, dtype, device)
    value = ct_build.build_approximator(cfg.approximator, n, system.state_low, system.state_high,
                                     system.periodic, 1, gens, dtype, device)
    fit_error = apply_init(cfg, p, system, value, gens)
    learner = ct_build.build_value_learner(cfg, value, p.controller_dt)
    policy = ValueGradientPolicy(model, u_max=1.0, c=cfg.policy.c, squash=cfg.policy.squash)
    noise = None
    ex = cfg.policy.exploration
    if ex.enabled:
        per_axis = lambda v: torch.tensor(  # noqa: E731
            docking_config.per_axis(v), dtype=dtype, device=device).repeat(cfg.population)
        noise = FilteredNoise(n, 1, p.controller_dt, ex.tau_n, ex.sigma_0, per_axis(ex.v0),
                              per_axis(ex.v1), round(NOISE_BLOCK_S / p.controller_dt), gens,
                              dtype, device, discretisation=ex.discretisation)
    design = p.loops["lateral"]
    info = {"pd_fit_error": fit_error, "generators": gens,   # frozen learners fly the PD law
            "fallback": lateral_pd(p, design.bandwidth, design.damping, n, dtype, device)}
    return learner, policy, noise, info


def build(cfg: DictConfig) -> tuple[LateralTrials, object | None, object, FilteredNoise | None,
                                    dict]:
    """Environment, value learner (or ``None``), policy, noise and build facts of a run."""
    p = from_config(cfg.env)
    sim = DockingSim(p, cfg.population, cfg.seed, torch_dtype(cfg), cfg.device)
    pol = cfg.policy
    bandwidth = pol.bandwidth if pol.name == "pd" else p.loops["lateral"].bandwidth
    damping = pol.damping if pol.name == "pd" else p.loops["lateral"].damping
    loops = loop_pd(p, bandwidth, damping, sim.u_max)
    controller = cfg.get("controller")
    input_dim = int(controller.input) if controller is not None else 2
    env = LateralTrials(sim, loops, input_dim)
    n = 2 * cfg.population
    if pol.name == "pd":
        return env, None, lateral_pd(p, bandwidth, damping, n, sim.dtype, sim.device), None, {}
    if pol.name == "neurofuzzy":
        return env, None, build_neurofuzzy(cfg, p, env), None, {}
    if pol.name == "lqg":
        design = design_lqg(p, pol.control_weight, pol.filter.process_noise_scale,
                            pol.measurement, STATE_WEIGHTS[pol.state_weight]())
        lqg = LQG(design, cfg.population, sim.dtype, sim.device)
        return env, None, LQGLateralPolicy(lqg, env, pol.measurement), None, {}
    learner, policy, noise, info = build_ct(cfg, p, env)
    return env, learner, policy, noise, info
