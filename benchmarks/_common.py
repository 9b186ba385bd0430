"""Shared helpers of the benchmarks: compose a config, train a pendulum population, summarise;
the docking benchmarks' common options."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torch_ctrl.experiments.ct import (build_run, first_success,  # noqa: E402
                                             median_first_success)

# the docking's uniform 1 s rates (docs/docking.md): the controller, sensor and learner steps all
# 1 s, the exact integrator and unit-variance exploration that such a step needs
DOCKING_ONE_S = ("env.controller_dt=1", "learner.integrator=exact",
                 "policy.exploration.discretisation=unit")


def compose_cfg(overrides: list[str]):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=overrides)


def population_overrides(population: int, trials: int, seed: int) -> list[str]:
    """The overrides of a benchmark's population run: its size, trials and seed, no test trial;
    printed as the table's heading."""
    print(f"population {population}, {trials} trials, seed {seed}")
    return [f"population={population}", f"trials={trials}", f"seed={seed}",
            "learner.test_trial=false"]


def train_population(overrides: list[str]) -> dict:
    """Train with ``python train.py <overrides>``'s config (no logging); return its metrics."""
    cfg = compose_cfg(overrides)
    trainer, _ = build_run(cfg)
    start = time.perf_counter()
    error = None
    try:
        trainer.run()
    except Exception as exc:  # a diverged configuration is a result, not a crash of the table
        error = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - start
    h = trainer.history
    first = first_success(h["success"])
    t_up = h["t_up"]
    done = int(trainer.completed.min())
    last = t_up[:, max(0, done - 10):done]
    return {"success_rate": sum(f is not None for f in first) / cfg.population,
            "first_success": first, "first_success_median": median_first_success(first),
            "success_per_trial": (h["success"] == 1).double().mean(0).tolist(),
            "ever_per_trial": (h["success"] == 1).cummax(1).values.double().mean(0).tolist(),
            "t_up_last10": float(last.nanmean()) if done else math.nan,
            "wall_s": wall, "steps_per_s": trainer.learner_steps / max(wall, 1e-9),
            "error": error}


def per_trial_figure(results: dict[str, dict], key: str, ylabel: str, title: str,
                     path: str) -> None:
    """One line per configuration of ``results[name][key]`` against the trial, saved to
    ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in results.items():
        ax.plot(range(1, len(r[key]) + 1), r[key], label=name)
    ax.set(xlabel="trial", ylabel=ylabel, title=title)
    ax.legend()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    print(f"figure: {path}")


def fmt(v: float | None, digits: int = 2) -> str:
    if v is None:
        return "never"
    if isinstance(v, float) and math.isnan(v):
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def setup(threads: int = 1) -> None:
    torch.set_num_threads(threads)


def add_docking_run_args(parser) -> None:
    """The options every docking benchmark shares: seeds, run length, rates."""
    parser.add_argument("--population", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10000.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--controller-dt", type=float, default=1.0)
