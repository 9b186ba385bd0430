"""The whole compiled step saved to disk and loaded in a later process without tracing.

``torch.compile`` traces the step (dynamo) in every process, a few seconds, before inductor's
FX-graph cache gives it its kernel; where the step is one graph (``CTTrainer._whole_step`` of
the pendulum's fixed starts) torch's precompile API keeps dynamo's output as well:
``torch.compile(fn, fullgraph=True).aot_compile(...)`` gives a function with its guards and
its transformed bytecode (the step's side effects on the trainer), which serializes (what
``save_compiled_function`` writes) and ``torch.compiler.load_compiled_function`` reads back
in about a second (docs/performance.md). The traced function is ``whole_step``, which takes the
trainer as an argument: the file holds no trainer, and any trainer of the same signature
(``compiled._signature``) whose guards pass runs it.

A file is one header line of JSON (format, the signature, the sources of every module dynamo
traced, the CPU's vector ISA inductor built for, the payload's SHA-256) and the payload. It is
used only where all of these still hold and its guards pass for the trainer at hand; anything
else (a missing, truncated, corrupt or stale file, a load that fails) is ``Unusable`` with the
reason, and the caller traces and saves a new one over it. A step that is not one graph (the
pendulum's random starts break it) is saved as a header saying so (valid for the sources of
``torch_ctrl`` it was found with), so that later runs do not try again. The payload is a
pickle, as inductor's own cache entries are: the directory is trusted as inductor's is.
"""

from __future__ import annotations

import contextlib
import copy
import copyreg
import hashlib
import importlib
import inspect
import io
import json
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from torch_ctrl.errors import first_line

if TYPE_CHECKING:
    from torch._dynamo.aot_compile import AOTCompiledFunction

    from torch_ctrl.trainers.ct_trainer import CTTrainer

FORMAT = "torch_ctrl precompiled step 2"
DIRECTORY = "torch_ctrl_precompiled"
SLOTS = 4   # steps kept per signature: configs that differ only in a guarded constant (a sweep)
# what the step never reads, left out of the trainer dynamo traces (its guards pickle what
# they reach: hooks hold loggers, files and threads; the plan holds the compiled functions)
UNREAD = ("callbacks", "learner_callbacks", "step_callbacks", "interval_callbacks", "compiled",
          "history", "trajectory", "diverged")


class Unusable(Exception):
    """A saved step that cannot be used here (the message says why)."""


class GuardsFail(Unusable):
    """A whole, current step whose guards fail for this trainer (kept: another config of the
    signature may be its own)."""


class NotOneGraph(Exception):
    """The step cannot be saved as one graph: a graph break, or guards torch cannot save (the
    message says which)."""


def whole_step(trainer: CTTrainer, x: torch.Tensor, active: torch.Tensor):
    """The traced function: ``trainer._whole_step`` with the trainer an argument."""
    return trainer._whole_step(x, active)


def path_for(root: Path, signature: str) -> Path:
    """The first file of the steps of ``signature`` under the cache directory ``root`` (named
    for the signature and this CPU's vector ISA: machines sharing a cache keep their own; the
    others: ``slots``)."""
    name = hashlib.sha256(f"{signature}\0{_cpu_isa()}".encode()).hexdigest()[:24]
    return root / DIRECTORY / f"{name}.step"


def slots(first: Path) -> list[Path]:
    """The ``SLOTS`` files of one signature, ``first`` (``path_for``) the first."""
    return [first] + [first.with_name(f"{first.name}.{k}") for k in range(1, SLOTS)]


def _cpu_isa() -> str:
    """The vector ISA of this process: inductor's decision where it has made one, else the one
    it would pick from the CPU's flags alone (no probe, and no decision left behind)."""
    from torch._inductor import config
    from torch._inductor.cpu_vec_isa import valid_vec_isa_list
    if config.cpp.vec_isa_ok is not None or valid_vec_isa_list.cache_info().currsize:
        return _vector_isa()
    with config.patch({"cpp.vec_isa_ok": True}):
        isa = _vector_isa()
    _forget_isa()
    return isa


def _vector_isa() -> str:
    """The CPU vector ISA inductor compiles for, with its flags (probed where not known)."""
    from torch._inductor.cpu_vec_isa import pick_vec_isa
    isa = pick_vec_isa()
    return f"{isa} {isa.build_arch_flags()}" if isa else "none"


@contextlib.contextmanager
def _known_isa(saved: str) -> Iterator[None]:
    """Inductor probes every vector ISA the CPU reports by compiling and loading a test
    library in a child process (1-3 s on a 2-core machine, at a process's first kernel). A
    saved step records the ISA its process picked by probing; where the CPU's flags give the
    same ISA unprobed (``cpp.vec_isa_ok``, the flags' own checks still probed), the probe is
    skipped. Inductor's ISA decisions are dropped afterwards either way: a later compile in
    the process probes."""
    from torch._inductor import config
    from torch._inductor.cpu_vec_isa import valid_vec_isa_list
    wrong = Unusable(f"saved for the vector ISA {(saved.split() or ['none'])[0]!r}, not this "
                     f"process's")
    if config.cpp.vec_isa_ok is not None or valid_vec_isa_list.cache_info().currsize:
        if _vector_isa() != saved:          # decided already (by a setting or a probe)
            raise wrong
        yield
        return
    if _cpu_isa() == saved:                 # the flags give the saved (probed) ISA
        with config.patch({"cpp.vec_isa_ok": True}):
            try:
                yield
            finally:
                _forget_isa()
        return
    if _vector_isa() != saved:              # probed: kernels of another ISA would run wrong
        raise wrong
    yield


def _forget_isa() -> None:
    """Inductor's cached ISA decisions dropped (a later compile in this process probes)."""
    from torch._inductor.cpu_vec_isa import valid_vec_isa_list
    valid_vec_isa_list.cache_clear()
    for isa in _isa_types():
        if hasattr(isa.__bool__, "cache_clear"):
            isa.__bool__.cache_clear()


def _isa_types() -> list[type]:
    from torch._inductor import cpu_vec_isa
    return [t for t in vars(cpu_vec_isa).values()
            if isinstance(t, type) and issubclass(t, cpu_vec_isa.VecISA)]


@contextlib.contextmanager
def _fresh_generators() -> Iterator[None]:
    """Dynamo pickles the objects its guards reach through with the guards; a
    ``torch.Generator`` pickles its state as a tensor no guard reads, which it saves as
    missing, and the generator then fails to load. The guards read no generator: they are
    saved as new ones."""
    table, old = copyreg.dispatch_table, copyreg.dispatch_table.get(torch.Generator)
    table[torch.Generator] = lambda g: (torch.Generator, (g.device,))
    try:
        yield
    finally:
        if old is None:
            del table[torch.Generator]
        else:
            table[torch.Generator] = old


def _traced_trainer(trainer: CTTrainer) -> CTTrainer:
    """A shallow copy of ``trainer`` without what the step never reads (``UNREAD``): dynamo
    traces it (tracing runs nothing), the saved function then runs the trainer itself."""
    proxy = copy.copy(trainer)
    for name in UNREAD:
        if hasattr(proxy, name):
            setattr(proxy, name, None)
    return proxy


def _sources(fn: AOTCompiledFunction) -> dict[str, str]:
    """SHA-256 of the source of every module dynamo traced code of, at the trace."""
    return {s.module: hashlib.sha256(s.content.encode()).hexdigest()
            for s in fn.source_info().inlined_sources}


def _stale_source(sources: dict[str, str]) -> str | None:
    """The first module whose source changed since the trace (``None``: none)."""
    for module, digest in sorted(sources.items()):
        try:
            text = inspect.getsource(importlib.import_module(module))
        except (ImportError, OSError, TypeError):
            return module
        if hashlib.sha256(text.encode()).hexdigest() != digest:
            return module
    return None


def _write(path: Path, header: dict, payload: bytes = b"") -> None:
    """The file written whole (a temporary file renamed over it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    head = {"format": FORMAT, **header, "payload_sha256": hashlib.sha256(payload).hexdigest()}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(json.dumps(head).encode() + b"\n" + payload)
        os.chmod(tmp, 0o644)                # as inductor's own cache files
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _read(path: Path, signature: str) -> tuple[dict, bytes]:
    """Header and payload of ``path``; ``FileNotFoundError`` where there is none,
    ``Unusable`` where it is not a whole file of this signature."""
    data = path.read_bytes()
    line, _, payload = data.partition(b"\n")
    try:
        header = json.loads(line)
    except ValueError:
        raise Unusable("its header is not JSON") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise Unusable("not a precompiled step of this format")
    if header.get("signature") != signature:
        raise Unusable("saved for another signature")
    if hashlib.sha256(payload).hexdigest() != header.get("payload_sha256"):
        raise Unusable("its payload is corrupt (checksum)")
    return header, payload


def load(path: Path, signature: str, args: tuple) -> AOTCompiledFunction:
    """The saved step of ``signature``, checked against ``args`` (``(trainer, x,
    active)``, those of its first call): its guards' check left to the caller (``check``).
    ``FileNotFoundError``: none saved; ``NotOneGraph``: the step was found not to be one
    graph; ``Unusable``: it cannot be used (why)."""
    header, payload = _read(path, signature)
    if "not_one_graph" in header:
        if header.get("package") != _package_digest():
            raise Unusable("found not to be one graph by other sources of torch_ctrl")
        raise NotOneGraph(header["not_one_graph"])
    module = _stale_source(header.get("sources", {}))
    if module is not None:
        raise Unusable(f"the source of {module} changed")
    if header.get("package") != _package_digest():     # what the step reaches untraced too
        raise Unusable("the sources of torch_ctrl changed")
    from torch._guards import TracingContext, tracing
    from torch._subclasses import FakeTensorMode
    with _known_isa(header.get("isa", "")):
        try:
            # guards of imported modules install themselves into a tracing context as they load
            with tracing(TracingContext(FakeTensorMode())):
                fn = torch.compiler.load_compiled_function(io.BytesIO(payload),
                                                           f_globals=globals())
        except Exception as exc:             # noqa: BLE001 (a file torch cannot read)
            raise Unusable(f"loading failed: {first_line(exc)}") from exc
    fn.disable_guard_check()                # checked by ``check`` (once per call)
    why = check(fn, args)
    if why is not None:
        raise GuardsFail(f"its guards fail for this trainer: {why}")
    return fn


def load_any(first: Path, signature: str, args: tuple
             ) -> tuple[AOTCompiledFunction | None, Path, list[str]]:
    """The first saved step of ``signature`` among its ``slots`` (the most recently used
    first) whose checks and guards pass for ``args``, the file it is in, and why the files
    before it were refused; where none passes, ``None``, the file to save a new step in (a free
    slot: a broken or stale file's, else a free one, else the least recently used) and why
    each was refused. ``NotOneGraph`` where none loads and a file says the step is not one
    graph (or not savable)."""
    files = slots(first)
    saved_files = [p for p in files if p.exists()]
    reasons, broken, marked = [], [], None
    for path in sorted(saved_files, key=_mtime, reverse=True):
        try:
            fn = load(path, signature, args)
        except FileNotFoundError:
            continue
        except NotOneGraph as exc:          # raised where no other file loads
            marked = exc
            continue
        except Unusable as exc:
            reasons.append(str(exc))
            if not isinstance(exc, GuardsFail):
                broken.append(path)
            continue
        with contextlib.suppress(OSError):
            os.utime(path)                  # the most recently used
        return fn, path, reasons
    if marked is not None:
        raise marked
    free = [p for p in files if p not in saved_files]
    return None, (broken or free or [min(saved_files, key=_mtime)])[0], reasons


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


def check(fn: AOTCompiledFunction, args: tuple) -> str | None:
    """Why the guards of ``fn`` fail for ``args``, in words (``None``: they pass)."""
    if fn.guard_check(*args):
        return None
    try:   # dynamo's own account of the failed guard (internal: best effort)
        manager = fn._artifacts.guard_manager
        parts = manager.check_verbose(fn.prepare_f_locals(*args)).verbose_code_parts
        return guard_in_words(parts[0] if parts else "")
    except Exception:                       # noqa: BLE001
        return guard_in_words("")


_GUARDED = re.compile(r"L\['(\w+)'\]((?:\.\w+|\[\d+\])*)")


def guard_in_words(code: str) -> str:
    """A failed guard told as what it checks: ``saved for another learner.discount`` (the
    attribute of the trainer, or the argument, its expression reads first), else ``saved for
    other settings``; never the expression itself."""
    found = _GUARDED.search(code)
    if found is None:
        return "saved for other settings"
    name = found.group(1) + found.group(2)
    name = name.removeprefix("trainer.")
    return f"saved for another {name}"


def save(path: Path, signature: str, args: tuple, options: dict[str, Any]
         ) -> AOTCompiledFunction:
    """Trace and compile ``whole_step`` for ``args`` as one graph and save it (or, where it
    is not one graph, a header saying so, and ``NotOneGraph``). Returns the compiled function
    (its guards' check left to the caller, ``check``)."""
    trainer, *rest = args
    unsaved: list[str] = []
    compiled = torch.compile(whole_step, fullgraph=True, dynamic=False,
                             options={**options, "guard_filter_fn": _saved_guards(unsaved)})
    try:
        with _fresh_generators():
            fn = compiled.aot_compile(((_traced_trainer(trainer), *rest), {}))
        if unsaved:
            raise NotOneGraph(f"not savable: identity guards torch cannot save: "
                              f"{', '.join(unsaved)}")
        try:
            payload = type(fn).serialize(fn).serialized_data
        except Exception as exc:            # noqa: BLE001 (a guard torch cannot serialize)
            raise NotOneGraph(f"not savable: {first_line(exc)}") from exc
    except (torch._dynamo.exc.Unsupported, NotOneGraph) as exc:   # a graph break, or unsavable
        why = str(exc) if isinstance(exc, NotOneGraph) else f"not one graph: {first_line(exc)}"
        with contextlib.suppress(OSError):
            _write(path, {"signature": signature, "not_one_graph": why,
                          "package": _package_digest()})
        raise NotOneGraph(why) from exc
    with contextlib.suppress(OSError):       # a cache not written costs the next run a trace
        _write(path, {"signature": signature, "isa": _vector_isa(), "sources": _sources(fn),
                      "package": _package_digest()}, payload)
    fn.disable_guard_check()
    return fn


def _saved_guards(unsaved: list[str]):
    """torch's filter of the guards it saves (no global guard, none of a type it cannot
    serialize), noting in ``unsaved`` the identity guards it drops on what the trainer holds
    (a function kept as an attribute): a saved step without them would run its old graph for
    another value, so such a step is not saved."""
    def keep(entries) -> list[bool]:
        from torch._dynamo.guards import CheckFunctionManager
        out = []
        for g in entries:
            ok = not (g.is_global or g.guard_type
                      in CheckFunctionManager.UNSUPPORTED_SERIALIZATION_GUARD_TYPES)
            if not ok and not g.is_global and g.name.startswith("trainer."):
                unsaved.append(f"{g.guard_type} {g.name}")
            out.append(ok)
        return out
    return keep


def _package_digest() -> str:
    """SHA-256 of the sources of the ``torch_ctrl`` package (where a graph break is, is
    known only for these: dynamo names no sources of a trace it gave up)."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for file in sorted(root.rglob("*.py")):
        digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()
