"""Task ``som_figures``: the maps and projections of thesis chapter 4 (figures 4.1-4.5).

    python train.py experiment=som_figures
    python train.py experiment=som_figures som=online population=4
    python train.py experiment=som_figures som_figures.basis=data som_figures.background=spline

Each figure trains ``population`` maps (map ``i`` with seed ``seed + i``) and draws map 0. The
visited states come from ``som_figures.source`` through ``make_figures``' ``visited`` argument.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from omegaconf import DictConfig

from torch_ctrl.config import (is_integer, require, require_bool, require_choice,
                               require_number, require_positive_int)
from torch_ctrl.experiments import ct as pendulum
from torch_ctrl.io import write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.som import settings as som_settings
from torch_ctrl.som.monitor import approximator_value
from torch_ctrl.som.projection import state_action_vectors
from torch_ctrl.som.sources import VisitedStates, four_clusters, synthetic_swing_up
from torch_ctrl.som.views import BACKGROUNDS, BASES, project_map
from torch_ctrl.viz.som import projection_figure

FIGURES = ("clusters", "state_value", "state", "state_action")
SOURCES = ("pendulum", "synthetic")
# the top-level config nodes this task reads (besides experiments.COMMON); see experiments/__init__
# (the pendulum groups with som_figures.source=pendulum only)
USES = ("som", "som_figures", "logger", "env", "approximator", "model", "policy", "learner",
        "init")


def pendulum_swing_up(cfg: DictConfig, samples: int, trials: int) -> VisitedStates:
    """The thesis pendulum learner of ``cfg``'s pendulum groups (chapter 5: NRBF 15x15, known
    model, thesis parameters) trained for ``trials`` trials as learner 0 of seed ``cfg.seed``;
    returns ``samples`` of the states it visited in its last trial, with its actions, its learned
    values and its value function."""
    run_cfg = cfg.copy()
    run_cfg.population, run_cfg.trials = 1, trials
    trainer, _ = pendulum.build_run(run_cfg, record_trajectory=True)
    trainer.run()
    steps = round(float(trainer.history["duration"][0, -1]) / cfg.env.dt)   # the last trial's
    last = trainer.trajectory[-steps:]
    idx = torch.linspace(0, len(last) - 1, min(samples, len(last))).round().long().tolist()
    states = torch.stack([last[i][0][0] for i in idx]).double()
    states[:, 0] = torch.remainder(states[:, 0] + math.pi, 2 * math.pi) - math.pi
    actions = torch.stack([last[i][1][0] for i in idx]).double()
    value_fn = approximator_value(trainer.learner.value, 0)
    return VisitedStates(states, actions, value_fn(states).double(), value_fn)


def validate(cfg: DictConfig) -> None:
    """Checks of ``som``, ``som_figures`` and ``logger``, and of the pendulum groups with
    ``som_figures.source=pendulum`` (they are refused, unread, with ``synthetic``)."""
    som_settings.validate(cfg, "som")
    require_choice(cfg, "som_figures.source", SOURCES)
    require_choice(cfg, "som_figures.basis", BASES)
    require_choice(cfg, "som_figures.background", BACKGROUNDS)
    require_number(cfg, "som_figures.spline_smoothing", gt=0)
    for key in ("samples", "cluster_samples", "resolution", "pendulum_trials"):
        require_positive_int(cfg, f"som_figures.{key}")
    for name in FIGURES:
        som_settings.require_lattice(cfg, f"som_figures.{name}")
    for key in ("tensorboard", "figures"):
        require_bool(cfg, f"logger.{key}")
    for key in ("checkpoint_every", "progress_every"):
        require(cfg, f"logger.{key}", lambda v: is_integer(v) and v == 0,
                "0 (a figure run writes no checkpoints and no progress lines)")
    if cfg.som_figures.source == "pendulum":
        pendulum.validate(cfg)


def make_figures(clusters: torch.Tensor, visited: VisitedStates, cfg: DictConfig,
                 logger: RunLogger | None) -> dict:
    """Train the maps of figures 4.1-4.5 on ``clusters (N, 10)`` and ``visited``; draw them into
    ``logger`` (when given); return per-figure quantization/topographic errors, variance kept and,
    for the figures with a value function behind (4.3-4.5), the background's shift from the
    samples' values (``som_figures.basis``, ``.background``: section 4.4's PCA of the data and
    spline correction)."""
    settings = som_settings.validate(cfg, "som")
    fc = cfg.som_figures
    states, dim = visited.states, visited.states.shape[1]
    choice = {"basis": fc.basis, "background": fc.background,
              "smoothing": float(fc.spline_smoothing), "resolution": fc.resolution}
    shown = ", ".join(part for part, on in (("PCA of the data", fc.basis == "data"),
                                            ("spline background", fc.background == "spline"))
                      if on)
    state_value = state_action_vectors(states, values=visited.values)
    # name: (vectors, view options, title)
    plans = {
        "clusters": (clusters, {}, "Fig. 4.1: data and reference vectors in R^10"),
        "state_value": (state_value, {"value_column": dim, "quantised": True},
                        "Fig. 4.2: quantised state-value space in R^3"),
        "state": (states, {"value": visited.value, "state_dim": dim,
                           "point_values": visited.values},
                  "Fig. 4.4: state space in R^2, value function behind"),
        "state_action": (state_action_vectors(states, visited.actions),
                         {"value": visited.value, "state_dim": dim, "point_values": visited.values},
                         "Fig. 4.5: state-action space in R^3"),
    }
    summary = {}
    dtype = torch.float64 if cfg.dtype == "float64" else torch.float32
    for name, (vectors, options, title) in plans.items():
        vectors = vectors.to(device=cfg.device, dtype=dtype)
        som = som_settings.fit(vectors, fc[name].rows, fc[name].cols, settings, cfg.seed,
                               cfg.population)
        view = project_map(som, vectors, **choice, **options)
        summary[name] = {
            "quantization_error": som.quantization_error(vectors).tolist(),
            "topographic_error": (som.topographic_error(vectors).tolist()
                                  if som.lattice.size > 1 else None),
            "variance_kept": view.projection.variance_kept,
            "background_shift": view.background_shift,
        }
        title = f"{title} ({shown})" if shown else title
        full = None
        if name == "state_value":
            full = project_map(som, vectors, value=visited.value, state_dim=dim,
                               value_column=dim, point_values=visited.values, **choice)
            summary[name]["background_shift"] = full.background_shift
        if logger is not None:
            logger.figure(f"figures/som_{name}", projection_figure(view, title))
            if full is not None:
                figure_43 = "Fig. 4.3: state-value space in R^3, value function behind"
                logger.figure("figures/som_state_value_projected", projection_figure(
                    full, f"{figure_43} ({shown})" if shown else figure_43))
    return summary


def run(cfg: DictConfig, run_dir: Path) -> dict:
    fc = cfg.som_figures
    clusters, _ = four_clusters(fc.cluster_samples, seed=cfg.seed)
    if fc.source == "pendulum":
        print(f"training a thesis pendulum learner for {fc.pendulum_trials} trials "
              "(the source of figures 4.2-4.5)", flush=True)
        visited = pendulum_swing_up(cfg, fc.samples, fc.pendulum_trials)
    else:
        visited = synthetic_swing_up(fc.samples, seed=cfg.seed)
    logger = (RunLogger(run_dir, tensorboard=cfg.logger.tensorboard)
              if cfg.logger.figures else None)
    figures = make_figures(clusters, visited, cfg, logger)
    if logger is not None:
        logger.close()
    qe = figures["clusters"]["quantization_error"]
    summary = {"task": "som_figures", "source": fc.source, "figures": figures,
               "objective": sum(qe) / len(qe), "objective_direction": "minimize"}
    write_json(run_dir / "summary.json", summary)
    kept = ", ".join(f"{name} {100 * figures[name]['variance_kept']:.0f}%" for name in FIGURES)
    print(f"som_figures ({fc.source}): figure 4.1 quantization error {summary['objective']:.4f} "
          f"(mean of {len(qe)} maps) | variance kept: {kept}", flush=True)
    return summary
