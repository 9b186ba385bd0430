"""Task ``evaluate``: greedy test trials of a trained checkpoint, figures and a GIF replay.

    python train.py experiment=evaluate evaluate.checkpoint=outputs/<run>/checkpoint.pt
    python train.py experiment=evaluate evaluate.checkpoint=... evaluate.start=random \
        evaluate.seeds=[0,1,2] evaluate.trials=4
    python train.py experiment=evaluate evaluate.checkpoint=... 'evaluate.start=[[3.14,0],[1,0]]'

The run is rebuilt from the checkpoint's run directory (``<dir>/.hydra/config.yaml``, the config
the run was composed with) and its trained parts loaded (``load_trained``: value, value learner,
learned model, policy; not the plant's trials, so a Gymnasium run evaluates though it cannot be
resumed); nothing is compiled (nothing trains). Then every learner of the population runs test
trials with learning and exploration off (thesis figure 5.4), as the run's own test trial did, in
the run's device and dtype: ``evaluate.start=fixed`` gives exactly the run's test trial
(``summary.json``'s ``test_t_up``, a Gymnasium run's ``test_return``: every copy reset with the
test seed); ``random`` draws the plant's random starts (a Gymnasium environment's resets, seeded
``s + i``). Writes into the output directory ``summary.json`` (per trial and learner: start
state, goal metric, success, return, duration; ``return_mean`` over all test episodes), the
figures of the first trial of learner ``evaluate.learner`` (``figures/``) and its replay
``replay.gif`` (``replay``: the pendulum or cart-pole drawn, Gymnasium's Pendulum-v1 and DMC
cart-pole and pendulum included; any other plant's states and action against time).

A docking checkpoint (``experiment=docking_*``): each seed of ``evaluate.seeds`` runs a fresh
docking simulation population of the run's size from perfect alignment for ``evaluate.trials`` x
``env.success_time`` seconds, with the checkpoint's trained lateral controllers, learning and
exploration off (the value, model and neuro-fuzzy qualities are loaded; a PD or LQG run has
nothing trained); the summary gives windows inside the bounds (its ``success_rate``), failures,
RMS ``e_p2p`` and fuel of the last 400 s per seed and their means (``objective``: the RMS, to
minimise; a ``ct`` evaluation's is the success rate, to maximise), figures 7.9-7.11 (errors,
rates, forces of the last 400 s) of the first seed's test run, and ``replay.gif`` animates the
port-to-port errors and forces of the last 400 s of the simulation of learner
``evaluate.learner`` (``evaluate.learner // 2`` per axis, ``evaluate.learner`` itself with
``controller=mimo``). The result line gives these metrics (the pendulum's: ``t_up`` of every
learner per start; a Gymnasium plant's: the successful share of the test episodes and their mean
return first).

One function per task of the checkpoint (``EVALUATORS``): ``ct`` (any plant) and the docking.
"""

from __future__ import annotations

import math
from dataclasses import is_dataclass, replace
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from torch_ctrl import experiments
from torch_ctrl.config import require, require_bool, require_positive_int, select
from torch_ctrl.errors import CheckpointError, ConfigError, first_line
from torch_ctrl.experiments._docking_record import DockingRecorder
from torch_ctrl.experiments._legacy import with_legacy_defaults
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.io import load_checkpoint, write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.cartpole import CartPole
from torch_ctrl.systems.gym import GymPlant
from torch_ctrl.systems.pendulum import Pendulum
from torch_ctrl.systems.plant import ODETrials
from torch_ctrl.trainers.ct_trainer import CTTrainer
from torch_ctrl.viz import plant as viz
from torch_ctrl.viz.replay import cartpole_gif, docking_gif, pendulum_gif, trace_gif

TASKS = ("ct", "docking")
USES = ("evaluate",)
# what a docking evaluation keeps of each seed's test run (docking.summarise)
DOCKING_METRICS = ("windows_inside_bounds", "failures_per_simulation", "trial_success_rate",
                   "failures", "last_400s")


# ---------------------------------------------------------------------------------- config
def _is_state_list(v) -> bool:
    return (len(v) >= 1 and all(len(s) >= 1 for s in v)
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                    for s in v for c in s))


def validate(cfg: DictConfig) -> None:
    """Checks of ``evaluate.*``; the checkpoint's own run config is checked by its task."""
    path = Path(require(cfg, "evaluate.checkpoint", lambda v: isinstance(v, str),
                        "the path of a checkpoint.pt"))
    if not path.is_file():
        raise ConfigError(f"evaluate.checkpoint={str(path)!r}: no such checkpoint file")
    if not (path.parent / ".hydra" / "config.yaml").is_file():
        raise ConfigError(f"evaluate.checkpoint={str(path)!r}: its run directory has no "
                          f".hydra/config.yaml to rebuild the run from")
    if OmegaConf.select(OmegaConf.load(path.parent / ".hydra" / "config.yaml"),
                        "learner.kind") == "fvi":
        raise ConfigError(f"evaluate.checkpoint={str(path)!r}: a learner=fvi run (evaluate "
                          f"replays the TD learner's): its summary.json holds the greedy test "
                          f"after training, and python -m torch_ctrl.export exports it")
    start = select(cfg, "evaluate.start")
    if isinstance(start, str):
        require(cfg, "evaluate.start", lambda v: v in ("fixed", "random"),
                "'fixed', 'random' or a list of start states (the pendulum's [theta, omega])")
    else:
        require(cfg, "evaluate.start", _is_state_list,
                "'fixed', 'random' or a list of start states (the pendulum's [theta, omega])")
    require(cfg, "evaluate.seeds", lambda v: len(v) >= 1 and all(
        isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in v),
        "a list of integers >= 0")
    require_positive_int(cfg, "evaluate.trials")
    require(cfg, "evaluate.learner", lambda v: isinstance(v, int) and not isinstance(v, bool)
            and v >= 0, "a learner index >= 0")
    require_bool(cfg, "evaluate.gif")
    require_positive_int(cfg, "evaluate.gif_fps")


def run_config(checkpoint: Path) -> DictConfig:
    """The config of the run that wrote ``checkpoint`` (its ``.hydra/config.yaml``), checked by
    its task's ``validate``."""
    path = Path(checkpoint).parent / ".hydra" / "config.yaml"
    try:
        cfg = OmegaConf.load(path)
    except Exception as exc:        # noqa: BLE001 (yaml and omegaconf raise several kinds)
        raise ConfigError(f"checkpoint {str(checkpoint)!r}: its run's {path} cannot be read: "
                          f"{first_line(exc)}") from exc
    cfg = with_legacy_defaults(cfg)
    ex, dt = OmegaConf.select(cfg, "policy.exploration"), OmegaConf.select(cfg, "env.controller_dt")
    if ex is not None and dt is not None and ex.get("discretisation") == "euler" \
            and float(dt) >= 2 * float(ex.tau_n):
        # a docking run from before the Euler filter was refused at its step: the evaluation is
        # greedy, so the filter it ran with is not used here
        cfg.policy.exploration.discretisation = "unit"
    if cfg.get("task") not in TASKS:
        raise ConfigError(f"evaluate.checkpoint: the run's task={cfg.get('task')!r} cannot be "
                          f"evaluated: must be one of {list(TASKS)}")
    cfg.resume = None                    # the state comes from the checkpoint named here
    OmegaConf.update(cfg, "trainer.compile", False, force_add=True)   # nothing trains here
    experiments.validate(cfg)
    return cfg


def load_trained(trainer: CTTrainer, state: dict, checkpoint: Path) -> None:
    """The trained parts of a checkpoint's trainer ``state`` into ``trainer``: the value and its
    learner, a learned model, the policy, the trial counts. Not the plant's trials (a Gymnasium
    environment's cannot be saved, and a test starts its own), the noise or the history.
    ``CheckpointError`` where the state does not fit the run config beside it."""
    try:
        trainer.learner.value.load_state_dict(state["value"])
        trainer.learner.load_state_dict(state["learner"])
        if trainer.model.learns:
            trainer.model.load_state_dict(state["model"])
        if state.get("policy") is not None and hasattr(trainer.policy, "load_state_dict"):
            trainer.policy.load_state_dict(state["policy"])
        trainer.completed = state["completed"].clone()
    except (KeyError, RuntimeError, TypeError) as exc:
        raise CheckpointError(f"checkpoint {checkpoint} does not fit the run config beside "
                              f"it: {first_line(exc)}") from exc


# ---------------------------------------------------------------------------------- ct
class _StartTrials(ODETrials):
    """Trials whose start state is given (the same for every learner)."""

    def __init__(self, start: torch.Tensor, *args, **kwargs) -> None:
        self.start = start
        super().__init__(*args, **kwargs)

    def start_states(self, idx: torch.Tensor) -> torch.Tensor:
        return self.start.to(self.x).expand(len(idx), -1).clone()


def ct_test_trials(plant, trainer: CTTrainer, cfg: DictConfig) -> list[dict]:
    """Greedy test trials of every learner of ``trainer``: one per start state (``fixed``: from
    the plant's nominal start, the run's test trial; a list of states), or ``evaluate.trials``
    random starts per seed (``random``: learner ``i`` of seed ``s`` draws from a generator
    seeded ``s + i``)."""
    P, dtype, device = trainer.P, trainer.env.x.dtype, trainer.env.x.device
    ev = cfg.evaluate
    plans: list[tuple[dict, object]] = []
    if ev.start == "fixed":
        plans.append(({"start": "fixed"}, plant.trials(P, [], dtype, device, fixed_start=True)))
    elif ev.start == "random":
        if not getattr(plant, "random_start", False):
            if not (is_dataclass(plant) and getattr(plant, "start", None) == "fixed"):
                raise ConfigError(f"evaluate.start=random: plant {type(plant).__name__} has no "
                                  f"random start (a start: fixed | random field)")
            plant = replace(plant, start="random")
        for seed in ev.seeds:
            gens = [torch.Generator().manual_seed(int(seed) + i) for i in range(P)]
            env = plant.trials(P, gens, dtype, device)
            for k in range(ev.trials):
                plans.append(({"start": "random", "seed": int(seed), "trial": k}, env))
    else:
        if not isinstance(trainer.env, ODETrials):
            raise ConfigError(f"evaluate.start={[list(v) for v in ev.start]}: start states are "
                              f"given to ODEPlant trials only; {type(plant).__name__}'s trials "
                              f"start where the plant puts them (evaluate.start=fixed | random)")
        for s in ev.start:
            if len(s) != plant.state_dim:
                raise ConfigError(f"evaluate.start={[list(v) for v in ev.start]}: each start "
                                  f"state needs {plant.state_dim} numbers for this plant")
            env = _StartTrials(torch.tensor(list(map(float, s)), dtype=dtype), plant, P, [],
                               dtype, device, fixed_start=True)
            plans.append(({"start": list(map(float, s))}, env))
    goal = plant.goal_name
    results = []
    for meta, env in plans:
        x0 = env.x.detach().double().cpu().tolist()
        test = CTTrainer(env, trainer.learner, trainer.policy, None, trials=1, learn=False,
                         record_trajectory=True)
        test.run()
        h = test.history
        results.append({**meta, "start_state": x0,
                        **{k: h[k][:, 0].tolist() for k in (goal, "success", "return",
                                                            "duration")},
                        "_trajectory": test.trajectory})
    return results


def evaluate_ct(cfg: DictConfig, run_cfg: DictConfig, run_dir: Path) -> dict:
    """Rebuild the run, load its trained state, run the test trials, draw, replay."""
    trainer, gens = build_run(run_cfg, shaped_start=False)       # the checkpoint's weights
    plant = trainer.plant
    checkpoint = Path(cfg.evaluate.checkpoint)
    load_trained(trainer, load_checkpoint(checkpoint)["state"]["trainer"], checkpoint)
    learner = cfg.evaluate.learner
    if learner >= trainer.P:
        raise ConfigError(f"evaluate.learner={learner} is invalid: the checkpoint has "
                          f"population {trainer.P}")
    trials = ct_test_trials(plant, trainer, cfg)
    traj = trials[0]["_trajectory"]
    steps = max(1, round(trials[0]["duration"][learner] / plant.dt))   # it may end early
    states = torch.stack([x[learner] for x, _ in traj[:steps]]).double().cpu()
    actions = torch.stack([u[learner] for _, u in traj[:steps]]).double().cpu()
    logger = RunLogger(run_dir, tensorboard=False, save_png=True)
    logger.figure("figures/value_function",
                  viz.value_function(trainer.learner.value, learner, plant, states))
    logger.figure("figures/test_trial", viz.test_trial(states, plant.dt, plant, learner))
    logger.figure("figures/test_action", viz.actions(actions, plant.dt, plant.u_max,
                                                     viz.action_label(plant), learner))
    logger.close()
    gif = None
    if cfg.evaluate.gif:
        gif = replay(plant, states, actions, run_dir / "replay.gif", cfg.evaluate.gif_fps)
    goal = plant.goal_name
    success = [s for t in trials for s in t["success"]]
    returns = [v for t in trials for v in t["return"]]
    return {"trials": [{k: v for k, v in t.items() if not k.startswith("_")} for t in trials],
            "goal": goal,
            "success_rate": float(np.mean(success)),
            f"{goal}_mean": float(np.mean([v for t in trials for v in t[goal]])),
            "return_mean": float(np.mean(returns)), "episodes": len(returns),
            "success_return": getattr(plant, "success_return", None),
            "trials_trained": int(trainer.completed.min()),
            "objective": float(np.mean(success)), "objective_direction": "maximize",
            "gif": None if gif is None else str(gif)}


def replay(plant, states: torch.Tensor, actions: torch.Tensor, path: Path, fps: int) -> Path:
    """The replay GIF of one learner's test trial (``states`` (T, n), ``actions`` (T, m)): the
    pendulum or cart-pole drawn (the plants of those names, and the Gymnasium ids whose
    ``replay`` names a drawing), else every state dimension and the action against time."""
    x, u = states.numpy(), actions.numpy()
    if isinstance(plant, Pendulum):
        return pendulum_gif(x, u[:, 0], plant.dt, float(plant.u_max), float(plant.up_angle),
                            path, fps=fps)
    if isinstance(plant, CartPole):
        return cartpole_gif(x, u[:, 0], plant.dt, float(plant.u_max), float(plant.track), path,
                            fps=fps, pole=2 * float(plant.half_length))
    drawing = plant.replay if isinstance(plant, GymPlant) else None
    if drawing is None:
        return trace_gif(x, u, plant.dt, viz.labels(plant), viz.action_label(plant), path,
                         fps=fps)
    force = plant.physical_action(actions)[:, 0]
    scale = float(plant.physical_action(torch.ones(1, plant.action_dim))[0, 0])
    if drawing["kind"] == "pendulum":
        return pendulum_gif(x, force, plant.dt, scale, math.pi / 4, path, fps=fps,
                            angle=drawing["angle"], unit=plant.action_unit)
    return cartpole_gif(x, force, plant.dt, scale, drawing["track"], path, fps=fps,
                        position=drawing["position"], angle=drawing["angle"],
                        pole=drawing["pole"], unit=plant.action_unit)


def _start_name(trial: dict) -> str:
    """A test trial's start, in words: ``fixed``, ``seed 0 trial 1``, ``[1.0, -2.0]``."""
    if trial["start"] == "random":
        return f"seed {trial['seed']} trial {trial['trial']}"
    return str(trial["start"])


def report_ct(summary: dict) -> str:
    """The result line of a ``ct`` evaluation: the success rate and the goal metric of every
    learner, per start; a Gymnasium plant's (goal ``return``) leads with its successful share of
    the test episodes and their mean return."""
    goal = summary["goal"]
    digits = 1 if goal == "return" else 2
    starts = "; ".join(f"{_start_name(t)}: " + ", ".join(f"{v:.{digits}f}" for v in t[goal])
                       for t in summary["trials"])
    if goal == "return":
        n = summary["episodes"]
        won = round(summary["success_rate"] * n)
        return (f"success rate {summary['success_rate']:.2f} ({won}/{n} test episodes with "
                f"return >= {summary['success_return']:g}) | mean return "
                f"{summary['return_mean']:.1f} over {n} test episodes | return per learner, "
                f"per start: {starts}")
    return (f"success rate {summary['success_rate']:.2f} | {goal} [s] per learner, per start: "
            f"{starts}")


# ---------------------------------------------------------------------------------- docking
def evaluate_docking(cfg: DictConfig, run_cfg: DictConfig, run_dir: Path) -> dict:
    """Greedy test runs of a docking checkpoint's lateral controllers on fresh simulations."""
    from torch_ctrl.experiments import docking

    state = load_checkpoint(Path(cfg.evaluate.checkpoint))["state"]["trainer"]
    duration = cfg.evaluate.trials * float(run_cfg.env.success_time)
    per_seed, gif = [], None
    for seed in cfg.evaluate.seeds:
        test_cfg = OmegaConf.merge(run_cfg, {"seed": seed, "env": {"duration": duration},
                                             "logger": {"progress_every": 0},
                                             "trainer": {"compile": False}})   # short, exact
        trainer, recorder, _, _ = docking.build_run(test_cfg)
        try:
            if trainer.learner is not None:
                trainer.learner.value.load_state_dict(state["value"])
                if trainer.model is not None and trainer.model.learns:
                    trainer.model.load_state_dict(state["model"])
            elif run_cfg.policy.name == "neurofuzzy":
                trainer.policy.load_state_dict(state["policy"])
        except (KeyError, RuntimeError) as exc:
            raise CheckpointError(f"checkpoint {cfg.evaluate.checkpoint} does not fit the run "
                                  f"config beside it: {exc}") from exc
        trainer.learn, trainer.noise = False, None
        if hasattr(trainer.policy, "controller"):
            trainer.policy.controller.epsilon = 0.0          # greedy neuro-fuzzy
        trainer.run()
        summary = docking.summarise(test_cfg, trainer, recorder)
        per_seed.append({"seed": seed, **{k: summary[k] for k in DOCKING_METRICS}})
        if len(per_seed) == 1:                   # the first seed's test run is drawn
            sim = min(cfg.evaluate.learner // trainer.env.learners_per_simulation,
                      int(run_cfg.population) - 1)
            gif = _docking_outputs(cfg, run_cfg, recorder, sim, run_dir)
    return {"trials": per_seed, **docking_means(per_seed),
            "gif": None if gif is None else str(gif)}


def docking_means(per_seed: list[dict]) -> dict:
    """The docking evaluation's metrics, means over seeds: windows inside the bounds (its
    ``success_rate``), failures per simulation, the last 400 s RMS ``e_p2p`` (m, the
    ``objective``, to minimise) and fuel (N s)."""
    inside = float(np.mean([r["windows_inside_bounds"] for r in per_seed]))
    rms = _mean_of_reached([r["last_400s"]["rms_e_p2p"] for r in per_seed])
    return {"success_rate": inside, "windows_inside_bounds": inside,
            "failures_per_simulation": float(np.mean([r["failures_per_simulation"]
                                                      for r in per_seed])),
            "trial_success_rate": float(np.mean([r["trial_success_rate"] for r in per_seed])),
            "rms_e_p2p": rms,
            "fuel_per_400s": _mean_of_reached([r["last_400s"]["fuel_per_400s"]
                                               for r in per_seed]),
            "objective": rms, "objective_direction": "minimize"}


def _mean_of_reached(values: list[float | None]) -> float | None:
    """The mean over seeds of a last-400 s metric, ``None`` where a seed's run did not reach
    400 s (its metric is ``None``)."""
    return None if any(v is None for v in values) else float(np.mean(values))


def _docking_outputs(cfg: DictConfig, run_cfg: DictConfig, recorder: DockingRecorder, sim: int,
                     run_dir: Path) -> Path | None:
    """Figures 7.9-7.11 (errors, rates, forces of the last 400 s) of simulation ``sim``'s test
    run, and its replay (``None`` without ``evaluate.gif``)."""
    from torch_ctrl.viz import docking as viz_docking
    t, traces = recorder.trace_arrays()
    if not len(t):
        return None
    logger = RunLogger(run_dir, tensorboard=False, save_png=True)
    for tag, fig in viz_docking.last_window_figures(t, traces, float(run_cfg.env.bounds.error),
                                                    float(run_cfg.env.bounds.rate),
                                                    learner=sim).items():
        logger.figure(f"figures/{tag}", fig)
    logger.close()
    if not cfg.evaluate.gif:
        return None
    return docking_gif(t, traces["e_real"][:, sim], traces["force"][:, sim],
                       float(run_cfg.env.bounds.error), float(run_cfg.env.thrust_max),
                       run_dir / "replay.gif", fps=cfg.evaluate.gif_fps)


def _mm(value: float | None) -> str:
    return "not reached" if value is None else f"{1e3 * value:.2f} mm"


def report_docking(summary: dict) -> str:
    """The result line of a docking evaluation: windows inside, failures, last 400 s RMS and
    fuel (means over seeds)."""
    fuel = summary["fuel_per_400s"]
    return (f"windows inside bounds {summary['windows_inside_bounds']:.3f} | failures per "
            f"simulation {summary['failures_per_simulation']:.2f} | last 400 s: RMS e_p2p "
            f"{_mm(summary['rms_e_p2p'])}, fuel "
            f"{'not reached' if fuel is None else f'{fuel:.0f} N s'} (mean over "
            f"{len(summary['trials'])} seed(s))")


EVALUATORS = {"ct": (evaluate_ct, report_ct), "docking": (evaluate_docking, report_docking)}


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Evaluate ``evaluate.checkpoint`` into ``run_dir``: summary, figures, replay, one result
    line. A checkpoint that cannot be read or does not fit its run's config is bad input
    (``ConfigError`` naming ``evaluate.checkpoint``)."""
    checkpoint = Path(cfg.evaluate.checkpoint)
    run_cfg = run_config(checkpoint)
    evaluator, report = EVALUATORS[run_cfg.task]
    try:
        results = evaluator(cfg, run_cfg, Path(run_dir))
    except CheckpointError as exc:
        raise ConfigError(f"evaluate.checkpoint={str(checkpoint)!r}: {exc}") from exc
    summary = {"task": "evaluate", "of": run_cfg.task, "checkpoint": str(checkpoint.resolve()),
               **results}
    write_json(Path(run_dir) / "summary.json", summary)
    print(f"evaluated {checkpoint}: {report(summary)}; replay {summary['gif']}", flush=True)
    return summary
