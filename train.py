"""Hydra entry point: compose the config, validate it, run its task, print the summary.

    python train.py                                  # thesis pendulum swing-up (chapter 5)
    python train.py population=32 trials=20 seed=0  # 32 independent learners in one batch
    python train.py experiment=random_walk_td0       # any preset under conf/experiment/
    python train.py -m learner.eta_v=25,50,100       # a sweep
    python train.py --help                           # groups, options, the most used keys

``train(cfg, run_dir)`` is the plain, testable function behind the ``@hydra.main`` wrapper. Exit
codes: 0 done, 2 bad input (a ``ConfigError`` naming the key, including a checkpoint written for
another configuration; Hydra's own errors such as an unknown key, in one line), 3 a run stopped
(divergence, damaged checkpoint), 130 / 143 interrupted by SIGINT / SIGTERM (the run saved its
checkpoint, summary and figures first; ``torch_ctrl.interrupt``; a sweep's parent waits for
its jobs to save, then exits so). The console output is kept in the run directory's
``train.log``. A run that resumes a checkpoint (``resume=<run>/checkpoint.pt``) writes into the
checkpoint's own directory, unless the command sets ``hydra.run.dir`` (``resume_in_place``).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from torch_ctrl import experiments, interrupt
from torch_ctrl.config import leaves, nearest_keys
from torch_ctrl.errors import CheckpointError, ConfigError, DivergenceError
from torch_ctrl.io import resume_command


def train(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate ``cfg``, run its task into ``run_dir``, return the summary dict."""
    return experiments.run(cfg, run_dir)


class ConsoleLog:
    """A stream that also copies its text into the run's ``train.log``; inside a multirun each
    line on the terminal is labelled ``[job N]`` (parallel joblib jobs share one terminal), the
    copy unlabelled."""

    def __init__(self, stream: TextIO, label: str, log: TextIO) -> None:
        self.stream, self.label, self.log = stream, label, log
        self._line_start = True

    def write(self, text: str) -> int:
        self.log.write(text)
        self.log.flush()                       # a progress line is in the file as it is shown
        for piece in text.splitlines(keepends=True):
            self.stream.write((self.label if self._line_start else "") + piece)
            self._line_start = piece.endswith("\n")
        return len(text)

    def flush(self) -> None:
        self.log.flush()
        self.stream.flush()

    def __getattr__(self, name: str):          # isatty, fileno, encoding ... of the terminal
        return getattr(self.stream, name)


@contextlib.contextmanager
def console_log(run_dir: Path) -> Iterator[None]:
    """stdout and stderr copied into ``<run dir>/train.log`` (progress lines, the result line,
    warnings, errors), for single runs and sweep jobs alike."""
    hc = HydraConfig.get()
    label = f"[job {hc.job.num}] " if hc.mode == RunMode.MULTIRUN else ""
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / "train.log", "a") as log, \
            contextlib.redirect_stdout(ConsoleLog(sys.stdout, label, log)), \
            contextlib.redirect_stderr(ConsoleLog(sys.stderr, label, log)):
        yield


class HeldStderr:
    """stderr held back until the task starts (``release``), so that an error of Hydra's own
    (an unknown key, bad override syntax) can be told in one line (``one_line``)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream, self.held, self.released = stream, io.StringIO(), False

    def write(self, text: str) -> int:
        return (self.stream if self.released else self.held).write(text)

    def flush(self) -> None:
        self.stream.flush()

    def release(self) -> None:
        """Write what was held, and pass everything through from now on."""
        if not self.released:
            self.released = True
            self.stream.write(self.held.getvalue())

    def one_line(self) -> str | None:
        """Hydra's message, held, in one line (its hint kept; the lines about its own stack
        trace and the offending object's type dropped), or ``None`` where a traceback was held
        (an error of the program, not of the command line)."""
        text = self.held.getvalue()
        if "Traceback" in text:
            return None
        lines = [line.strip() for line in text.splitlines() if line.strip()
                 and not line.strip().startswith(HYDRA_NOISE)]
        return " ".join(lines) or None

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


HYDRA_NOISE = ("Set the environment variable HYDRA_FULL_ERROR", "full_key:", "object_type=",
               "reference_type=", "Config search path:", "provider=")


@contextlib.contextmanager
def hydra_errors_exit_2() -> Iterator[None]:
    """Hydra's own errors (exit 1 before the task starts, no traceback) become one line on
    stderr and exit 2, like every other bad input (``HYDRA_FULL_ERROR=1`` keeps Hydra's own
    report)."""
    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        yield
        return
    real = sys.stderr
    held = sys.stderr = HeldStderr(real)
    try:
        yield
    except SystemExit as exc:
        line = held.one_line() if exc.code == 1 and not held.released else None
        if line is None:
            raise
        sys.stderr = real
        print(f"config error: {misspelt_key(line, sys.argv[1:]) or line}", file=real)
        raise SystemExit(2) from None
    finally:
        if sys.stderr is held:
            held.release()
            sys.stderr = real


NOT_IN_STRUCT = re.compile(r"Could not override '([^']+)'\..* is not in struct")


def misspelt_key(line: str, argv: list[str]) -> str | None:
    """Hydra's refusal of a key the config lacks (``learner.eta_vv=5``), told with the nearest
    keys of the config this command composes (``did you mean learner.eta_v?``) and the keys of
    its node; ``None`` for any other message (or a key of Hydra's own)."""
    found = NOT_IN_STRUCT.search(line)
    if found is None or found.group(1).split(".")[0] == "hydra":
        return None
    key = found.group(1)
    given = next((a for a in argv if a.split("=", 1)[0] == key), key)
    cfg = compose_without(argv, given)
    if cfg is None:
        return None
    keys = [*leaves(cfg)]
    nodes = {".".join(k.split(".")[:i]) for k in keys for i in range(1, k.count(".") + 1)}
    near = nearest_keys(key, [*keys, *nodes])
    parent = key.rsplit(".", 1)[0] if "." in key else ""
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if not isinstance(node, DictConfig):
        parent, node = "", cfg
    listed = f"{parent + ' ' if parent else 'top-level '}keys: {', '.join(sorted(node))}"
    if near:
        return f"{given}: no such key; did you mean {' or '.join(near)}? ({listed})"
    return f"{given}: no such key ({listed}; a key the config lacks is added with +{given})"


def compose_without(argv: list[str], dropped: str) -> DictConfig | None:
    """The config ``argv``'s overrides compose to, ``dropped`` and Hydra's own left out (a
    sweep's values or anything else compose refuses: the groups chosen only; ``None`` where
    even that fails)."""
    from hydra import compose, initialize_config_dir

    overrides = [a for a in argv if "=" in a and not a.startswith("-") and a != dropped
                 and not a.lstrip("+~").startswith("hydra")]
    for chosen in (overrides, [a for a in overrides if "." not in a.split("=", 1)[0]
                               and "," not in a]):
        try:
            with initialize_config_dir(config_dir=CONF, version_base="1.3"):
                return compose("config", overrides=chosen)
        except Exception:             # noqa: BLE001 - another error of the command: fall back
            continue
    return None


def release_stderr() -> None:
    """The task has started: stderr passes through (``HeldStderr``). Found on ``sys.stderr``,
    not kept in a global: a sweep launcher that pickles ``main`` by value (submitit, cloudpickle)
    would otherwise pickle the held terminal stream with it."""
    if isinstance(sys.stderr, HeldStderr):
        sys.stderr.release()


SLURM_LAUNCHERS = ("hydra/launcher=slurm", "hydra/launcher=submitit_slurm")


def require_scheduler(argv: list[str]) -> None:
    """A SLURM launcher on a machine without SLURM (no ``srun`` on the PATH, which submitit
    needs) is one line and exit 2, before anything is composed."""
    if any(a in SLURM_LAUNCHERS for a in argv) and shutil.which("srun") is None:
        print("config error: hydra/launcher=slurm: no SLURM scheduler on this machine (srun is "
              "not on the PATH); submit from the cluster, or drop hydra/launcher=slurm to run "
              "the sweep here", file=sys.stderr)
        sys.exit(2)


def require_search_path(argv: list[str]) -> None:
    """Each entry of a ``hydra.searchpath=[...]`` override names a folder that is there (a
    ``file://`` path, relative ones from the current directory) or a package on the Python path
    (``pkg://``): else one line naming it and the current directory, and exit 2, before
    anything is composed (Hydra would warn in two lines and compose without it)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    for arg in argv:
        if arg.split("=", 1)[0].lstrip("+~") != "hydra.searchpath":
            continue
        try:
            entries = OverridesParser.create().parse_override(arg).value()
        except HydraException:
            return                                 # Hydra tells its own syntax error
        for entry in entries if isinstance(entries, list) else [entries]:
            why = missing_search_path(str(entry))
            if why is not None:
                print(f"config error: hydra.searchpath: {entry}: {why}", file=sys.stderr)
                sys.exit(2)


def missing_search_path(entry: str) -> str | None:
    """Why a search path entry is not there (``None``: it is): a ``file://`` folder that is not
    a folder, from the current directory where relative, or a ``pkg://`` package not found."""
    scheme, sep, path = entry.partition("://")
    if not sep:
        scheme, path = "file", entry
    here = os.getcwd()
    if scheme == "file":
        if Path(path).is_dir():
            return None
        if Path(path).is_absolute():
            return f"no folder {path}"
        return (f"no folder {path} in the current directory {here} (a relative path is taken "
                f"from there: give it absolute, file://$PWD/{path} from where it is relative)")
    if scheme == "pkg":
        import importlib.util
        try:
            found = importlib.util.find_spec(path.replace("/", ".")) is not None
        except (ImportError, ValueError):
            found = False
        return None if found else (f"no package {path.replace('/', '.')} on the Python path "
                                   f"(PYTHONPATH; the current directory {here})")
    return None                                    # another scheme: Hydra's to check


CONF = str(Path(__file__).resolve().parent / "conf")   # absolute: also when imported (tests)


@hydra.main(version_base="1.3", config_path=CONF, config_name="config")
def main(cfg: DictConfig) -> float | None:
    release_stderr()
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with console_log(run_dir), interrupt.checkpoint_at(run_dir / "checkpoint.pt"):
        try:
            summary = train(cfg, run_dir)
        except ConfigError as exc:
            print(f"config error: {exc}", file=sys.stderr)
            sys.exit(2)
        except (DivergenceError, CheckpointError) as exc:
            print(f"run stopped: {exc}", file=sys.stderr)
            sys.exit(3)
        direction = summary.get("objective_direction")
        objective = summary.get("objective")
        if summary.get("status") == "interrupted":
            say_interrupted(summary, run_dir)
            if not in_worker_process():
                sys.exit(interrupt.exit_code(summary["interrupted_by"]))
            # a sweep's worker: its result goes back to the parent, which exits 128 + signal
            return None if objective is None else float(objective)
        if summary.get("status", "ok") != "ok":
            # a diverged learner or plant: the summary holds what was computed; exit 3 (a sweep
            # gets the worst objective instead, so that it goes on)
            print(f"run diverged: see {run_dir / 'summary.json'} (status "
                  f"{summary['status']}, diverged {summary.get('diverged')})", file=sys.stderr)
            if HydraConfig.get().mode != RunMode.MULTIRUN:
                sys.exit(3)
            return float("-inf") if direction == "maximize" else float("inf")
        print(f"summary: {run_dir / 'summary.json'} (objective {objective:.6g}"
              + (f", to {direction})" if direction else ")"))
    return float(objective)


def in_worker_process() -> bool:
    """Whether this job runs in a sweep's worker process (the joblib launcher's), not in the
    process ``python train.py`` started (``interrupt.handled`` is entered there only)."""
    return HydraConfig.get().mode == RunMode.MULTIRUN and not interrupt.in_handled_process()


def sweeps_in_processes_here(argv: list[str]) -> bool:
    """Whether the command is a sweep run on this machine (``-m``, no SLURM launcher): its jobs
    get a terminal's or a process group's signal too, so its parent waits for them to save."""
    return any(a in ("-m", "--multirun") for a in argv) and not any(
        a in SLURM_LAUNCHERS for a in argv)


def say_interrupted(summary: dict, run_dir: Path) -> None:
    """The one line of an interrupted run: where it stopped, what it kept, how to resume it."""
    checkpoint = run_dir / "checkpoint.pt"
    print(f"interrupted by {summary['interrupted_by']}: summary {run_dir / 'summary.json'} "
          f"(status interrupted), checkpoint {checkpoint}; resume with: "
          f"{resume_command(checkpoint, [])}", file=sys.stderr, flush=True)


def resume_in_place(argv: list[str]) -> list[str]:
    """The command line with ``hydra.run.dir`` set to the directory of the checkpoint it
    resumes (one run, one directory, one TensorBoard run: its ``progress.csv`` and
    ``train.log`` appended to, its ``tb/`` given the new events), unless it sets
    ``hydra.run.dir`` itself or is a sweep (``-m``). The resuming command's config goes to
    ``.hydra/resume-<time>/``, beside the run's own ``.hydra/`` config, which evaluate, the
    export and the printed resume command read: a resume that is refused changes nothing."""
    if any(a in ("-m", "--multirun") or a.split("=", 1)[0] == "hydra.run.dir" for a in argv):
        return argv
    resume = [a.split("=", 1)[1] for a in argv if a.split("=", 1)[0] == "resume"]
    if not resume or resume[-1].strip("'\"") in ("", "null"):
        return argv
    folder = str(Path(resume[-1].strip("'\"")).parent).replace("\\", "\\\\").replace("'", "\\'")
    extra = [f"hydra.run.dir='{folder}'"]
    if not any(a.split("=", 1)[0] == "hydra.output_subdir" for a in argv):
        extra.append(f"hydra.output_subdir=.hydra/resume-{time.strftime('%Y%m%d-%H%M%S')}")
    return [*argv, *extra]


if __name__ == "__main__":
    require_scheduler(sys.argv[1:])
    require_search_path(sys.argv[1:])
    sys.argv[1:] = resume_in_place(sys.argv[1:])
    with hydra_errors_exit_2(), interrupt.handled(wait=sweeps_in_processes_here(sys.argv[1:])):
        main()
