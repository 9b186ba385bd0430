"""Task ``docking``: the thesis's 10,000 s ATV-ISS station-keeping run (chapter 7).

The chaser holds 40 m behind the ISS port; six decoupled loops (R-control): range and three
attitude axes by PD, the y and z lateral loops by the controller under study (``policy``): ``pd``,
``lqg`` (the optimal linear controller, docs/lqg.md), ``neurofuzzy`` (7.1) or ``value_gradient``, the continuous-time learner of chapter 3 on each
lateral axis (7.2; ``init=random`` is the thesis's start, ``init=pd`` section 7.3's proposal;
``learner=fvi``: each axis's value planned offline by fitted value iteration on the known
lateral model, then flown with learning and exploration off, ``_docking_fvi``).
All of them run through the one trainer (``CTTrainer``, Algorithm 3.1) on ``LateralTrials``:
learner ``2 i + a`` is axis ``a`` (y, z) of simulation ``i``. Trials restart after a bound is
crossed and succeed after 400 s inside the bounds; the run is time-based (``env.duration``).

    python train.py experiment=docking_pd
    python train.py experiment=docking_neurofuzzy
    python train.py experiment=docking_ctrl               # CT-RL, PD-shaped start
    python train.py experiment=docking_fvi                # values planned by fitted value iteration

Writes ``summary.json``, TensorBoard scalars per trial (``charts/l<j>/...``, x-axis: learner
``j``'s trial index) and per 400 s window (``charts/window_*``, x-axis: window index), figures
(thesis 7.6-7.11) and ``checkpoint.pt`` (every ``logger.checkpoint_every`` windows and at the
end; ``resume=`` continues a run exactly).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from torch_ctrl import interrupt
from torch_ctrl.config import flatten
from torch_ctrl.errors import DivergenceError
from torch_ctrl.experiments import _ct_build, _docking_build
from torch_ctrl.experiments import _docking_fvi as docking_fvi
from torch_ctrl.experiments import _docking_config as docking_config
from torch_ctrl.experiments._docking_build import DockingParts
from torch_ctrl.experiments._docking_record import TAIL_S, DockingRecorder
from torch_ctrl.experiments._legacy import checkpoint_config, comparable
from torch_ctrl.io import load_checkpoint, save_checkpoint, write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.docking.lateral import TRIAL_METRICS
from torch_ctrl.trainers.ct_trainer import CTTrainer
from torch_ctrl.trainers.fvi_trainer import FVITrainer

RESUMABLE = ("resume", "logger.", "trainer.")   # may differ between a checkpoint and its resume


def uses(cfg: DictConfig) -> tuple[str, ...]:
    """The config nodes a docking run reads: the learner's groups only for ``value_gradient``."""
    base = ("env", "policy", "logger", "resume")
    if OmegaConf.select(cfg, "policy.name") == "value_gradient":
        return base + ("approximator", "model", "learner", "init", "controller")
    return base


# ---------------------------------------------------------------------------------- config
def validate(cfg: DictConfig) -> None:
    """Range checks of the env, policy, learner and logger keys, before anything is built;
    ``ConfigError`` names the key (``_docking_config``)."""
    docking_config.validate(cfg)


# ---------------------------------------------------------------------------------- run
def _checkpoint_config(cfg: DictConfig) -> dict:
    return checkpoint_config(cfg, RESUMABLE)


class Checkpointer:
    """Interval hook: ``checkpoint.pt`` every ``logger.checkpoint_every`` windows (with
    ``learner=fvi`` also the planner's state: ``planner``)."""

    def __init__(self, cfg: DictConfig, path: Path, gens: list[torch.Generator],
                 planner: FVITrainer | None = None) -> None:
        self.cfg, self.path, self.gens, self.planner = cfg, path, gens, planner

    def __call__(self, trainer: CTTrainer) -> None:
        state = {"trainer": trainer.state_dict(),
                 "generators": [g.get_state() for g in self.gens]}
        if self.planner is not None:
            state["planner"] = self.planner.state_dict()
        save_checkpoint(self.path, state, _checkpoint_config(self.cfg))


class DockingRun(NamedTuple):
    """A docking run, built and wired (``build_run``): nothing has run yet."""

    trainer: CTTrainer
    recorder: DockingRecorder            # the step hook whose windows the summary gives
    checkpointer: Checkpointer | None    # ``None`` without a run directory
    parts: DockingParts                  # what ``_docking_build.build`` made


def build_run(cfg: DictConfig, logger: RunLogger | None = None, run_dir: Path | None = None
              ) -> DockingRun:
    """Every object of a docking run, wired into a trainer (nothing runs yet)."""
    parts = _docking_build.build(cfg)
    env, p = parts.env, parts.params
    recorder = DockingRecorder(p, env.sim.population, logger, int(cfg.logger.progress_every),
                               env.dtype, env.device)
    steps_per_window = round(p.success_time / p.controller_dt)
    trainer = _ct_build.build_trainer(cfg, env, parts.learner, parts.policy, parts.noise,
                                      trials=None,
                                      max_steps=round(p.duration / p.controller_dt),
                                      fallback=parts.fallback,
                                      learn=parts.planner is None)   # fvi: planned, not learned
    trainer.register("post_step", recorder, name="recorder")
    checkpointer = None
    if run_dir is not None:
        checkpointer = Checkpointer(cfg, Path(run_dir) / "checkpoint.pt", parts.generators,
                                    parts.planner)
        if cfg.logger.checkpoint_every:
            trainer.register("interval", checkpointer, name="checkpoints",
                             every=steps_per_window * int(cfg.logger.checkpoint_every))
    if logger is not None:
        trainer.register("post_learner_trial", TrialLogger(logger), name="trial_scalars")
    if parts.planner is not None:
        parts.planner.register("post_iteration", docking_fvi.PlanningReporter(
            int(cfg.logger.progress_every), logger), name="reporter")
    return DockingRun(trainer, recorder, checkpointer, parts)


def plan(parts: DockingParts, trainer: CTTrainer) -> str | None:
    """``learner=fvi``: run the planner to its end (``learner.iterations``; a resumed planner
    goes on from where it stopped). A signal stops the planning and the run before the docking
    starts; returns that signal's name, else ``None``."""
    planner = parts.planner
    if planner.done:
        return None
    with interrupt.stopping(planner) as stop:
        planner.run()
    if stop.signal is not None:
        trainer.request_stop(stop.signal)
    return stop.signal


class TrialLogger:
    """Learner hook: per-trial scalars ``charts/l<j>/...`` (x-axis: learner j's trial)."""

    def __init__(self, logger: RunLogger) -> None:
        self.logger = logger

    def __call__(self, trainer: CTTrainer, ended: torch.Tensor) -> None:
        h = trainer.history
        for j in ended.nonzero().flatten().tolist():
            k = int(trainer.completed[j]) - 1
            tags = {f"charts/l{j}/trial_{m}": float(h[m][j, k]) for m in TRIAL_METRICS}
            if "td_rms" in h.data:
                tags[f"losses/l{j}/td_rms"] = float(h["td_rms"][j, k])
            self.logger.scalars(tags, k)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Build, run, log and summarise one docking run into ``run_dir``."""
    logger = RunLogger(run_dir, tensorboard=bool(cfg.logger.tensorboard),
                       save_png=bool(cfg.logger.figures))
    try:
        trainer, recorder, checkpointer, parts = build_run(cfg, logger, run_dir)
        p = parts.params
        if cfg.get("resume"):
            state = load_checkpoint(Path(cfg.resume), _checkpoint_config(cfg),
                                    normalise=comparable, resumable=RESUMABLE)["state"]
            trainer.load_state_dict(state["trainer"])
            for g, s in zip(checkpointer.gens, state["generators"]):
                g.set_state(s)
            if parts.planner is not None:
                parts.planner.load_state_dict(state["planner"])
            print(f"resumed from {cfg.resume} at t={trainer.env.time:.0f} s", flush=True)
        layout = ("1 MIMO learner" if trainer.env.learners_per_simulation == 1
                  else "2 lateral learners")
        print(f"docking: {cfg.population} simulations x {layout}, policy "
              f"{cfg.policy.name}, {p.duration:g} s at controller dt "
              f"{p.controller_dt:g} s", flush=True)
        if parts.pd_fit_error is not None:
            print(f"PD-shaped start: largest command error on the fit grid "
                  f"{parts.pd_fit_error:.2e} u_max", flush=True)
        planned, planning = None, None
        if parts.planner is not None:
            planned = plan(parts, trainer)
            planning = docking_fvi.planning_summary(cfg, parts.planner, parts.plan, p)
            print(docking_fvi.planning_line(planning), flush=True)
        checkpointer(trainer)                       # a good state to fall back on
        error = None
        try:
            with interrupt.stopping(trainer) as stop:
                if planned is None:
                    trainer.run()
        except DivergenceError as exc:             # a non-finite plant: keep what was computed
            error = str(exc)
            print(f"run stopped: {exc}", flush=True)
        else:
            checkpointer(trainer)
        summary = summarise(cfg, trainer, recorder, error, parts.pd_fit_error,
                            interrupted=stop.signal or planned)
        if planning is not None:
            summary["learner"], summary["fvi"] = "fvi", planning
        if cfg.logger.figures and error is None:
            _figures(cfg, logger, trainer, recorder)
        logger.scalar("perf/steps_per_second", summary["steps_per_second"], 0)
        if summary["objective"] is not None:
            logger.hparams(flatten(cfg), {"objective": summary["objective"]})
    finally:
        logger.close()
    write_json(Path(run_dir) / "summary.json", summary)
    last = summary["last_400s"]
    tail = ("last 400 s: RMS e_p2p " + (f"{1e3 * last['rms_e_p2p']:.2f} mm (the objective, "
                                         f"in m: {last['rms_e_p2p']:.6g}), fuel "
                                         f"{last['fuel_per_400s']:.0f} N s"
                                         if last["rms_e_p2p"] is not None else "not reached"))
    print(f"windows inside bounds {summary['windows_inside_bounds']:.3f} (last {TAIL_S:g} s "
          f"{summary['windows_inside_bounds_last_2000s']:.3f}) | failures per simulation "
          f"{summary['failures_per_simulation']:.2f} | {tail} | {summary['wall_s']:.1f} s | "
          f"status {summary['status']}", flush=True)
    return summary


def simulation_trial(h, i: int, k: int, learners_per_simulation: int = 2) -> dict[str, float]:
    """Trial ``k`` of simulation ``i``: a MIMO learner's own record (its metrics are over both
    axes), or the combination of the two axis learners ``2i`` (y) and ``2i + 1`` (z): RMS over
    both axes, the larger maximum, the fuel of both thrusters."""
    if learners_per_simulation == 1:
        return {m: float(h[m][i, k]) for m in TRIAL_METRICS}
    y, z = ({m: float(h[m][j, k]) for m in TRIAL_METRICS} for j in (2 * i, 2 * i + 1))
    both = {"duration": y["duration"], "success": y["success"]}
    for m in ("rms_e_p2p", "rms_e_p2p_rate"):
        both[m] = math.sqrt((y[m] ** 2 + z[m] ** 2) / 2)
    for m in ("max_e_p2p", "max_e_p2p_rate"):
        both[m] = max(y[m], z[m])
    both["fuel_per_400s"] = y["fuel_per_400s"] + z["fuel_per_400s"]
    return both


def _mean(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def _status(trainer: CTTrainer, error: str | None, interrupted: str | None) -> str:
    """``interrupted`` (by a signal), ``diverged`` (a learner or the plant) or ``ok``."""
    if interrupted is not None:
        return "interrupted"
    return "diverged" if (error is not None or trainer.diverged) else "ok"


def summarise(cfg: DictConfig, trainer: CTTrainer, recorder: DockingRecorder,
              error: str | None = None, pd_fit_error: float | None = None,
              interrupted: str | None = None) -> dict:
    """The ``summary.json`` dict of a (finished, stopped or interrupted: ``interrupted`` names
    the signal) run; the windows' facts come from the ``recorder``, the times from the
    simulator's parameters."""
    h, completed = trainer.history, trainer.completed
    per_sim = trainer.env.learners_per_simulation
    trials = [[simulation_trial(h, i, k, per_sim) for k in range(int(completed[per_sim * i]))]
              for i in range(cfg.population)]
    finished = [t for rs in trials for t in rs]
    failures = [sum(t["success"] == 0 for t in rs) for rs in trials]
    tick = trainer.env.sim.plant_tick
    last = {k: [v if math.isfinite(v) else None for v in vs]
            for k, vs in recorder.values("last").items()}
    status = _status(trainer, error, interrupted)
    summary = {
        "task": "docking", "policy": cfg.policy.name, "seed": cfg.seed,
        "population": cfg.population, "learners": trainer.P, "duration_s": recorder.p.duration,
        "simulated_s": trainer.env.time, "status": status, "error": error,
        "diverged": trainer.diverged,
        "windows_inside_bounds": recorder.windows_inside(tick),
        "windows_inside_bounds_last_2000s": recorder.windows_inside(tick, TAIL_S),
        "all_windows_inside_bounds": recorder.all_windows_inside(tick),
        "windows_done": recorder.windows_done(tick),
        "failures_per_simulation": float(np.mean(failures)), "failures": failures,
        "trials": len(finished),
        "trial_success_rate": (sum(t["success"] for t in finished) / len(finished))
        if finished else 0.0,
        "trial_success_rate_per_simulation": [
            (sum(t["success"] for t in rs) / len(rs)) if rs else 0.0 for rs in trials],
        "trials_per_simulation": trials,
        "trial_durations": [[t["duration"] for t in rs] for rs in trials],
        "trial_mean": {m: _mean([t[m] for t in finished]) for m in TRIAL_METRICS},
        "run": {k: _mean(v) for k, v in recorder.values("run").items()},
        "last_400s": {k: _mean([x for x in v if x is not None]) for k, v in last.items()},
        "last_400s_per_simulation": last,
        "last_400s_reward_7_5_per_s": _mean(recorder.mean_reward_last())
        if recorder.trace_time else None,
        "trials_per_learner": [[{m: float(h[m][j, k]) for m in h.data}
                                for k in range(int(completed[j]))] for j in range(trainer.P)],
        "steps_per_second": trainer.global_step / max(trainer.wall_s, 1e-9),
        "wall_s": trainer.wall_s,
    }
    if pd_fit_error is not None:
        summary["pd_fit_error"] = pd_fit_error
    if interrupted is not None:
        summary["interrupted_by"] = interrupted
    if summary["last_400s"]["rms_e_p2p"] is None:
        summary["last_400s"] = {k: None for k in summary["last_400s"]}
    summary["objective"] = (summary["last_400s"]["rms_e_p2p"] if status != "diverged"
                            else None)
    summary["objective_direction"] = "minimize"
    summary["objective_unit"] = "m"      # as last_400s (the printed lines give mm, saying so)
    if status == "ok" and not all(v is not None and math.isfinite(v)
                                  for v in summary["last_400s"].values()):
        raise DivergenceError("docking metrics are not finite")
    return summary


def _figures(cfg: DictConfig, logger: RunLogger, trainer: CTTrainer,
             recorder: DockingRecorder) -> None:
    from torch_ctrl.viz import docking as viz  # matplotlib only when a run draws

    p = recorder.p
    t, traces = recorder.trace_arrays()
    if len(t):
        for tag, fig in viz.last_window_figures(t, traces, p.error_bound,
                                                p.rate_bound).items():
            logger.figure(f"figures/{tag}", fig)
    durations = [[float(d) for d in trainer.history["duration"][j, : int(trainer.completed[j])]]
                 for j in range(0, trainer.P, trainer.env.learners_per_simulation)]
    logger.figure("figures/trial_durations",
                  viz.trial_durations_figure(durations, p.success_time))
    if trainer.learner is not None and (trainer.env.learners_per_simulation != 2
                                        or trainer.env.input_dim != 2):
        print("figures: no value-function figure (it draws 2-D per-axis values only)", flush=True)
    elif trainer.learner is not None:
        traj = torch.stack(recorder.last_success) if recorder.last_success else None
        logger.figure("figures/value_function",
                      viz.value_functions_figure(trainer.learner.value, traj,
                                                 float(cfg.controller.value_range)))
