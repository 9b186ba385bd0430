"""Config of a docking run: the compose-time checks of every key it reads, and
``DockingParams`` from ``cfg.env`` (the experiment layer; ``systems/docking`` knows nothing of
config). ``validate`` reads top-down, one group after the other: the simulator (``env``), the
lateral controller (``policy``; for ``value_gradient`` also ``controller``, ``approximator``,
``model``, ``learner`` and ``init``, through the continuous-time task's shared checks of
``_ct_build``), the logger and ``resume``. Nothing here builds.
"""

from __future__ import annotations

import math
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from torch_ctrl.classic.lqg import MEASUREMENTS, STATE_WEIGHTS
from torch_ctrl.config import (is_finite_number, require, require_bool, require_choice,
                               require_nonnegative, require_number, require_positive,
                               require_positive_int, require_positive_list, select)
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build, _docking_fvi
from torch_ctrl.systems.docking.params import LOOPS, DockingParams, Loop, Mismatch
from torch_ctrl.systems.docking.rewards import REWARDS

POLICIES = ("pd", "lqg", "neurofuzzy", "value_gradient")
CONTROLLERS = ("per_axis", "mimo")
INITS = ("zero", "random", "pd")


def per_axis(v) -> list[float] | None:
    """A number or a list of 2 finite numbers (y, z axis) as a list of 2 floats; ``None`` if
    it is neither."""
    values = [v, v] if is_finite_number(v) else (
        list(v) if isinstance(v, (list, tuple)) or OmegaConf.is_list(v) else None)
    if values is None or len(values) != 2 or not all(is_finite_number(x) for x in values):
        return None
    return [float(x) for x in values]


def nrbf_block(node: DictConfig, n: int) -> dict | None:
    """The approximator config of one axis block (``n`` inputs) of a MIMO grid NRBF whose two
    blocks have the same counts and widths (its PD start is fitted on the block alone);
    ``None`` for anything else."""
    if not node._target_.endswith(".NRBF"):
        return None
    counts = [int(c) for c in node.counts]
    width = node.width
    widths = [float(w) for w in width] if OmegaConf.is_list(width) else [float(width)] * 2 * n
    if counts[:n] != counts[n:] or widths[:n] != widths[n:]:
        return None
    return {"counts": counts[:n], "width": widths[:n]}


def _multiple(value: float, step: float) -> bool:
    ratio = value / step
    return abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1


def validate(cfg: DictConfig) -> None:
    """Every check of a docking run's config (module docstring); each ``ConfigError`` names its
    key."""
    require_choice(cfg, "env.name", ("docking",))
    validate_env(cfg)
    name = require_choice(cfg, "policy.name", POLICIES)
    if name == "pd":
        require_positive(cfg, "policy.bandwidth")
        require_positive(cfg, "policy.damping")
    elif name == "lqg":
        require_positive(cfg, "policy.control_weight")
        require_positive(cfg, "policy.filter.process_noise_scale")
        require_choice(cfg, "policy.state_weight", tuple(STATE_WEIGHTS))
        require_choice(cfg, "policy.measurement", MEASUREMENTS)
    elif name == "neurofuzzy":
        _validate_neurofuzzy(cfg)
    else:
        _validate_ct(cfg)
    for key in ("progress_every", "checkpoint_every"):
        require(cfg, f"logger.{key}",
                lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
                "an integer >= 0 (windows; 0: never)")
    for key in ("tensorboard", "figures"):
        require_bool(cfg, f"logger.{key}")
    resume = select(cfg, "resume")
    if resume is not None and not (isinstance(resume, str) and Path(resume).is_file()):
        raise ConfigError(f"resume={resume!r}: no such checkpoint file")


def validate_env(cfg: DictConfig) -> None:
    """Range checks of ``cfg.env`` (a docking env); each ``ConfigError`` names its key."""
    for key in ("orbit_rate", "mass", "port_arm", "target_arm", "hold_distance", "thrust_max",
                "torque_max", "plant_dt", "sensor_period", "controller_dt", "success_time",
                "duration", "bounds.error", "bounds.rate"):
        require_positive(cfg, f"env.{key}")
    require_positive_list(cfg, "env.inertia", length=3)
    for key in ("amplitude", "period"):
        require_positive_list(cfg, f"env.disturbance.{key}", length=2)
    require(cfg, "env.disturbance.rise_fraction",
            lambda v: len(v) == 2 and all(0 < float(x) < 1 for x in v),
            "a list of 2 numbers strictly between 0 and 1")
    require_positive_int(cfg, "env.disturbance.harmonics")
    require_bool(cfg, "env.disturbance.random_phase")
    require_nonnegative(cfg, "env.sensor.position_noise")
    require_nonnegative(cfg, "env.sensor.angle_noise")
    require(cfg, "env.sensor.alpha", lambda v: is_finite_number(v) and 0 < v <= 1, "a number in (0, 1]")
    require(cfg, "env.sensor.beta", lambda v: is_finite_number(v) and 0 <= v < 2, "a number in [0, 2)")
    require_choice(cfg, "env.reward", tuple(REWARDS))
    for loop in LOOPS:
        require_positive(cfg, f"env.loops.{loop}.bandwidth")
        require_positive(cfg, f"env.loops.{loop}.damping")
    require_number(cfg, "env.mismatch.mass", gt=-1)
    require_positive(cfg, "env.mismatch.thrust")
    require_positive_list(cfg, "env.mismatch.disturbance", length=2)
    for key, base in (("plant_dt", "controller_dt"), ("sensor_period", "plant_dt"),
                      ("success_time", "plant_dt"), ("duration", "success_time")):
        value, unit = cfg.env[key], cfg.env[base]
        if not _multiple(value, unit):
            raise ConfigError(f"env.{key}={value} is invalid: must be a whole multiple of "
                              f"env.{base}={unit}")


def _increasing(v) -> bool:
    v = [float(x) for x in v]
    return len(v) >= 2 and all(b > a for a, b in zip(v, v[1:]))


def _validate_neurofuzzy(cfg: DictConfig) -> None:
    require_positive(cfg, "policy.init_bandwidth")
    require_positive(cfg, "policy.init_damping")
    for key in ("e_vertices", "ed_vertices"):
        require(cfg, f"policy.{key}", _increasing, "a strictly increasing list of >= 2 numbers")
    require(cfg, "policy.action_offsets", lambda v: 0.0 in [float(x) for x in v],
            "a list of numbers containing 0 (the PD candidate)")
    require(cfg, "policy.init_q", lambda v: is_finite_number(v) and math.isfinite(v),
            "a finite number")
    require_positive(cfg, "policy.init_penalty")  # > 0: the greedy start is the PD law
    require_positive_int(cfg, "policy.n_steps")
    require_positive(cfg, "policy.discount_time")
    require_positive(cfg, "policy.learning_rate")
    require(cfg, "policy.epsilon", lambda v: is_finite_number(v) and 0 <= v <= 1,
            "a number in [0, 1]")
    require_positive(cfg, "policy.explore_until")


def _validate_ct(cfg: DictConfig) -> None:
    """Checks of the continuous-time learner on the docking (``policy=value_gradient``)."""
    if cfg.get("controller") is None:
        raise ConfigError("controller is required for policy=value_gradient (controller=per_axis)")
    layout = require_choice(cfg, "controller.kind", CONTROLLERS)
    block = require(cfg, "controller.input", lambda v: v in (2, 4) and not isinstance(v, bool),
                    "2 (e_rtrans and its rate, thesis 7.2) or 4 (with e_p2p and its rate, "
                    "eq. 7.1)")
    n, actions = (2 * block, 2) if layout == "mimo" else (block, 1)   # the learner's state, action
    require(cfg, "controller.value_range", lambda v: is_finite_number(v) and v >= 1
            and math.isfinite(v), "a number >= 1 (the value grid's half-width in bounds)")
    if cfg.get("approximator") is None or cfg.get("learner") is None:
        raise ConfigError("policy=value_gradient needs the approximator and learner groups")
    if select(cfg, "learner.kind") is not None:          # learner=fvi (learner=ct_td has none)
        require_choice(cfg, "learner.kind", ("fvi",))
        _docking_fvi.validate(cfg, layout, n)
        return
    _ct_build.validate_approximator(cfg, "approximator", in_dim=n)
    _ct_build.validate_model(cfg, state_dim=n, action_dim=actions)
    ex = "policy.exploration"
    v0 = require(cfg, f"{ex}.v0", lambda v: per_axis(v) is not None,
                 "a number or a list of 2 numbers (y, z axis)")
    v0s = per_axis(v0)
    v1 = require(cfg, f"{ex}.v1", lambda v: per_axis(v) is not None and all(
        b > a for a, b in zip(v0s, per_axis(v))),
        f"a number or a list of 2 numbers, each > {ex}.v0={v0}")
    # the shared learner checks take one v0 < v1: the per-axis pair, checked above, as one
    scalar = OmegaConf.merge(cfg, {"policy": {"exploration": {
        "v0": min(v0s), "v1": max(per_axis(v1)) + 1.0}}})
    _ct_build.validate_learner(scalar)
    if cfg.policy.exploration.schedule == "linear_decay":
        raise ConfigError(f"{ex}.schedule=linear_decay decays by trial, and a docking run's "
                          f"trials end when the plant says: use {ex}.schedule=time_decay")
    dt, kappa = float(cfg.env.controller_dt), float(cfg.learner.kappa)
    if cfg.learner.integrator == "euler" and dt >= kappa:
        raise ConfigError(f"learner.integrator=euler with env.controller_dt={dt} >= "
                          f"learner.kappa={kappa} is unstable (trace decay 1 - dt/kappa <= 0): "
                          "use learner.integrator=exact or a smaller env.controller_dt")
    _ct_build.validate_noise_filter(cfg, dt)
    kind = require_choice(cfg, "init.kind", INITS)
    if kind == "pd" and cfg.policy.squash != "clip":
        raise ConfigError(f"init=pd with policy.squash={cfg.policy.squash}: the PD-shaped start "
                          "leaves out the sigmoid (thesis 7.3); use policy.squash=clip")
    if kind == "random":
        require_positive(cfg, "init.scale")
    if kind == "pd":
        for key in ("bandwidth", "damping"):
            if OmegaConf.select(cfg, f"init.{key}", default=None) is None:
                raise ConfigError(f"init=pd needs a PD design: init.{key} is missing")
            require_positive(cfg, f"init.{key}")
        lifted = layout == "mimo" and nrbf_block(cfg.approximator, block)
        fit = block if lifted else n               # a MIMO grid NRBF is fitted on one block
        require(cfg, "init.grid_points", lambda v: isinstance(v, int)
                and not isinstance(v, bool) and 3 <= v and v ** fit <= 4096,
                f"an integer >= 3 with grid_points^{fit} <= 4096 fit states (a {fit}-D fit: "
                f"controller.kind={layout}, controller.input={block})")
        require(cfg, "init.value_weight", lambda v: is_finite_number(v) and v > 0
                and math.isfinite(v), "a number > 0")
        require_positive_int(cfg, "init.iterations")
        require_choice(cfg, "init.model_gain", ("design", "zero"))
        require(cfg, "init.fit_seed", lambda v: isinstance(v, int) and not isinstance(v, bool)
                and v >= 0, "an integer >= 0")


def from_config(env: DictConfig) -> DockingParams:
    """Build ``DockingParams`` (the design model, with the plant's ``mismatch``) from a validated
    ``cfg.env``."""
    d, s, m = env.disturbance, env.sensor, env.mismatch
    return DockingParams(
        orbit_rate=float(env.orbit_rate), mass=float(env.mass),
        inertia=tuple(float(v) for v in env.inertia), port_arm=float(env.port_arm),
        target_arm=float(env.target_arm), hold_distance=float(env.hold_distance),
        thrust_max=float(env.thrust_max), torque_max=float(env.torque_max),
        amplitude=tuple(float(v) for v in d.amplitude), period=tuple(float(v) for v in d.period),
        rise_fraction=tuple(float(v) for v in d.rise_fraction), harmonics=int(d.harmonics),
        random_phase=bool(d.random_phase), position_noise=float(s.position_noise),
        angle_noise=float(s.angle_noise), filter_alpha=float(s.alpha), filter_beta=float(s.beta),
        plant_dt=float(env.plant_dt), sensor_period=float(env.sensor_period),
        controller_dt=float(env.controller_dt), error_bound=float(env.bounds.error),
        rate_bound=float(env.bounds.rate), success_time=float(env.success_time),
        duration=float(env.duration), reward=str(env.reward),
        loops={k: Loop(float(env.loops[k].bandwidth), float(env.loops[k].damping))
               for k in LOOPS},
        mismatch=Mismatch(mass=float(m.mass), thrust=float(m.thrust),
                          disturbance=tuple(float(v) for v in m.disturbance)))

