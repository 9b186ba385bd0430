"""``learner=fvi`` on the docking: continuous fitted value iteration plans each lateral axis's
value offline on the known lateral error model, and the 10,000 s docking simulation then flies
the value-gradient law of the planned value, with learning and exploration off
(``experiment=docking_fvi``; docs/docking_beyond.md, "Fitted value iteration").

The plant of the planning is the per-axis learner's own model (``LateralErrorModel``, the
simulator's design ``f`` through autograd): its normalised state ``(e_rtrans / 0.3 m,
de_rtrans/dt / 0.03 m/s)`` (with ``controller.input=4`` also the ``e_p2p`` pair), its action the
lateral thrust as a fraction of ``thrust_max``, its step ``learner.plan_dt`` (one Runge-Kutta 4
step of ``f`` with the command held; absent: the controller's ``env.controller_dt``), its reward
the docking learner's ``env.reward`` (eq. 7.4-7.6 on the error and its rate, as a rate; with
``learner.state_weight=error`` the error part of eq. 7.5 alone, ``-42 e^2``: LQG's
``policy.state_weight=error``, the frontier's weight, docs/lqg.md) less the action cost ``h(u)``
of ``policy.c`` where ``policy.action_cost`` is true. The guidance point's
motion (the disturbance), the navigation filter and the attitude's share of ``e_p2p`` are not in
the model, as they are not in the TD learner's known model. Learner ``2 i + a`` plans axis ``a``
(y, z: their Clohessy-Wiltshire stiffnesses differ) of simulation ``i`` from its own generator.

``learner.failures=absorb`` ends a roll-out where a state leaves the bounds (``|x_k| >= 1``):
its value there is the reward's one-off penalty (-15, -25) and nothing after it, which is what a
crossing costs in the docking (the one-off penalty, then a restart in perfect alignment, where
the value is the peak ``V* = 0``): ``penalty_reward = penalty / tau_v``.

Why a planning step below the controller's: the greedy law is the continuous-time one (eq.
3.20, ``u = u_max s(B^T dV/dx / c)``), and evaluated by roll-outs that hold it over a step as
long as the docking's 1 s, it has no stable fixed point for ``c <= 1.35`` (``fixed_point_gain``
finds none: each value's greedy gain is larger than the gain whose value it is, until the
sampled loop is unstable); planned at 0.25 s (``experiment=docking_fvi``) the fixed point is
within 5 % of the continuous-time LQR gain, and the docking flies that law at its own 1 s.

The greedy test of an iteration (``learner.test_every``) is the planned law's gain at the origin,
``K_p = dF/de`` (N/m) and ``K_d = dF/de_d`` (N s/m) per learner, beside the fixed point of the
same equations for the local linear-quadratic problem (``fixed_point_gain``: the policy
``u = -(2/c) B^T X x`` evaluated by the target's own roll-out, discount and rectangle-rule reward),
the oracle a converged planner's gain is measured against. The docking simulation is the test
that counts: windows inside the bounds, RMS ``e_p2p``, fuel.
"""

from __future__ import annotations

import math

import torch
from omegaconf import DictConfig

from torch_ctrl.classic import lqr
from torch_ctrl.classic.lqg import error_weight
from torch_ctrl.config import is_finite_number, require, require_choice, select
from torch_ctrl.ct.fvi import FittedValueIteration
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as ct_build
from torch_ctrl.experiments import _fvi
from torch_ctrl.systems.docking.lateral import LateralErrorModel
from torch_ctrl.systems.docking.params import DockingParams
from torch_ctrl.systems.docking.rewards import REWARDS
from torch_ctrl.trainers.fvi_trainer import FVITrainer

SCATTERED = "torch_ctrl.approximators.scattered_nrbf.ScatteredNRBF"
STATE_WEIGHTS = ("reward", "error")   # env.reward, or -42 e^2 (lqg.error_weight)
PROBE = 1e-3          # the gain's central difference, in bounds (inside the unsaturated region)


def is_fvi(cfg: DictConfig) -> bool:
    """Whether a docking config plans by fitted value iteration (``learner=fvi``)."""
    return select(cfg, "learner.kind") == "fvi"


# ---------------------------------------------------------------------------------- config
def validate(cfg: DictConfig, layout: str, n: int) -> None:
    """Every key ``learner=fvi`` reads on the docking (``policy=value_gradient``, per axis:
    ``n`` inputs); each ``ConfigError`` names its key."""
    if layout != "per_axis":
        raise ConfigError(f"controller.kind={layout} with learner=fvi: fitted value iteration "
                          "plans per lateral axis only (controller=per_axis)")
    require(cfg, "approximator._target_", lambda v: v != SCATTERED,
            "not the SOM-placed NRBF with learner=fvi (its centres follow a TD learner's "
            "visits): approximator=goal_peaked, mlp or nrbf")
    ct_build.validate_approximator(cfg, "approximator", in_dim=n)
    ct_build.validate_model(cfg, state_dim=n, action_dim=1)
    require(cfg, "model.kind", lambda v: v == "known",
            "known: learner=fvi plans on the docking's lateral error model (a fitted one: "
            "issue 32)")
    _fvi.validate_learner(cfg)
    if select(cfg, "learner.state_weight") is not None:
        require_choice(cfg, "learner.state_weight", STATE_WEIGHTS)
    if select(cfg, "learner.plan_dt") is not None:
        dt = float(cfg.env.controller_dt)
        require(cfg, "learner.plan_dt", lambda v: is_finite_number(v) and 0 < v <= dt,
                f"a step in (0, env.controller_dt={dt}] s (null: env.controller_dt)")
    require_choice(cfg, "init.kind", ("zero",))


# ---------------------------------------------------------------------------------- plant
class LateralPlan:
    """The planning plant of the per-axis learners (module docstring): ``LateralErrorModel``'s
    ``f`` for a population of state batches ``(2P, N, n)`` (and, for the docking's own steps,
    of states ``(2P, n)``), its reward, region, goal and start.

    Args:
        model: the learners' known model (its ``state_low``/``state_high``: the region).
        reward: ``env.reward`` (``linear``, ``saddle``, ``sqrt``): the one-off penalty, and the
            reward rate with ``state_weight="reward"``.
        tau_v: the discount (the absorbed penalty's rate, ``learner.failures=absorb``).
        dt: the planner's model step, s.
        state_weight: ``"reward"`` (``env.reward``) or ``"error"`` (``-q_11 e^2``, ``q_11 = 42``
            of eq. 7.5: ``classic.lqg.error_weight``).
    """

    action_dim = 1
    u_max = 1.0

    def __init__(self, model: LateralErrorModel, reward: str, tau_v: float, dt: float,
                 state_weight: str = "reward") -> None:
        self.model = model
        self.state_dim = model.state_dim
        self.periodic = tuple(model.periodic)
        self.state_low, self.state_high = list(model.state_low), list(model.state_high)
        self.goal_state = [0.0] * self.state_dim
        self.dt = dt
        self._reward, penalty = REWARDS[reward]
        if state_weight == "error":
            q11 = float(error_weight()[0, 0])
            self._reward = lambda e, e_d: -q11 * e * e
        self.quadratic = state_weight == "error" or reward == "saddle"   # at the origin
        self.penalty_reward = penalty / tau_v
        # the reward is on e_p2p and its rate: with controller.input=4 its own pair
        self._e = 2 if self.state_dim == 4 else 0
        self._eb, self._rb = model.error_bound, model.rate_bound

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``dx/dt`` of ``x`` ``(2P, n)`` or ``(2P, N, n)`` under ``u`` (the same with 1)."""
        if x.dim() == 2:
            return self.model.f(x, u)
        return torch.vmap(self.model.f, in_dims=1, out_dims=1)(x, u)

    def reward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The docking learner's reward rate at ``x`` ``(..., n)``: ``(...)``."""
        return self._reward(x[..., self._e] * self._eb, x[..., self._e + 1] * self._rb)

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        """Outside the trial bounds: a normalised error or rate of magnitude >= 1."""
        return (x.abs() >= 1).any(-1)

    def initial_state(self, generator=None) -> torch.Tensor:
        """The docking's start and every restart: perfect alignment."""
        return torch.zeros(self.state_dim, dtype=torch.float64)


# ---------------------------------------------------------------------------------- planner
def build_planner(cfg: DictConfig, p: DockingParams, system: LateralErrorModel,
                  gens: list[torch.Generator]
                  ) -> tuple[FVITrainer, ValueGradientPolicy, LateralPlan]:
    """The planner (``FVITrainer``) of every learner's value, the value-gradient policy that
    flies it and the planning plant: nothing runs yet. The value is the planner's
    (``planner.value``)."""
    dtype, device = system.sim.dtype, system.sim.device
    ln, n = cfg.learner, 2 * cfg.population
    plan_dt = select(cfg, "learner.plan_dt")
    plan = LateralPlan(system, p.reward, float(ln.tau_v),
                       p.controller_dt if plan_dt is None else float(plan_dt),
                       select(cfg, "learner.state_weight") or "reward")
    value = ct_build.build_approximator(cfg.approximator, n, plan.state_low, plan.state_high,
                                        plan.periodic, 1, gens, dtype, device,
                                        goal=ct_build.goal_of(cfg, plan))
    policy = ValueGradientPolicy(KnownModel(plan), u_max=plan.u_max, c=float(cfg.policy.c),
                                 squash=cfg.policy.squash)
    rho = ct_build.reward_rate(cfg, plan, plan.u_max)
    objective = FittedValueIteration(
        policy, _fvi.model_step(plan, plan.dt), rho, plan.dt, float(ln.tau_v), int(ln.horizon),
        float(ln.lam), failed=plan.failed if ln.failures == "absorb" else None,
        penalty=plan.penalty_reward)
    optimizer = _fvi.OPTIMIZERS[ln.optimizer](value.parameters(), lr=float(ln.lr))
    sampler = _fvi.StateSampler(cfg, plan, objective, value, gens, dtype, device)

    def test(trainer: FVITrainer) -> dict[str, torch.Tensor]:
        return gains(trainer.objective, trainer.value, p, plan.state_dim)
    planner = FVITrainer(objective, value, optimizer, sampler, gens, int(ln.iterations),
                         int(ln.epochs), int(ln.batch), polyak=float(ln.polyak), test=test,
                         test_every=int(ln.test_every), on_divergence=ln.on_divergence,
                         plant=plan)
    return planner, policy, plan


def gains(objective: FittedValueIteration, value, p: DockingParams, n: int
          ) -> dict[str, torch.Tensor]:
    """The greedy law's gain at the origin of every learner, by a central difference of its
    command: ``k_p`` (N/m) and ``k_d`` (N s/m), each ``(2P,)``."""
    ref = next(value.parameters())
    steps = torch.zeros(4, n, dtype=ref.dtype, device=ref.device)
    for i, j in enumerate((0, 1)):
        steps[2 * i, j], steps[2 * i + 1, j] = PROBE, -PROBE
    u = objective.greedy(value, steps[None].expand(value.population, -1, -1))[..., 0]
    du = torch.stack([(u[:, 0] - u[:, 1]), (u[:, 2] - u[:, 3])], 1) / (2 * PROBE)
    return {"k_p": du[:, 0] * p.thrust_max / p.error_bound,
            "k_d": du[:, 1] * p.thrust_max / p.rate_bound}


def linear_step(objective: FittedValueIteration, plan: LateralPlan
                ) -> tuple[torch.Tensor, ...]:
    """``A, A_d (2P, n, n)`` and ``B, B_d (2P, n, 1)``: the continuous ``f = A x + B u`` and the
    planner's model step ``x' = A_d x + B_d u`` (both linear: read off unit states and a unit
    action)."""
    L, n = 2 * plan.model.sim.population, plan.state_dim
    dtype, device = plan.model.sim.dtype, plan.model.sim.device
    eye = torch.eye(n, dtype=dtype, device=device)[None].expand(L, -1, -1)
    zero_u = torch.zeros(L, n, 1, dtype=dtype, device=device)
    one = torch.ones(L, 1, 1, dtype=dtype, device=device)
    origin = torch.zeros(L, 1, n, dtype=dtype, device=device)
    return (plan.f(eye, zero_u).transpose(1, 2), objective.step(eye, zero_u).transpose(1, 2),
            plan.f(origin, one).transpose(1, 2), objective.step(origin, one).transpose(1, 2))


def fixed_point_gain(cfg: DictConfig, objective: FittedValueIteration, plan: LateralPlan,
                     p: DockingParams, iterations: int = 5000) -> dict | None:
    """The gain (``k_p`` N/m, ``k_d`` N s/m per learner) at the fixed point of the planner's own
    equations for the local linear-quadratic problem, the oracle of a converged planner: the
    value ``V = -x^T X x``, its greedy law ``u = K x``, ``K = -(2 u_max / c) B^T X`` (eq. 3.20
    unsaturated: both squashes have slope 1 at 0), and ``X`` the value of ``K`` under the
    target's own roll-out, ``X = w (Q + R K^T K) + gamma A_K^T X A_K``, ``A_K = A_d + B_d K``
    (its step ``A_d, B_d``, step reward ``w rho(x_k, u_k)`` and discount ``gamma``), ``Q`` minus
    half the reward's Hessian at the origin, ``R = c / (2 u_max)`` (half ``h''(0)``; 0 without
    ``policy.action_cost``). Found by the damped iteration ``K <- (K + K(X(K))) / 2`` from the
    continuous-time discounted LQR gain (``classic.lqr.discounted_riccati``). ``{"stable":
    False, ...}`` (with the gain where it stopped) where the iteration leaves the gains whose
    sampled loop is stable: the planner then has no fixed point to converge to (a step too long
    for the continuous-time greedy law); ``None`` for a reward that is not quadratic at the
    origin (eq. 7.4, 7.6) and for the 4-D state (``controller.input=4``: its two pairs move
    alike, the reward sees one of them)."""
    if not plan.quadratic or plan.state_dim != 2:
        return None
    n, c, u_max = plan.state_dim, float(cfg.policy.c), plan.u_max
    zero = torch.zeros(n, dtype=torch.float64)
    u0 = torch.zeros(1, 1, dtype=torch.float64)
    hess = torch.func.jacrev(torch.func.jacrev(lambda s: plan.reward(s[None], u0)[0]))(zero)
    q = -0.5 * hess
    r = c / (2 * u_max) if cfg.policy.action_cost else 0.0
    a_c, a_d, b, b_d = (t.double().cpu() for t in linear_step(objective, plan))
    w, g = objective.weight, objective.gamma
    k = torch.stack([-(2 * u_max / c) * b[j].T @ (lqr.discounted_riccati(
        a_c[j], b[j], 2 * q, torch.eye(1, dtype=torch.float64) * (c / u_max),
        objective.tau_v) / 2) for j in range(len(b))])          # (L, 1, n)
    eye = torch.eye(n * n, dtype=torch.float64)
    stable = True
    for _ in range(iterations):
        a_k = a_d + b_d @ k
        if bool((torch.linalg.eigvals(a_k).abs() >= 1).any()):
            stable = False
            break
        kron = torch.einsum("bki,blj->bijkl", a_k, a_k).reshape(-1, n * n, n * n)
        rhs = (w * (q + r * k.transpose(1, 2) @ k)).reshape(-1, n * n, 1)
        x = torch.linalg.solve(eye - g * kron, rhs).reshape(-1, n, n)
        new = -(2 * u_max / c) * b.transpose(1, 2) @ x
        settled = bool(((new - k).abs() <= 1e-12 * new.abs().max()).all())
        k = (k + new) / 2
        if settled:
            break
    k = k[:, 0]
    return {"stable": stable, "k_p": (k[:, 0] * p.thrust_max / p.error_bound).tolist(),
            "k_d": (k[:, 1] * p.thrust_max / p.rate_bound).tolist()}


# ---------------------------------------------------------------------------------- outputs
def progress_line(planner: FVITrainer, k: int) -> str:
    """A planning iteration's line: the fit, the target and, after a test, the mean gain."""
    h = planner.history
    test = ""
    if "k_p" in h.data and not bool(h["k_p"][:, k].isnan().all()):
        test = (f" | gain K_p {h['k_p'][:, k].nanmean():6.1f} N/m, K_d "
                f"{h['k_d'][:, k].nanmean():7.1f} N s/m")
    return (f"planning {k + 1:4d}/{planner.iterations} | fit loss "
            f"{h['fit_loss'][:, k].nanmean():.2e} | target mean "
            f"{h['target_mean'][:, k].nanmean():9.3f}{test} | {planner.train_s:.1f} s")


class PlanningReporter:
    """``post_iteration`` hook: a progress line every ``every`` iterations (and the last),
    TensorBoard scalars (``planning/fit_loss``, ``planning/target_mean``, ``planning/k_p``,
    ``planning/k_d``) where a logger is given."""

    def __init__(self, every: int, logger=None) -> None:
        self.every, self.logger = every, logger

    def __call__(self, planner: FVITrainer, k: int) -> None:
        h = planner.history
        if self.logger is not None:
            tags = {f"planning/{m}": float(h[m][:, k].nanmean()) for m in ("fit_loss",
                                                                           "target_mean")}
            for m in ("k_p", "k_d"):
                if m in h.data and not bool(h[m][:, k].isnan().all()):
                    tags[f"planning/{m}"] = float(h[m][:, k].nanmean())
            self.logger.scalars(tags, k + 1)
        if self.every and ((k + 1) % self.every == 0 or k + 1 == planner.iterations):
            print(progress_line(planner, k), flush=True)


def _per_learner(t: torch.Tensor) -> list[float | None]:
    return [None if not math.isfinite(v) else round(float(v), 6) for v in t.tolist()]


def planning_summary(cfg: DictConfig, planner: FVITrainer, plan: LateralPlan,
                     p: DockingParams) -> dict:
    """``summary.json``'s ``fvi`` node: the planning's iterations, seconds, last fit loss and
    target mean per learner, the planned gain per learner (and per iteration tested) beside the
    fixed point's (``fixed_point_gain``)."""
    h, done = planner.history, planner.completed
    last = max(done - 1, 0)
    final = gains(planner.objective, planner.value, p, plan.state_dim)
    out = {"iterations": int(cfg.learner.iterations), "iterations_run": done,
           "train_s": planner.train_s, "test_s": planner.test_s,
           "samples": int(cfg.learner.samples), "horizon_s": int(cfg.learner.horizon) * plan.dt,
           "fit_loss": _per_learner(h["fit_loss"][:, last]) if done else [],
           "target_mean": _per_learner(h["target_mean"][:, last]) if done else [],
           "k_p": _per_learner(final["k_p"]), "k_d": _per_learner(final["k_d"]),
           "fixed_point": fixed_point_gain(cfg, planner.objective, plan, p),
           "diverged": planner.diverged}
    if "k_p" in h.data:
        tested = [k for k in range(done) if not bool(h["k_p"][:, k].isnan().all())]
        out["gain_per_iteration"] = {
            "iteration": [k + 1 for k in tested],
            "k_p": [round(float(h["k_p"][:, k].nanmean()), 3) for k in tested],
            "k_d": [round(float(h["k_d"][:, k].nanmean()), 3) for k in tested]}
    return out


def planning_line(node: dict) -> str:
    """The planning's result line: seconds, the mean planned gain and the fixed point's."""
    def mean(v):
        v = [x for x in v if x is not None]
        return sum(v) / len(v) if v else math.nan
    fp = node["fixed_point"]
    oracle = "" if fp is None else (
        f" (fixed point K_p {mean(fp['k_p']):.1f}, K_d {mean(fp['k_d']):.1f})" if fp["stable"]
        else " (no stable fixed point at this planning step)")
    return (f"planned by fitted value iteration: {node['iterations_run']} iterations, "
            f"{node['train_s']:.1f} s | gain at the origin K_p {mean(node['k_p']):.1f} N/m, "
            f"K_d {mean(node['k_d']):.1f} N s/m{oracle}")
