"""Config of the docking simulator: compose-time checks of ``cfg.env`` and ``DockingParams``
from it (the experiment layer; ``systems/docking`` knows nothing of config)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from torch_ctrl.config import (is_finite_number, require, require_bool, require_choice,
                               require_nonnegative, require_number, require_positive,
                               require_positive_int, require_positive_list)
from torch_ctrl.errors import ConfigError
from torch_ctrl.systems.docking.params import LOOPS, DockingParams, Loop, Mismatch
from torch_ctrl.systems.docking.rewards import REWARDS


def per_axis(v) -> list[float] | None:
    """A number or a list of 2 finite numbers (y, z axis) as a list of 2 floats; ``None`` if
    it is neither."""
    values = [v, v] if is_finite_number(v) else (
        list(v) if isinstance(v, (list, tuple)) or OmegaConf.is_list(v) else None)
    if values is None or len(values) != 2 or not all(is_finite_number(x) for x in values):
        return None
    return [float(x) for x in values]


def _multiple(value: float, step: float) -> bool:
    ratio = value / step
    return abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1


def validate(cfg: DictConfig) -> None:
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

