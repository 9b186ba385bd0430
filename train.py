"""Hydra entry point: compose the config, validate it, run its task, print the summary.

    python train.py                                  # thesis pendulum swing-up (chapter 5)
    python train.py population=32 trials=20 seed=0  # 32 independent learners in one batch
    python train.py experiment=random_walk_td0       # any preset under conf/experiment/
    python train.py -m learner.eta_v=25,50,100       # a sweep
    python train.py --help                           # groups, options, the most used keys

``train(cfg, run_dir)`` is the plain, testable function behind the ``@hydra.main`` wrapper. Exit
codes: 0 done, 2 bad input (a ``ConfigError`` naming the key, including a checkpoint written for
another configuration), 3 a run stopped (divergence, damaged checkpoint).
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import TextIO

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.types import RunMode
from omegaconf import DictConfig

from torch_ctrl import experiments
from torch_ctrl.errors import CheckpointError, ConfigError, DivergenceError


def train(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate ``cfg``, run its task into ``run_dir``, return the summary dict."""
    return experiments.run(cfg, run_dir)


class JobOutput:
    """A sweep job's stdout: each line labelled ``[job N]`` (parallel joblib jobs share one
    terminal) and copied, unlabelled, into the job's own ``<run dir>/stdout.log``."""

    def __init__(self, stream: TextIO, label: str, log: TextIO) -> None:
        self.stream, self.label, self.log = stream, label, log
        self._line_start = True

    def write(self, text: str) -> int:
        self.log.write(text)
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
def job_output(run_dir: Path):
    """Inside a multirun, route stdout through ``JobOutput``; otherwise leave it alone."""
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN:
        yield
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / "stdout.log", "a") as log:
        with contextlib.redirect_stdout(JobOutput(sys.stdout, f"[job {hc.job.num}] ", log)):
            yield


CONF = str(Path(__file__).resolve().parent / "conf")   # absolute: also when imported (tests)


@hydra.main(version_base="1.3", config_path=CONF, config_name="config")
def main(cfg: DictConfig) -> float | None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    with job_output(run_dir):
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


if __name__ == "__main__":
    main()
