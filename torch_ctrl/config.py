"""Configuration helpers shared by every experiment: one rule set for values, and the record of
which keys a task reads.

Range checks that types cannot express run right after Hydra composes the config and before anything
is built (docs/architecture.md#configuration). Each failure names the offending key. One rule holds
for every value read through ``require`` (and so through every ``require_*`` helper): NaN and
infinities are refused, in lists too, and a boolean is accepted only by a key documented as
``true or false`` (YAML's ``true`` is Python's ``1``; without this rule ``seed=true`` would be
seed 1). ``is_finite_number`` is the one "is a finite number" predicate.

Every key a task's ``validate`` reads goes through ``select``; inside ``track_reads()`` those keys
are recorded, so ``experiments.validate`` can refuse the keys no task reads (an appended ``+key``,
a group the task does not use).
"""

from __future__ import annotations

import contextlib
import contextvars
import difflib
import importlib
import importlib.util
import inspect
import math
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import torch
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from torch_ctrl.errors import ConfigError, first_line

BOOLEAN = "true or false"   # the documented domain of every boolean key

_reads: contextvars.ContextVar[tuple[set[str], ...]] = contextvars.ContextVar("reads",
                                                                               default=())


@contextlib.contextmanager
def track_reads() -> Iterator[set[str]]:
    """Record the dotted keys ``select`` reads inside the block (yields the growing set; blocks
    nest, each records every read inside it)."""
    keys: set[str] = set()
    token = _reads.set((*_reads.get(), keys))
    try:
        yield keys
    finally:
        _reads.reset(token)


def is_finite_number(value: Any) -> bool:
    """``value`` is a real number (``int`` or ``float``), not a boolean, not NaN, not infinite."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def is_integer(value: Any) -> bool:
    """``value`` is an ``int`` and not a boolean."""
    return isinstance(value, int) and not isinstance(value, bool)


class _MissingValue(ConfigError):
    """A mandatory key (``???``) that the command did not set."""


def select(cfg: DictConfig, key: str) -> Any:
    """Value at dotted ``key`` (``None`` when absent); ``ConfigError`` if it cannot be resolved
    (one line: a mandatory key left unset is named with the override that sets it). The key
    counts as read (``track_reads``)."""
    for reads in _reads.get():
        reads.add(key)
    try:
        return OmegaConf.select(cfg, key, throw_on_missing=True)
    except MissingMandatoryValue:
        raise _MissingValue(f"{key} is required: it has no value; set it on the command line, "
                            f"{key}=...") from None
    except Exception as exc:  # omegaconf raises several kinds; all mean "cannot read this key"
        raise ConfigError(f"{key}: {first_line(exc)}") from exc


def _refused(value: Any, booleans: bool) -> bool:
    """The shared rule: NaN, infinities and (unless ``booleans``) booleans, at any depth."""
    if isinstance(value, bool):
        return not booleans
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, (list, tuple, ListConfig)):
        return any(_refused(v, booleans) for v in value)
    if isinstance(value, (Mapping, DictConfig)):
        return any(_refused(v, booleans) for v in value.values())
    return False


INT64 = 2 ** 63               # integers must lie in [-INT64, INT64): torch's and numpy's int64
MAGNITUDE = 1e100             # |x| of a nonzero number in [1 / MAGNITUDE, MAGNITUDE]: products
                              # and squares of config values stay finite and normal in float64


def _extreme(value: Any) -> str | None:
    """Why ``value`` (at any depth) is a numeric extreme no run can use, or ``None``: an
    integer past 64 bits, a float near the largest double or a denormal one."""
    if isinstance(value, (list, tuple, ListConfig)):
        return next((w for w in map(_extreme, value) if w is not None), None)
    if isinstance(value, (Mapping, DictConfig)):
        return next((w for w in map(_extreme, value.values()) if w is not None), None)
    if isinstance(value, bool):
        return None
    if isinstance(value, int) and not -INT64 <= value < INT64:
        return "integers must fit in 64 bits"
    if isinstance(value, float) and math.isfinite(value) and value != 0 and not (
            1 / MAGNITUDE <= abs(value) <= MAGNITUDE):
        return "a nonzero number's magnitude must lie in [1e-100, 1e100]"
    return None


def require(cfg: DictConfig, key: str, test: Callable[[Any], bool], what: str) -> Any:
    """Return ``cfg.key`` after checking ``test(value)``; raise ``ConfigError`` naming the key.

    ``what`` is the key's documented domain, used in the message. NaN and infinities always fail;
    booleans fail unless ``what`` starts with ``true or false`` (``BOOLEAN``); numeric extremes
    (``_extreme``: past 64 bits, beyond 1e100 or below 1e-100) fail with their own reason.
    """
    try:
        value = select(cfg, key)
    except _MissingValue:
        raise ConfigError(f"{key} is required ({what}): set it on the command line, "
                          f"{key}=...") from None
    if value is None:
        raise ConfigError(f"{key} is required ({what})")
    extreme = _extreme(value)
    if extreme is not None:
        raise ConfigError(f"{key}={_show(value)} is invalid: {extreme}")
    try:
        ok = not _refused(value, what.startswith(BOOLEAN)) and bool(test(value))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"{key}={_show(value)} is invalid: must be {what}")
    return value


def _show(value: Any) -> str:
    if isinstance(value, (ListConfig, DictConfig)):
        value = OmegaConf.to_container(value)
    return repr(value)


def _interval(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    low = (f"({gt}" if gt is not None else f"[{ge}") if gt is not None or ge is not None else None
    high = (f"{lt})" if lt is not None else f"{le}]") if lt is not None or le is not None else None
    if low and high:
        return f" in {low}, {high}"
    if low:
        return f" > {gt}" if gt is not None else f" >= {ge}"
    if high:
        return f" < {lt}" if lt is not None else f" <= {le}"
    return ""


def in_range(value: Any, gt: float | None = None, ge: float | None = None,
             lt: float | None = None, le: float | None = None, integer: bool = False) -> bool:
    """``value`` is a finite number (an integer if ``integer``) inside the given bounds."""
    if not (is_integer(value) if integer else is_finite_number(value)):
        return False
    return ((gt is None or value > gt) and (ge is None or value >= ge)
            and (lt is None or value < lt) and (le is None or value <= le))


def domain(gt: float | None = None, ge: float | None = None, lt: float | None = None,
           le: float | None = None, integer: bool = False) -> str:
    """The words for the domain ``in_range`` checks, for example ``a finite number in (0, 2)``."""
    return ("an integer" if integer else "a finite number") + _interval(gt, ge, lt, le)


def require_number(cfg: DictConfig, key: str, gt: float | None = None, ge: float | None = None,
                   lt: float | None = None, le: float | None = None) -> float:
    """``cfg.key`` must be a finite number inside the given bounds."""
    return require(cfg, key, lambda v: in_range(v, gt, ge, lt, le), domain(gt, ge, lt, le))


def require_int(cfg: DictConfig, key: str, ge: float | None = None, lt: float | None = None,
                what: str = "") -> int:
    """``cfg.key`` must be an integer ``>= ge`` (and ``< lt``); ``what`` explains the bound."""
    return require(cfg, key, lambda v: in_range(v, ge=ge, lt=lt, integer=True),
                   domain(ge=ge, lt=lt, integer=True) + (f" ({what})" if what else ""))


def require_positive(cfg: DictConfig, key: str) -> float:
    """``cfg.key`` must be a finite number > 0."""
    return require_number(cfg, key, gt=0)


def require_nonnegative(cfg: DictConfig, key: str) -> float:
    """``cfg.key`` must be a finite number >= 0."""
    return require_number(cfg, key, ge=0)


def require_positive_int(cfg: DictConfig, key: str) -> int:
    """``cfg.key`` must be an integer >= 1."""
    return require_int(cfg, key, ge=1)


def require_bool(cfg: DictConfig, key: str) -> bool:
    """``cfg.key`` must be ``true`` or ``false``."""
    return require(cfg, key, lambda v: isinstance(v, bool), BOOLEAN)


def require_choice(cfg: DictConfig, key: str, choices: tuple[str, ...]) -> str:
    """``cfg.key`` must be one of ``choices``."""
    return require(cfg, key, lambda v: isinstance(v, str) and v in choices,
                   f"one of {list(choices)}")


def require_positive_list(cfg: DictConfig, key: str, length: int | None = None,
                          integer: bool = False) -> list:
    """``cfg.key`` must be a non-empty list of positive numbers (of ``length`` items, if given)."""
    def ok(v: Any) -> bool:
        if not isinstance(v, (list, tuple, ListConfig)) or len(v) == 0:
            return False
        if length is not None and len(v) != length:
            return False
        return all(in_range(x, gt=0, integer=integer) for x in v)
    kind = "integers" if integer else "numbers"
    n = f"{length} " if length is not None else ""
    return list(require(cfg, key, ok, f"a list of {n}positive {kind}"))


def require_number_or_list(cfg: DictConfig, key: str, length: int, gt: float | None = None,
                           ge: float | None = None) -> float | list:
    """``cfg.key`` must be a finite number, or a list of ``length`` of them, inside the bounds."""
    def ok(v: Any) -> bool:
        if isinstance(v, (list, tuple, ListConfig)):
            return len(v) == length and all(in_range(x, gt, ge) for x in v)
        return in_range(v, gt, ge)
    words = domain(gt, ge)
    return require(cfg, key, ok, f"{words}, or a list of {length} of them")


def check_common(cfg: DictConfig) -> None:
    """Top-level keys every experiment shares: ``seed``, ``population``, ``trials``, ``device``,
    ``dtype``, ``threads``."""
    seed = require_int(cfg, "seed", ge=0)
    population = require_positive_int(cfg, "population")
    if seed + population > INT64:
        raise ConfigError(f"seed={seed} is invalid: learner i's seed + i must fit in 64 bits "
                          f"(seed + population <= 2**63 with population={population})")
    if select(cfg, "model.trials") is not None:   # trials may be read from it (a preset's
        require_positive_int(cfg, "model.trials")  # ${oc.select:model.trials,...}): named first
    require_positive_int(cfg, "trials")
    require_choice(cfg, "dtype", ("float32", "float64"))
    require_int(cfg, "threads", ge=0, what="0: torch's default")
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


def leaves(cfg: DictConfig | Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"a.b": value}`` of every non-null leaf (lists are leaves), interpolations unresolved;
    Hydra's own ``hydra`` node is left out."""
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=False)
    out: dict[str, Any] = {}
    for k, v in cfg.items():
        if not prefix and k == "hydra":
            continue
        if isinstance(v, Mapping):
            out.update(leaves(v, f"{prefix}{k}."))
        elif v is not None:
            out[f"{prefix}{k}"] = v
    return out


def is_read(key: str, reads: set[str]) -> bool:
    """``key`` or one of its parents is in ``reads``."""
    parts = key.split(".")
    return any(".".join(parts[:i]) in reads for i in range(1, len(parts) + 1))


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


def nearest_keys(key: str, keys: Iterable[str], n: int = 3) -> list[str]:
    """The (at most ``n``) dotted ``keys`` closest to the misspelt ``key``, best first and
    nearly as close as the best (``learner.eta_v`` for ``learner.eta_vv``, not also
    ``learner.tau_v``); ``key``'s own parents are no answer; empty where none is close."""
    def score(k: str) -> float:          # the whole path's likeness and its last name's
        last = difflib.SequenceMatcher(None, key.rsplit(".", 1)[-1], k.rsplit(".", 1)[-1])
        return (difflib.SequenceMatcher(None, key, k).ratio() + last.ratio()) / 2

    candidates = sorted(k for k in set(keys) if not key.startswith(k + "."))
    scored = sorted(((score(k), k) for k in candidates), key=lambda s: -s[0])
    best = scored[0][0] if scored else 0.0
    return [k for r, k in scored[:n] if r >= max(0.75, best - 0.1)]


def import_class(target: str, key: str, what: str) -> type:
    """The class ``target`` (``module.Class``, a module on the Python path) names, for the key
    ``key`` (``env._target_``) naming ``what`` (``the plant``). A failure is a one-line
    ``ConfigError`` that tells the real cause apart: no such module, a module without that
    class, or the module's own import failing (the dependency it misses named)."""
    parts = target.split(".")
    if len(parts) < 2 or not all(p.isidentifier() for p in parts):
        raise ConfigError(f"{key}={target!r} is invalid: must be {what}'s class, module.Class")
    module, missing = None, parts[0]
    for i in range(len(parts) - 1, 0, -1):
        name = ".".join(parts[:i])
        try:
            module = importlib.import_module(name)
            break
        except ModuleNotFoundError as exc:
            if exc.name and (name == exc.name or name.startswith(exc.name + ".")):
                missing = exc.name                   # this prefix is not a module: shorter
                continue
            raise ConfigError(f"{key}={target}: the module {name}{_origin(name)} was found "
                              f"but its own import fails: it imports {exc.name}, which is not "
                              f"installed") from None
        except Exception as exc:                     # the module's own code raised
            raise ConfigError(f"{key}={target}: the module {name}{_origin(name)} was found "
                              f"but its own import fails: {type(exc).__name__}: "
                              f"{first_line(exc)}{_where(exc)}") from None
    if module is None:
        raise ConfigError(f"{key}={target}: no module named {missing} on the Python path (a "
                          f"module of your own: put its folder on PYTHONPATH, docs/plants.md)")
    obj, path = module, ".".join(parts[:i])
    for j, part in enumerate(parts[i:], start=i):
        if not hasattr(obj, part):
            classes = sorted(n for n, c in vars(obj).items() if inspect.isclass(c)
                             and getattr(c, "__module__", None) == getattr(obj, "__name__", ""))
            kind = "module" if inspect.ismodule(obj) else "class"
            listed = f" (its classes: {', '.join(classes[:8])})" if classes else ""
            where = _origin(path) if kind == "module" else ""
            member = "class" if j == len(parts) - 1 else "module or class"
            raise ConfigError(f"{key}={target}: the {kind} {path}{where} has no {member} "
                              f"{part}{listed}")
        obj, path = getattr(obj, part), f"{path}.{part}"
    if not inspect.isclass(obj):
        raise ConfigError(f"{key}={target}: {path} is a {type(obj).__name__}, not a class "
                          f"(must be {what}'s class, module.Class)")
    return obj


def _origin(module: str) -> str:
    """`` (<its file>)`` of an importable module, else nothing."""
    try:
        spec = importlib.util.find_spec(module)
    except Exception:       # noqa: BLE001 - a parent package whose import fails, a non-module
        return ""
    return f" ({spec.origin})" if spec is not None and spec.origin not in (None, "built-in",
                                                                          "frozen") else ""


def _where(exc: BaseException) -> str:
    """`` (file:line)`` where an import's error was raised (a syntax error: its own line)."""
    if isinstance(exc, SyntaxError) and exc.filename:
        return f" ({exc.filename}:{exc.lineno})"
    frames = traceback.extract_tb(exc.__traceback__)
    return f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""
