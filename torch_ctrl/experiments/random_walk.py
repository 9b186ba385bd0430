"""Task ``random_walk``: thesis section 2.6, tabular TD(0), Q-learning and Watkins' Q(lambda) on the
random walk (and Sarsa(lambda), Peng's Q(lambda)), with the other methods of chapter 2: first-visit
Monte Carlo (2.2.2), Dyna-Q (2.4) and Q-KOHEN (2.5).

The learner of ``cfg.learner`` and every learner under ``cfg.compare`` (each a ``learner`` group
option, placed with ``- /learner@compare.NAME: OPTION``) run as populations of ``cfg.population``
learners on the same seeds for ``cfg.trials`` episodes. Prediction learners are scored against
``V^pi`` of the equiprobable policy, control learners against ``Q*``, both by dynamic programming.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from torch_ctrl.config import (flatten, in_range, is_integer, require, require_bool,
                               require_choice, require_int, require_number, require_positive,
                               require_positive_int, torch_dtype)
from torch_ctrl.errors import ConfigError
from torch_ctrl.io import write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.finite_mdp import FiniteMDP
from torch_ctrl.systems.random_walk import random_walk_mdp, state_names
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.episodes import EpisodeRecord, run_episodes, settled_after
from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.schedules import Schedule
from torch_ctrl.tabular.learners import (ALGORITHMS, PREDICTION, TRACED, TabularLearner,
                                         make_learner)
from torch_ctrl.tabular.policy import uniform_policy
from torch_ctrl.tabular.q_kohen import QKohen
from torch_ctrl.tabular.uniforms import PerLearnerUniforms
from torch_ctrl.viz.tabular import greedy_optimal_figure, rms_error_figure


# the top-level config nodes this task reads (besides experiments.COMMON); see experiments/__init__
USES = ("env", "learner", "compare", "logger", "rms_tolerance")
TASK_ALGORITHMS = (*ALGORITHMS, "q_kohen")


def learner_specs(cfg: DictConfig) -> dict[str, DictConfig]:
    """``{config path: learner config}`` for ``cfg.learner`` and each ``cfg.compare`` entry."""
    specs = {"learner": cfg.learner}
    compare = cfg.get("compare") or {}
    specs.update({f"compare.{key}": spec for key, spec in compare.items()})
    return specs


def validate(cfg: DictConfig) -> None:
    """Range checks on ``env``, ``learner``, ``compare.*`` and ``logger``, each error naming its
    key."""
    require_choice(cfg, "env.name", ("random_walk",))
    n = require_positive_int(cfg, "env.n_states")
    inner = state_names(n)[1:-1]
    require(cfg, "env.start", lambda v: v in inner, f"a non-terminal state, one of {list(inner)}")
    require_positive(cfg, "rms_tolerance")
    for key in ("env.left_reward", "env.right_reward"):
        require_number(cfg, key)
    names: dict[str, str] = {}
    for path in learner_specs(cfg):
        name = require(cfg, f"{path}.name", lambda v: isinstance(v, str) and v != "",
                       "a non-empty label")
        if name in names:
            raise ConfigError(f"{path}.name={name!r} is invalid: {names[name]} has the same name")
        names[name] = path
        algorithm = require_choice(cfg, f"{path}.algorithm", TASK_ALGORITHMS)
        if algorithm == "monte_carlo":
            require(cfg, f"{path}.alpha", lambda v: v == "1/n" or in_range(v, gt=0, le=1),
                    "a finite number in (0, 1], or 1/n (the sample average)")
        else:
            require_number(cfg, f"{path}.alpha", gt=0, le=1)
        require_number(cfg, f"{path}.gamma", ge=0, le=1)
        if algorithm in TRACED:
            require_number(cfg, f"{path}.lam", ge=0, le=1)
        if algorithm not in PREDICTION:
            require_number(cfg, f"{path}.epsilon", ge=0, le=1)
        if algorithm == "dyna_q":
            require_int(cfg, f"{path}.planning_steps", ge=0)
        if algorithm == "q_kohen":
            _validate_q_kohen(cfg, path)
    for key in ("tensorboard", "figures"):
        require_bool(cfg, f"logger.{key}")
    require_int(cfg, "logger.progress_every", ge=0)
    require(cfg, "logger.checkpoint_every", lambda v: is_integer(v) and v == 0,
            "0 (task random_walk writes no checkpoints)")


def _validate_q_kohen(cfg: DictConfig, path: str) -> None:
    """The map of ``q_kohen``: its lattice and the decreasing schedules of eq. 4.3-4.6."""
    for key in ("rows", "cols"):
        require_positive_int(cfg, f"{path}.{key}")
    for key, high in (("width", None), ("som_alpha", 1)):
        start = require_number(cfg, f"{path}.{key}_start", gt=0, le=high)
        require_number(cfg, f"{path}.{key}_end", gt=0, le=start)
    require_positive_int(cfg, f"{path}.som_steps")


def exact_table(mdp: FiniteMDP, spec: DictConfig) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The exact table a learner is scored against and, for control, its optimal-action mask:
    ``V^pi`` of the equiprobable policy (2.12) or ``Q*`` (2.23-2.24)."""
    if spec.algorithm in PREDICTION:
        return dp.policy_evaluation(mdp, uniform_policy(mdp), float(spec.gamma)), None
    q_star = dp.q_value_iteration(mdp, float(spec.gamma))
    return q_star, dp.optimal_actions(q_star)


def build_learner(mdp: FiniteMDP, spec: DictConfig, population: int,
                  seed: int) -> TabularLearner:
    """The population of learners described by one ``learner`` group config (learner ``i``
    seeded ``seed + i``)."""
    if spec.algorithm == "q_kohen":
        return QKohen(mdp, population, float(spec.alpha), float(spec.gamma), float(spec.epsilon),
                      Lattice(int(spec.rows), int(spec.cols), "rectangular"),
                      Schedule("exponential", float(spec.width_start), float(spec.width_end)),
                      Schedule("exponential", float(spec.som_alpha_start),
                               float(spec.som_alpha_end)),
                      int(spec.som_steps), seed)
    alpha = None if spec.alpha == "1/n" else float(spec.alpha)
    lam = float(spec.lam) if spec.algorithm in TRACED else None
    epsilon = None if spec.algorithm in PREDICTION else float(spec.epsilon)
    planning = int(spec.planning_steps) if spec.algorithm == "dyna_q" else None
    return make_learner(spec.algorithm, mdp, population, alpha, float(spec.gamma), lam,
                        epsilon=epsilon, pi=uniform_policy(mdp), planning_steps=planning,
                        seed=seed)


def _stats(values: torch.Tensor) -> dict:
    values = values.double()
    return {"mean": float(values.mean()), "std": float(values.std(unbiased=False)),
            "median": float(values.median()), "min": float(values.min()),
            "max": float(values.max())}


def _settle_stats(settled: torch.Tensor) -> dict:
    """Statistics of ``settled_after`` over the learners that settled, and how many did not."""
    ok = settled >= 0
    return {**(_stats(settled[ok]) if bool(ok.any()) else {}),
            "not_settled": int((~ok).sum()), "per_learner": settled.tolist()}


def learner_summary(mdp: FiniteMDP, learner: TabularLearner, record: EpisodeRecord,
                    truth: torch.Tensor, tolerance: float) -> dict:
    """Mean and spread of the final tables over the population, their error to the exact values,
    the episodes until the RMS error is below ``tolerance`` and stays so, and (control) until the
    greedy policy is optimal and stays so."""
    inner = ~mdp.terminal
    values = learner.values()[:, inner]
    out = {"value_mean": values.mean(0).tolist(),
           "value_std": values.std(0, unbiased=False).tolist(),
           "final_rms_error": _stats(record.rms_error[:, -1]),
           "return_last_100": float(record.returns[:, -100:].mean()),
           "episode_length_last_100": float(record.length[:, -100:].double().mean())}
    table_mean = learner.table.mean(0)
    out["max_abs_error_of_mean"] = float((table_mean - truth)[inner].abs().max())
    out["episodes_to_rms_tolerance"] = _settle_stats(settled_after(record.rms_error < tolerance))
    if record.greedy_optimal is None:
        out["true_value"] = truth[inner].tolist()
        return out
    q = learner.table[:, inner].transpose(1, 2)  # (P, A, S): rows Q(1, x), Q(2, x) as in 2.6
    out.update(q_mean=q.mean(0).tolist(), q_std=q.std(0, unbiased=False).tolist(),
               q_star=truth[inner].T.tolist(), true_value=truth.max(-1).values[inner].tolist())
    out["episodes_to_optimal"] = _settle_stats(settled_after(record.greedy_optimal))
    out["greedy_optimal_fraction_at_end"] = float(record.greedy_optimal[:, -1].double().mean())
    if isinstance(learner, QKohen):
        shared = learner.shared_pairs()
        out["shared_pairs"] = {**_stats(shared), "resolved": int((shared == 0).sum())}
    return out


def format_tables(mdp: FiniteMDP, name: str, summary: dict, population: int,
                  tolerance: float) -> str:
    """The value / state-action table of thesis section 2.6, as population mean +- std."""
    states = [s for s, t in zip(mdp.state_names, mdp.terminal.tolist()) if not t]
    rows = [("V(x)", summary["value_mean"], summary["value_std"])]
    if "q_mean" in summary:
        rows = [(f"Q({a + 1},x)", m, s)
                for a, (m, s) in enumerate(zip(summary["q_mean"], summary["q_std"]))]
        rows += [(f"Q*({a + 1},x)", q, None) for a, q in enumerate(summary["q_star"])]
    else:
        rows.append(("true V", summary["true_value"], None))
    width = 18
    lines = [f"{name}: mean +- std over {population} learners",
             " " * 8 + "".join(f"{s:>{width}}" for s in states)]
    for label, mean, std in rows:
        cells = [f"{m:.4f}" + (f" +- {s:.4f}" if std is not None else "")
                 for m, s in zip(mean, std if std is not None else mean)]
        lines.append(f"{label:<8}" + "".join(f"{c:>{width}}" for c in cells))
    events = {"episodes_to_optimal": "the greedy policy is optimal",
              "episodes_to_rms_tolerance": f"the RMS error is below {tolerance}"}
    for key, what in events.items():
        if key in summary:
            e = summary[key]
            stats = (f"mean {e['mean']:.1f}, median {e['median']:.0f}, max {e['max']:.0f}"
                     if "median" in e else "never")
            lines.append(f"episodes until {what} and stays so: {stats}; "
                         f"{e['not_settled']} learners never settled")
    if "shared_pairs" in summary:
        e = summary["shared_pairs"]
        lines.append(f"state-action pairs sharing a neuron at the end: mean {e['mean']:.1f}, "
                     f"max {e['max']:.0f}; {e['resolved']} learners give every pair its own")
    return "\n".join(lines)


def log_episodes(logger: RunLogger, name: str, record: EpisodeRecord) -> None:
    """Per-episode TensorBoard scalars (x-axis: episode), population means."""
    curves = {f"losses/rms_error/{name}": record.rms_error.mean(0),
              f"charts/episode_length/{name}": record.length.double().mean(0),
              f"charts/return/{name}": record.returns.mean(0)}
    if record.greedy_optimal is not None:
        curves[f"charts/greedy_optimal_fraction/{name}"] = record.greedy_optimal.double().mean(0)
    for tag, curve in curves.items():
        for episode, value in enumerate(curve.tolist(), start=1):
            logger.scalar(tag, value, episode)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    env = cfg.env
    mdp = random_walk_mdp(env.n_states, env.start, float(env.left_reward),
                          float(env.right_reward)).to(torch_dtype(cfg), cfg.device)
    episodes, population = int(cfg.trials), int(cfg.population)
    progress_every = int(cfg.logger.get("progress_every", 0))
    logger = RunLogger(run_dir, tensorboard=bool(cfg.logger.tensorboard),
                       save_png=bool(cfg.logger.figures))
    try:
        learners: dict[str, dict] = {}
        records: dict[str, EpisodeRecord] = {}
        for spec in learner_specs(cfg).values():
            name = spec.name
            start = time.perf_counter()

            def progress(n: int, name: str = name, start: float = start) -> None:
                if progress_every and (n % progress_every == 0 or n == episodes):
                    print(f"[{name}] {n}/{episodes} episodes done by all {population} learners "
                          f"({time.perf_counter() - start:.1f} s)", flush=True)

            truth, optimal = exact_table(mdp, spec)
            learner = build_learner(mdp, spec, population, int(cfg.seed))
            uniforms = PerLearnerUniforms(int(cfg.seed), population, 4, device=cfg.device)
            record = run_episodes(mdp, learner, episodes, uniforms, truth, optimal, progress)
            summary = learner_summary(mdp, learner, record, truth, float(cfg.rms_tolerance))
            summary["algorithm"] = spec.algorithm
            summary["steps"] = record.steps
            summary["seconds"] = time.perf_counter() - start
            print(format_tables(mdp, name, summary, population, float(cfg.rms_tolerance)),
                  flush=True)
            learners[name], records[name] = summary, record
            log_episodes(logger, name, record)
        if cfg.logger.figures:
            logger.figure("figures/rms_error", rms_error_figure(
                {n: r.rms_error for n, r in records.items()}), episodes)
            control = {n: r.greedy_optimal for n, r in records.items()
                       if r.greedy_optimal is not None}
            if control:
                logger.figure("figures/greedy_optimal_fraction", greedy_optimal_figure(control),
                              episodes)
        main = learners[cfg.learner.name]
        result = {"task": "random_walk", "learner": cfg.learner.name, "population": population,
                  "episodes": episodes,
                  "states": [s for s, t in zip(mdp.state_names, mdp.terminal.tolist()) if not t],
                  "actions": list(mdp.action_names),
                  **{k: main[k] for k in ("value_mean", "value_std", "q_mean", "q_std",
                                          "episodes_to_optimal", "episodes_to_rms_tolerance")
                     if k in main},
                  "objective": main["final_rms_error"]["mean"], "objective_direction": "minimize",
                  "learners": learners}
        write_json(run_dir / "summary.json", result)
        rms = main["final_rms_error"]
        print(f"{cfg.learner.name}: final RMS error {rms['mean']:.4f} +- {rms['std']:.4f} over "
              f"{population} learners after {episodes} episodes | {len(learners)} learner(s) "
              f"in {time.perf_counter() - t0:.1f} s", flush=True)
        logger.hparams(flatten(OmegaConf.to_container(cfg, resolve=True)),
                       {"objective": result["objective"]})
    finally:
        logger.close()
    return result
