"""Atomic, verified files: ``summary.json``, checkpoints, a sweep's ``sweep_summary.csv``; and
a run's ``progress.csv``, appended a row at a time (``ProgressCSV``).

A file is written to a temporary file, synced, renamed into place, and its directory synced, so
a crash (or power loss) never leaves a half-written file under the real name nor loses the
rename. The file's mode is what ``open`` would give it, 0666 less the umask (0644 under 022),
so teammates and a shared TensorBoard can read it where the umask allows. A checkpoint's payload carries a SHA-256 digest of the tensors and the resolved config, so
a damaged file or one from another configuration is refused, not loaded; both are read with
``torch.load(weights_only=True)``: a checkpoint holds only tensors and plain data, and loading one
never runs code.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import secrets
import shlex
from pathlib import Path
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch
import yaml

from torch_ctrl.errors import CheckpointError, CheckpointMismatchError, first_line


def _fsync_dir(path: Path) -> None:
    """Sync a directory so that a rename inside it survives a crash (POSIX; a no-op where
    directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _create_temporary(path: Path) -> tuple[int, str]:
    """A new, empty file beside ``path`` (``.<name>.<random>.tmp``), open for writing: its
    mode is 0666 less the umask, as ``open`` would make it (``tempfile.mkstemp`` makes 0600,
    which teammates and a shared TensorBoard cannot read)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (docstring of the module); the file's mode follows
    the umask (0644 under 022)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    _atomic_write_bytes(Path(path), (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode())


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Write ``rows`` under ``header`` as CSV (``None`` an empty cell), atomically."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in row] for row in rows])
    _atomic_write_bytes(Path(path), buf.getvalue().encode())


# ------------------------------------------------------------------ progress.csv
def _cell(value: Any) -> Any:
    """A CSV cell: empty for ``None`` and NaN, a plain number for a 0-d tensor or numpy scalar."""
    if value is None:
        return ""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return ""
    return value


class ProgressCSV:
    """Appends rows (dicts) to the CSV file ``path``: a run's progress, one row per event (a
    trial end, an evaluation), beside TensorBoard.

        progress = ProgressCSV(run_dir / "progress.csv")
        progress.write({"env_steps": 1000, "trial": 5, "wall_s": 2.5, "success_rate": 0.5})

    The header is ``fields`` where given, else the keys of the first row written; a later row
    may leave columns out (empty cells) but may not bring new ones. Each row is appended and
    the file closed at once, so a row is on disk as soon as ``write`` returns. A file that
    exists already (a resumed run's) is appended to, under its own header; ``rewind`` first
    drops the rows a resumed run writes again (those after its checkpoint). ``None`` and NaN
    are empty cells. The file's mode follows the umask, as ``open``'s.

    Args:
        path: the file (created with its parent directory at the first row).
        fields: the columns, in order; ``None``: the first row's keys (or, where ``path``
            exists, its header).
    """

    def __init__(self, path: str | Path, fields: Sequence[str] | None = None) -> None:
        self.path = Path(path)
        self.fields = list(dict.fromkeys(fields)) if fields is not None else None
        existing = self._header()
        if existing is not None:
            if self.fields is not None and existing != self.fields:
                raise ValueError(f"{self.path} has the columns {existing}, not {self.fields}: "
                                 f"write into a new file")
            self.fields = existing

    def _header(self) -> list[str] | None:
        """The header of the existing file, or ``None`` where there is none."""
        if not self.path.is_file():
            return None
        with open(self.path, newline="") as fh:
            return next(csv.reader(fh), None)

    def write(self, row: Mapping[str, Any]) -> None:
        """Append ``row`` (``{column: value}``); the first row of a new file writes the header."""
        new = self._header() is None
        if self.fields is None:
            self.fields = list(row)
        unknown = [k for k in row if k not in self.fields]
        if unknown:
            raise ValueError(f"{self.path}: columns {unknown} are not in its header "
                             f"{self.fields}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", newline="") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            if new:
                writer.writerow(self.fields)
            writer.writerow([_cell(row.get(k)) for k in self.fields])

    def rows(self) -> list[dict[str, str]]:
        """The rows written so far, as strings (``csv.DictReader``'s)."""
        if self._header() is None:
            return []
        with open(self.path, newline="") as fh:
            return list(csv.DictReader(fh))

    def rewind(self, last: Mapping[str, float]) -> int:
        """Drop the rows that come after ``last`` (``{column: value}``, compared in its order,
        as a tuple: ``{"env_steps": 4000, "trial": 20}``), atomically: a resumed run's rows past
        its checkpoint, which it writes again. An empty cell counts as below every value.
        Returns how many rows were dropped."""
        rows = self.rows()
        if not rows:
            return 0
        missing = [c for c in last if c not in self.fields]
        if missing:
            raise ValueError(f"{self.path} has no columns {missing} (columns {self.fields})")
        point = tuple(float(v) for v in last.values())
        kept = [r for r in rows if tuple(float(r[c]) if r[c] != "" else -math.inf
                                         for c in last) <= point]
        if len(kept) < len(rows):
            write_csv(self.path, self.fields, [[r[k] for k in self.fields] for r in kept])
        return len(rows) - len(kept)


def config_digest(config: dict) -> str:
    """Stable digest of the parts of a config that decide a checkpoint's shapes and meaning."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def save_checkpoint(path: Path, state: dict[str, Any], config: dict) -> None:
    """Save ``state`` (tensors, RNG states, counters) with ``config`` atomically.

    The file holds ``{"payload": bytes, "sha256": hex, "config_digest": hex}``; ``payload`` is the
    ``torch.save`` of ``{"state": state, "config": config}``.
    """
    buf = io.BytesIO()
    torch.save({"state": state, "config": config}, buf)
    payload = buf.getvalue()
    outer = io.BytesIO()
    torch.save({"payload": payload, "sha256": hashlib.sha256(payload).hexdigest(),
                "config_digest": config_digest(config)}, outer)
    _atomic_write_bytes(Path(path), outer.getvalue())


_ABSENT = object()


def config_differences(saved: dict, config: dict) -> list[tuple[str, Any, Any]]:
    """``(key, checkpoint's value, this run's value)`` of every key that differs (a missing key's
    value is ``_ABSENT``), sorted by key."""
    keys = sorted(set(saved) | set(config))
    return [(k, saved.get(k, _ABSENT), config.get(k, _ABSENT)) for k in keys
            if saved.get(k, _ABSENT) != config.get(k, _ABSENT)]


def _override(value: Any) -> str:
    """A flattened config value written as a Hydra command-line value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return "null" if value == "null" else str(value).replace(" ", "")


def _show(value: Any) -> str:
    return "(absent)" if value is _ABSENT else repr(value)


def _override_key(override: str) -> str:
    """The key an override sets: ``trials`` of ``trials=4``, ``learner.eta_v`` of
    ``+learner.eta_v=5``."""
    return override.lstrip("+~").split("=", 1)[0]


def _matches(key: str, prefixes: Sequence[str]) -> bool:
    """``key`` is one of ``prefixes`` (``trials``), or a group or key under one (``logger``,
    ``logger.tensorboard`` under ``logger.``)."""
    return any(key == p.rstrip(".") or (p.endswith(".") and key.startswith(p)) for p in prefixes)


def _this_command() -> list[str] | None:
    """The overrides of the command now running (Hydra's), or ``None`` outside a Hydra run."""
    from hydra.core.hydra_config import HydraConfig
    if not HydraConfig.initialized():
        return None
    return list(HydraConfig.get().overrides.task)


def command_override(key: str) -> str | None:
    """The override of the command now running that sets ``key`` (the last one, as Hydra
    takes it: ``trials=40``), or ``None``: not set on the command line (a preset's value, or
    outside a Hydra run)."""
    found = [o for o in _this_command() or [] if _override_key(o) == key]
    return found[-1] if found else None


def resume_command(path: Path, differences: list[tuple[str, Any, Any]],
                   resumable: Sequence[str] = ()) -> str:
    """The command that resumes the checkpoint at ``path``: the overrides of the run that wrote
    it (its ``.hydra/overrides.yaml``, when the checkpoint sits in a Hydra run directory) with
    this command's own overrides of the ``resumable`` keys (``trials=40``, ``logger.*``) in place
    of the writer's; else this command's overrides (or a placeholder for them) with the
    checkpoint's values of the differing keys."""
    mine = _this_command()
    writer = Path(path).parent / ".hydra" / "overrides.yaml"
    if writer.is_file():
        last = {_override_key(o): o for o in mine or []}        # Hydra: the last one wins
        kept = [o for k, o in last.items() if _matches(k, resumable) and k != "resume"]
        replaced = set(last) & {_override_key(o) for o in kept}
        overrides = [o for o in yaml.safe_load(writer.read_text()) or []
                     if _override_key(o) not in replaced and _override_key(o) != "resume"]
        return shlex.join(["python", "train.py", *overrides, *kept, f"resume={path}"])
    fixed = [f"~{k}" if saved is _ABSENT else
             f"{'+' if now is _ABSENT else ''}{k}={_override(saved)}"
             for k, saved, now in differences]
    if mine is None:
        return ("python train.py <your other overrides> "
                + shlex.join([*fixed, f"resume={path}"]))
    differing = [k for k, _, _ in differences]
    own = [o for o in mine if _override_key(o) != "resume"
           and not _matches(_override_key(o), [k + "." for k in differing] + differing)]
    return shlex.join(["python", "train.py", *own, *fixed, f"resume={path}"])


def load_checkpoint(path: Path, config: dict | None = None,
                    normalise: Callable[[dict], dict] | None = None,
                    resumable: Sequence[str] = ()) -> dict[str, Any]:
    """Load and verify a checkpoint; with ``config``, refuse one written for another config
    (with ``normalise``, the checkpoint's saved config passes through it before the comparison:
    a task's way of reading configs written by older versions; ``resumable``: the keys that may
    differ, kept from this command in the suggested resume command).

    Raises ``CheckpointError`` naming the problem (missing, damaged, digest mismatch), and
    ``CheckpointMismatchError`` for a config mismatch: it names each differing key with both
    values and gives the command that resumes the checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        outer = torch.load(path, map_location="cpu", weights_only=True)
        payload = outer["payload"]
        digest = outer["sha256"]
    except Exception as exc:
        raise CheckpointError(f"checkpoint {path} is damaged or not a torch_ctrl checkpoint: "
                              f"{first_line(exc)}") from exc
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"checkpoint {path} is damaged: its SHA-256 digest does not match")
    inner = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
    saved = inner["config"] if normalise is None else normalise(inner["config"])
    if config is not None and (config_digest(config) != outer["config_digest"]
                               if normalise is None else saved != config):
        diff = config_differences(saved, config)
        lines = [f"  {k}: checkpoint {_show(saved)}, this run {_show(now)}"
                 for k, saved, now in diff]
        raise CheckpointMismatchError(
            f"resume={path} was written for another configuration; {len(diff)} key(s) differ:\n"
            + "\n".join(lines) + f"\nresume it with:\n  {resume_command(path, diff, resumable)}")
    return inner
