"""Configuration helpers shared by every experiment.

Range checks that types cannot express run right after Hydra composes the config and before
anything is built (DESIGN section 4). Each failure names the offending key.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from torch_ctrl.errors import ConfigError


def select(cfg: DictConfig, key: str) -> Any:
    """Value at dotted ``key`` (``None`` when absent); ``ConfigError`` if it cannot be resolved."""
    try:
        return OmegaConf.select(cfg, key, throw_on_missing=True)
    except Exception as exc:  # omegaconf raises several kinds; all mean "cannot read this key"
        raise ConfigError(f"{key}: {exc}") from exc


def require(cfg: DictConfig, key: str, test: Callable[[Any], bool], what: str) -> Any:
    """Return ``cfg.key`` after checking ``test(value)``; raise ``ConfigError`` naming the key."""
    value = select(cfg, key)
    if value is None:
        raise ConfigError(f"{key} is required ({what})")
    try:
        ok = bool(test(value))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid: must be {what}")
    return value


def _finite_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def require_positive(cfg: DictConfig, key: str) -> float:
    """``cfg.key`` must be a finite number > 0."""
    return require(cfg, key, lambda v: _finite_number(v) and v > 0, "a finite number > 0")


def require_nonnegative(cfg: DictConfig, key: str) -> float:
    """``cfg.key`` must be a finite number >= 0."""
    return require(cfg, key, lambda v: _finite_number(v) and v >= 0, "a finite number >= 0")


def require_positive_int(cfg: DictConfig, key: str) -> int:
    """``cfg.key`` must be an integer >= 1."""
    return require(cfg, key, lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
                   "an integer >= 1")


def require_bool(cfg: DictConfig, key: str) -> bool:
    """``cfg.key`` must be ``true`` or ``false``."""
    return require(cfg, key, lambda v: isinstance(v, bool), "true or false")


def require_choice(cfg: DictConfig, key: str, choices: tuple[str, ...]) -> str:
    """``cfg.key`` must be one of ``choices``."""
    return require(cfg, key, lambda v: v in choices, f"one of {list(choices)}")


def require_positive_list(cfg: DictConfig, key: str, length: int | None = None,
                          integer: bool = False) -> list:
    """``cfg.key`` must be a list of positive numbers (of ``length`` items, if given)."""
    def ok(v: Any) -> bool:
        if not isinstance(v, (list, tuple, ListConfig)):
            return False
        if length is not None and len(v) != length:
            return False
        return all(_finite_number(x) and x > 0 and (not integer or isinstance(x, int)) for x in v)
    kind = "integers" if integer else "numbers"
    n = f"{length} " if length is not None else ""
    return list(require(cfg, key, ok, f"a list of {n}positive {kind}"))


def check_common(cfg: DictConfig) -> None:
    """Top-level keys every experiment shares: ``seed``, ``population``, ``trials``, ``device``,
    ``dtype``."""
    require(cfg, "seed", lambda v: isinstance(v, int) and v >= 0, "an integer >= 0")
    require_positive_int(cfg, "population")
    require_positive_int(cfg, "trials")
    require_choice(cfg, "dtype", ("float32", "float64"))
    require(cfg, "threads", lambda v: isinstance(v, int) and v >= 0,
            "an integer >= 0 (0: torch's default)")
    device = require(cfg, "device", lambda v: isinstance(v, str), "a torch device string")
    try:
        dev = torch.device(device)
    except RuntimeError as exc:
        raise ConfigError(f"device={device!r} is invalid: {exc}") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={device!r}: CUDA is not available on this machine")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ConfigError(f"device={device!r}: this machine has {torch.cuda.device_count()} "
                          f"CUDA device(s)")


def torch_dtype(cfg: DictConfig) -> torch.dtype:
    """The ``torch.dtype`` named by ``cfg.dtype``."""
    return {"float32": torch.float32, "float64": torch.float64}[cfg.dtype]


def flatten(cfg: Mapping | DictConfig, prefix: str = "") -> dict[str, Any]:
    """Flatten a nested config into ``{"a.b": scalar}`` (for TensorBoard hparams)."""
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    out: dict[str, Any] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple)):
            out[key] = str(list(v))
        elif v is None:
            out[key] = "null"
        else:
            out[key] = v
    return out
