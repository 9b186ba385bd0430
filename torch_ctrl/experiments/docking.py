"""Task ``docking``: the thesis's 10,000 s ATV-ISS station-keeping run (chapter 7, section 7.1).

The chaser holds 40 m behind the ISS port; six decoupled loops (R-control): range and three
attitude axes by PD, the y and z lateral loops by the controller under study (``policy``: ``pd`` or
``neurofuzzy``). Trials restart after a bound is crossed and succeed after 400 s inside the bounds.

    python train.py experiment=docking_pd population=8
    python train.py experiment=docking_neurofuzzy population=8

Writes ``summary.json`` (per trial, per run and last-400 s metrics), TensorBoard scalars per trial
(``charts/l<i>/...``, x-axis: that learner's trial index) and per 400 s window (``charts/window_*``,
x-axis: window index), and figures of the last 400 s like thesis figures 7.1-7.3.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig

from torch_ctrl.classic.pd import PD, pd_gains
from torch_ctrl.config import (flatten, require, require_choice, require_positive,
                               require_positive_int, torch_dtype)
from torch_ctrl.errors import DivergenceError
from torch_ctrl.fuzzy.fql import FuzzyQController
from torch_ctrl.fuzzy.partition import TriangularGrid
from torch_ctrl.io import write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.docking import params as docking_params
from torch_ctrl.systems.docking.params import DockingParams
from torch_ctrl.systems.docking.simulator import DockingSim, Step
from torch_ctrl.systems.docking.trials import METRICS, IntervalStats

POLICIES = ("pd", "neurofuzzy")
LOOP_DESIGNS = ("range", "lateral", "lateral", "attitude", "attitude", "attitude")
TRACES = ("e_real", "e_nav", "e_rtrans", "e_real_rate", "e_nav_rate", "e_rtrans_rate", "force")


# ---------------------------------------------------------------------------------- config
def _increasing(v) -> bool:
    v = [float(x) for x in v]
    return len(v) >= 2 and all(b > a for a, b in zip(v, v[1:]))


def validate(cfg: DictConfig) -> None:
    """Range checks of the env, policy and logger keys; ``ConfigError`` names the key."""
    require_choice(cfg, "env.name", ("docking",))
    docking_params.validate(cfg)
    name = require_choice(cfg, "policy.name", POLICIES)
    if name == "pd":
        require_positive(cfg, "policy.bandwidth")
        require_positive(cfg, "policy.damping")
    else:
        require_positive(cfg, "policy.init_bandwidth")
        require_positive(cfg, "policy.init_damping")
        for key in ("e_vertices", "ed_vertices"):
            require(cfg, f"policy.{key}", _increasing, "a strictly increasing list of >= 2 numbers")
        require(cfg, "policy.action_offsets", lambda v: 0.0 in [float(x) for x in v],
                "a list of numbers containing 0 (the PD candidate)")
        require(cfg, "policy.init_q", lambda v: math.isfinite(v), "a finite number")
        require_positive(cfg, "policy.init_penalty")  # > 0: the greedy start is the PD law
        require_positive_int(cfg, "policy.n_steps")
        require_positive(cfg, "policy.discount_time")
        require_positive(cfg, "policy.learning_rate")
        require(cfg, "policy.epsilon", lambda v: docking_params.is_number(v) and 0 <= v <= 1,
                "a number in [0, 1]")
        require_positive(cfg, "policy.explore_until")
    require(cfg, "logger.progress_every",
            lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
            "an integer >= 0 (0: no progress lines)")


# ---------------------------------------------------------------------------------- build
def loop_pd(p: DockingParams, lateral_bandwidth: float, lateral_damping: float,
            u_max: torch.Tensor) -> PD:
    """The R-control array of six PD loops (``geometry.LOOPS``), lateral design given."""
    inertia = [p.mass] * 3 + [p.inertia[0], p.inertia[2], p.inertia[1]]
    design = {**p.loops, "lateral": docking_params.Loop(lateral_bandwidth, lateral_damping)}
    t = lambda v: torch.tensor(v, dtype=u_max.dtype, device=u_max.device)  # noqa: E731
    kp, kd = pd_gains(t(inertia), t([design[k].bandwidth for k in LOOP_DESIGNS]),
                      t([design[k].damping for k in LOOP_DESIGNS]))
    return PD(kp, kd, u_max)


def controller_seed(seed: int) -> int:
    """Seed of a learner's controller generator, independent of its simulator stream."""
    return int(np.random.SeedSequence([seed, 1]).generate_state(1, np.uint64)[0] >> 1)


def build_neurofuzzy(cfg: DictConfig, p: DockingParams, pd: PD) -> FuzzyQController:
    """Fuzzy n-step Q-learning lateral controllers started as the lateral PD law of ``pd``."""
    pol, dtype, dev = cfg.policy, pd.kp.dtype, pd.kp.device
    grid = TriangularGrid(torch.tensor(list(pol.e_vertices), dtype=dtype, device=dev),
                          torch.tensor(list(pol.ed_vertices), dtype=dtype, device=dev))
    centre = grid.vertices()                                                    # (R, 2)
    u_max = p.thrust_max
    pd_at = (pd.kp[1:3, None] * p.error_bound * centre[:, 0]
             + pd.kd[1:3, None] * p.rate_bound * centre[:, 1]).clamp(-u_max, u_max)  # (2, R)
    offsets = torch.tensor(list(pol.action_offsets), dtype=dtype, device=dev)
    cons = (pd_at[..., None] + offsets * u_max).clamp(-u_max, u_max)           # (2, R, J)
    q0 = torch.where(offsets == 0, torch.tensor(float(pol.init_q), dtype=dtype),
                     torch.tensor(float(pol.init_q - pol.init_penalty), dtype=dtype))
    gens = [torch.Generator().manual_seed(controller_seed(cfg.seed + i))
            for i in range(cfg.population)]
    return FuzzyQController(grid, cons, q0.expand_as(cons).to(dev), cfg.population,
                            gamma=math.exp(-p.controller_dt / pol.discount_time),
                            n_steps=pol.n_steps, learning_rate=pol.learning_rate,
                            epsilon=pol.epsilon, explore_until=pol.explore_until,
                            generators=gens)


def build(cfg: DictConfig) -> tuple[DockingSim, PD, FuzzyQController | None]:
    """Simulator, the six-loop PD array, and the learning lateral controller (or ``None``)."""
    p = docking_params.from_config(cfg.env)
    sim = DockingSim(p, cfg.population, cfg.seed, torch_dtype(cfg), cfg.device)
    pol = cfg.policy
    if pol.name == "pd":
        return sim, loop_pd(p, pol.bandwidth, pol.damping, sim.u_max), None
    pd = loop_pd(p, pol.init_bandwidth, pol.init_damping, sim.u_max)
    return sim, pd, build_neurofuzzy(cfg, p, pd)


# ---------------------------------------------------------------------------------- run
def normalised_state(sim: DockingSim) -> torch.Tensor:
    """Lateral controller input (P, 2 axes, 2): ``(e_rtrans / bound, de_rtrans/dt / bound)``."""
    p = sim.p
    return torch.stack([sim.e[:, 1:3] / p.error_bound, sim.e_d[:, 1:3] / p.rate_bound], -1)


def step_reward(step: Step, dt: float) -> torch.Tensor:
    """Learning reward (P, 2) of one controller step: the running reward times ``dt`` (so the
    return ``sum gamma^k r dt`` with ``gamma = exp(-dt / discount_time)`` does not depend on the
    controller step), the one-off penalty as it is on a failed step."""
    return torch.where(step.failed[:, None], step.reward, step.reward * dt)


def simulate(cfg: DictConfig, logger: RunLogger | None = None) -> dict:
    """Run the whole docking run of ``cfg``; returns trial records, statistics and traces."""
    sim, pd, fuzzy = build(cfg)
    p, pop = sim.p, cfg.population
    stats = {k: IntervalStats(pop, sim.dtype, sim.device) for k in ("trial", "window", "last",
                                                                    "run")}
    records: list[list[dict]] = [[] for _ in range(pop)]
    n_windows = max(1, math.ceil(p.duration / p.success_time - 1e-9))
    window_ticks = round(p.success_time / p.plant_dt)
    window_failures = torch.zeros(pop, n_windows, dtype=torch.long)
    traces: dict[str, list[torch.Tensor]] = {k: [] for k in TRACES}
    trace_time: list[float] = []
    last_start = p.duration - p.success_time + 1e-9
    progress = int(cfg.logger.progress_every)
    n_ticks = round(p.duration / p.controller_dt)
    wall = time.perf_counter()
    for _ in range(n_ticks):
        u = pd.act(sim.e, sim.e_d)
        if fuzzy is not None:
            u[:, 1:3] = fuzzy.act(normalised_state(sim), sim.time)
        step = sim.step(u)
        if fuzzy is not None:
            fuzzy.learn(step_reward(step, p.controller_dt), step.failed, normalised_state(sim))
        if not step.plant_step:
            continue
        err = step.errors  # this instant, before a failed learner restarted
        e, e_d, force = err["e_real"], err["e_real_d"], err["force"]
        in_last = sim.time > last_start
        for key in ("trial", "window", "run") + (("last",) if in_last else ()):
            stats[key].add(e, e_d, force, p.plant_dt)
        if in_last:
            trace_time.append(sim.time)
            for key, k in zip(TRACES, ("e_real", "e_p2p", "e_rtrans", "e_real_d", "e_p2p_d",
                                       "e_rtrans_d", "force")):
                traces[key].append(err[k].detach().cpu())
        ended = step.failed | step.succeeded
        if bool(ended.any()):
            _close_trials(stats["trial"], records, step, sim.time, window_failures,
                          p.success_time, logger)
        if sim.plant_tick % window_ticks == 0:
            w = sim.plant_tick // window_ticks - 1
            _window_done(stats["window"], window_failures[:, w], w, logger)
            if progress and (w + 1) % progress == 0:
                ok = (window_failures[:, : w + 1] == 0).float().mean().item()
                print(f"[docking] t={sim.time:8.0f} s  windows inside bounds {ok:.3f}  "
                      f"trials {sum(map(len, records))}", flush=True)
    wall = time.perf_counter() - wall
    if fuzzy is not None and not bool(torch.isfinite(fuzzy.q).all()):
        raise DivergenceError("neuro-fuzzy qualities became non-finite")
    open_trials = stats["trial"].values()["duration"].cpu().tolist()
    return {"records": records, "window_failures": window_failures,
            "last": _to_lists(stats["last"].values()), "run": _to_lists(stats["run"].values()),
            "unfinished_durations": [d for d in open_trials if d > 0],
            "traces": {k: torch.stack(v).numpy() for k, v in traces.items() if v},
            "trace_time": np.asarray(trace_time), "steps_per_second": n_ticks / wall,
            "wall_s": wall, "sim": sim, "controller": fuzzy}


def _to_lists(values: dict[str, torch.Tensor]) -> dict[str, list[float]]:
    return {k: v.detach().cpu().tolist() for k, v in values.items()}


def _close_trials(trial: IntervalStats, records: list[list[dict]], step, now: float,
                  window_failures: torch.Tensor, window: float, logger: RunLogger | None) -> None:
    """Record the trials that ended this step (failed or reached the success time)."""
    ended = step.failed | step.succeeded
    values = _to_lists(trial.values())
    failed = step.failed.cpu().tolist()
    w = min(window_failures.shape[1] - 1, max(0, math.ceil(now / window - 1e-9) - 1))
    for i in torch.nonzero(ended.cpu()).flatten().tolist():
        rec = {k: values[k][i] for k in METRICS}
        rec.update(success=not failed[i], end_time=now)
        records[i].append(rec)
        if failed[i]:
            window_failures[i, w] += 1
        if logger is not None:
            n = len(records[i]) - 1
            logger.scalars({f"charts/l{i}/trial_duration": rec["duration"],
                            f"charts/l{i}/trial_success": float(rec["success"]),
                            f"charts/l{i}/rms_e_p2p": rec["rms_e_p2p"],
                            f"charts/l{i}/max_e_p2p": rec["max_e_p2p"],
                            f"charts/l{i}/fuel_per_400s": rec["fuel_per_400s"]}, n)
    trial.clear(ended)


def _window_done(window: IntervalStats, failures: torch.Tensor, index: int,
                 logger: RunLogger | None) -> None:
    """Log one 400 s window (means over learners) and start the next."""
    if logger is not None:
        v = window.values()
        logger.scalars({"charts/window_success_rate": (failures == 0).float().mean().item(),
                        "charts/window_rms_e_p2p": v["rms_e_p2p"].mean().item(),
                        "charts/window_max_e_p2p": v["max_e_p2p"].max().item(),
                        "charts/window_fuel_per_400s": v["fuel_per_400s"].mean().item()}, index)
    window.clear(torch.ones_like(failures, dtype=torch.bool, device=window.time.device))


def summarise(cfg: DictConfig, result: dict) -> dict:
    """The ``summary.json`` dict of a finished run."""
    records = result["records"]
    finished = [r for rs in records for r in rs]
    successes = sum(r["success"] for r in finished)
    wf = result["window_failures"]
    last = result["last"]
    summary = {
        "task": "docking", "policy": cfg.policy.name, "seed": cfg.seed,
        "population": cfg.population, "duration_s": float(cfg.env.duration),
        "trial_success_rate": successes / len(finished) if finished else 0.0,
        "trials": len(finished), "failures": len(finished) - successes,
        "trial_success_rate_per_learner": [
            (sum(r["success"] for r in rs) / len(rs)) if rs else 0.0 for rs in records],
        "trial_durations": [[r["duration"] for r in rs] for rs in records],
        "unfinished_trial_durations": result["unfinished_durations"],
        "windows_inside_bounds": (wf == 0).float().mean().item(),
        "all_windows_inside_bounds": bool((wf == 0).all()),
        "trial_mean": {k: (float(np.mean([r[k] for r in finished])) if finished else None)
                       for k in METRICS},
        "run": {k: float(np.mean(v)) for k, v in result["run"].items()},
        "last_400s": {k: float(np.mean(v)) for k, v in last.items()},
        "last_400s_per_learner": last,
        "trials_per_learner": records,
        "steps_per_second": result["steps_per_second"],
        "wall_s": result["wall_s"],
    }
    summary["objective"] = summary["last_400s"]["rms_e_p2p"]
    if not all(math.isfinite(v) for v in summary["last_400s"].values()):
        raise DivergenceError("docking metrics are not finite")
    return summary


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Build, run, log and summarise one docking run into ``run_dir``."""
    from torch_ctrl.viz import docking as viz  # matplotlib only when a run draws

    logger = RunLogger(run_dir, tensorboard=bool(cfg.logger.tensorboard),
                       save_png=bool(cfg.logger.figures))
    try:
        result = simulate(cfg, logger)
        summary = summarise(cfg, result)
        logger.scalar("perf/steps_per_second", summary["steps_per_second"], 0)
        if cfg.logger.figures and len(result["trace_time"]):
            for tag, fig in viz.last_window_figures(result["trace_time"], result["traces"],
                                                    cfg.env.bounds.error,
                                                    cfg.env.bounds.rate).items():
                logger.figure(f"figures/{tag}", fig)
            logger.figure("figures/trial_durations",
                          viz.trial_durations_figure(summary["trial_durations"]))
        logger.hparams(flatten(cfg), {"objective": summary["objective"],
                                      "trial_success_rate": summary["trial_success_rate"]})
    finally:
        logger.close()
    write_json(Path(run_dir) / "summary.json", summary)
    return summary

