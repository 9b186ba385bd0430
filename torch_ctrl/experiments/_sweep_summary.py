"""The table a sweep ends with: ``sweep_summary.csv`` in the sweep directory and the same table
printed, one row per job (its overrides, the ``objective`` of its ``summary.json``, its
``status``), whatever launched the jobs (basic, joblib, submitit, SLURM) or chose them (a grid,
optuna).

``SweepSummary`` is a Hydra callback (``hydra.experimental.callback.Callback``) registered in
``conf/hydra/torch_ctrl_callbacks/sweep_summary.yaml`` (a default of every run through
``conf/hydra/help/torch_ctrl.yaml``); its ``on_multirun_end`` runs in the
process ``python train.py -m`` started, after every job has returned, and reads what the jobs
left on disk (each job's ``.hydra/overrides.yaml``, ``.hydra/hydra.yaml`` and
``summary.json``): a joblib or SLURM job runs in another process, where the parent cannot see
its return value's summary.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from torch_ctrl.errors import first_line
from torch_ctrl.io import write_csv

CSV_NAME = "sweep_summary.csv"
NO_SUMMARY = "no summary"      # the status of a job that left no summary.json (it failed)
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@dataclass
class Job:
    """One job of a sweep, as its run directory tells it."""

    num: int | str                   # hydra.job.num (the directory's name where unreadable)
    overrides: list[str]             # the job's own overrides, as Hydra recorded them
    objective: float | None
    direction: str | None            # maximize | minimize, from the job's summary
    status: str                      # ok | diverged | interrupted | NO_SUMMARY
    dir: Path


def override_items(overrides: list[str]) -> dict[str, str]:
    """``{key: value}`` of overrides such as ``learner.eta_v=25`` or ``+env.mass=2`` (the last
    one of a key wins, as in Hydra)."""
    return {o.lstrip("+~").split("=", 1)[0]: o.split("=", 1)[1] if "=" in o else ""
            for o in overrides}


def read_job(job_dir: Path) -> Job:
    """The job whose run directory is ``job_dir`` (it holds ``.hydra/overrides.yaml``)."""
    overrides = yaml.load((job_dir / ".hydra" / "overrides.yaml").read_text(),
                          Loader=_Loader) or []
    try:
        num: int | str = yaml.load((job_dir / ".hydra" / "hydra.yaml").read_text(),
                                   Loader=_Loader)["hydra"]["job"]["num"]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        num = job_dir.name
    try:
        summary = json.loads((job_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return Job(num, overrides, None, None, NO_SUMMARY, job_dir)
    objective = summary.get("objective")
    return Job(num, overrides, float(objective) if objective is not None else None,
               summary.get("objective_direction"), str(summary.get("status", "ok")), job_dir)


def read_jobs(sweep_dir: Path) -> list[Job]:
    """Every job under ``sweep_dir`` (any ``hydra.sweep.subdir``), in job order."""
    dirs = {p.parent.parent for p in Path(sweep_dir).rglob("overrides.yaml")
            if p.parent.name == ".hydra"}
    def order(job: Job) -> tuple[bool, int, str]:
        numbered = isinstance(job.num, int)
        return not numbered, job.num if numbered else 0, str(job.dir)

    return sorted((read_job(d) for d in dirs), key=order)


def swept_keys(jobs: list[Job]) -> list[str]:
    """The override keys whose values differ between jobs (all of them for a single job), in
    the order they first appear."""
    items = [override_items(j.overrides) for j in jobs]
    keys = list(dict.fromkeys(k for item in items for k in item))
    if len(jobs) == 1:
        return keys
    return [k for k in keys if len({item.get(k) for item in items}) > 1]


def table(jobs: list[Job], sweep_dir: Path) -> tuple[list[str], list[list[Any]]]:
    """The header and rows of the sweep's table: ``job``, each swept key, ``objective``,
    ``status``, then every override of the job (``overrides``) and its directory (``dir``,
    relative to ``sweep_dir``)."""
    keys = swept_keys(jobs)
    header = ["job", *keys, "objective", "status", "overrides", "dir"]
    rows = []
    for j in jobs:
        item = override_items(j.overrides)
        rows.append([j.num, *(item.get(k) for k in keys), j.objective, j.status,
                     " ".join(j.overrides), str(j.dir.relative_to(sweep_dir))])
    return header, rows


def best(jobs: list[Job]) -> list[Job]:
    """The jobs that share the best objective in their summaries' direction (none where no job
    finished ``ok`` with an objective, or where the jobs disagree on the direction)."""
    done = [j for j in jobs if j.status == "ok" and j.objective is not None]
    directions = {j.direction for j in done}
    if not done or len(directions) != 1 or directions <= {None}:
        return []
    top = (max if directions == {"maximize"} else min)(j.objective for j in done)
    return [j for j in done if j.objective == top]


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def render(header: list[str], rows: list[list[Any]], top: list[Job], jobs: int) -> str:
    """The printed table (its columns up to ``status``, aligned), then the best job of
    ``jobs``, or the jobs tied best."""
    shown = header.index("status") + 1
    cells = [header[:shown], *[[_cell(v) for v in row[:shown]] for row in rows]]
    widths = [max(len(r[i]) for r in cells) for i in range(shown)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    if top:
        score = f"objective {_cell(top[0].objective)}, to {top[0].direction}"
        if len(top) == 1:
            lines.append(f"best: job {top[0].num} ({score}): {' '.join(top[0].overrides)}")
        elif len(top) == jobs:
            lines.append(f"best: every job ties ({score})")
        else:
            lines.append(f"best: jobs {', '.join(str(j.num) for j in top)} tie ({score})")
    return "\n".join(lines)


def summarise(sweep_dir: Path) -> tuple[Path, str] | None:
    """Write ``sweep_dir/sweep_summary.csv``; return its path and the printed table (``None``
    where the sweep directory holds no job)."""
    jobs = read_jobs(Path(sweep_dir))
    if not jobs:
        return None
    header, rows = table(jobs, Path(sweep_dir))
    path = Path(sweep_dir) / CSV_NAME
    write_csv(path, header, rows)
    return path, render(header, rows, best(jobs), len(jobs))


class SweepSummary(Callback):
    """Hydra callback: at the end of a multirun, ``sweep_summary.csv`` and the printed table."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        try:
            done = summarise(sweep_dir)
        except Exception as exc:      # noqa: BLE001 - the jobs' results stay; say so, go on
            print(f"sweep summary: not written ({type(exc).__name__}: {first_line(exc)})",
                  file=sys.stderr)
            return
        if done is not None:
            path, text = done
            print(f"sweep summary: {path}\n{text}", flush=True)
