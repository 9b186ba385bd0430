"""Task ``ct``: the continuous-time learner (thesis chapter 3, Algorithm 3.1) on any plant.

The plant is ``env`` (``env=pendulum``, ``env=cartpole``, or a class of your own through
``env._target_``; docs/plants.md): the task builds the value, model, policy, exploration and
trainer from the plant's sizes and region, the same way for every plant, trains a population,
runs a greedy test trial (figure 5.4) and the final test (``env.test_episodes`` episodes per
learner: a Gymnasium plant's 10, each from its own reset seed; else the test trial) and
reports. ``python train.py`` is the thesis pendulum
(chapter 5).

A run is bounded by ``trials`` per learner or by ``trainer.env_steps`` environment steps per
learner (``CTTrainer.env_steps``), exactly one; ``eval.every`` runs the greedy test during
training (``_ct_eval``).

Outputs in the run directory: ``summary.json``, TensorBoard events in ``tb/`` (tags in
docs/pendulum.md and docs/config.md#budgets-evaluation-and-progress), ``progress.csv`` (a row
per trial and per evaluation), figures in ``figures/``, checkpoints ``checkpoint.pt`` (every
``logger.checkpoint_every`` trials, after each evaluation and at the end, written atomically) and
``best.pt`` (the best evaluation's). A resumed run writes into the same directory (train.py).
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from torch_ctrl import interrupt
from torch_ctrl.classic import lqr
from torch_ctrl.config import (flatten, require_bool, require_choice, require_int,
                               require_number, require_positive_int, select, torch_dtype)
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _ct_eval
from torch_ctrl.experiments import _final_test as final
from torch_ctrl.experiments import _fvi
from torch_ctrl.experiments import _plant
from torch_ctrl.experiments import _som_build as som_build
from torch_ctrl.experiments._legacy import checkpoint_config, comparable
from torch_ctrl.io import ProgressCSV, load_checkpoint, save_checkpoint, write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.som import settings as som_settings
from torch_ctrl.trainers.ct_trainer import CTTrainer
from torch_ctrl.viz import plant as viz

# the top-level config nodes this task reads (besides experiments.COMMON); see experiments/__init__
USES = ("env", "approximator", "model", "policy", "learner", "init", "logger", "monitor", "resume",
        "eval")
# config keys that may differ between a checkpoint and the run that resumes it
RESUMABLE = ("trials", "resume", "logger.", "trainer.")
NOISE_BLOCK_S = 20.0     # s of exploration draws a block, for a plant without a longest trial


def validate(cfg: DictConfig) -> None:
    """The plant's own key checks and protocol probe, then every learner key; each failure
    names its key (or the plant and its member). ``learner=fvi``: ``_fvi.validate``."""
    if select(cfg, "learner.kind") is not None:        # learner=fvi (learner=ct_td has none)
        require_choice(cfg, "learner.kind", ("fvi",))
        _fvi.validate(cfg)
        return
    plant = _plant.build_plant(cfg)
    build.validate_model(cfg, state_dim=plant.state_dim, action_dim=plant.action_dim)
    _plant.require_known_model(cfg, plant)
    _plant.require_resumable(cfg, plant)
    build.validate_approximator(cfg, "approximator", in_dim=plant.state_dim)
    build.require_goal(cfg, plant)
    build.validate_learner(cfg)
    build.validate_noise_filter(cfg, float(plant.dt))
    if require_choice(cfg, "init.kind", ("zero", "lqr")) == "lqr":
        if select(cfg, "init.floor") is not None:        # null: _plant.lqr_floor's default
            require_number(cfg, "init.floor")
        for key in ("grid_points", "iterations"):
            require_positive_int(cfg, f"init.{key}")
        require_int(cfg, "init.fit_seed", ge=0)
        _plant.require_lqr_start(cfg, plant)
    if select(cfg, "monitor") is not None:
        validate_monitor(cfg)
    build.validate_outputs(cfg)
    if build.validate_budget(cfg) is not None:
        require_trial_free(cfg)
    build.validate_eval(cfg)


def require_trial_free(cfg: DictConfig) -> None:
    """A run bounded by ``trainer.env_steps`` has no last trial: what counts trials up to it
    (the ``linear_decay`` exploration, SOM placement) is refused, naming the key."""
    steps = cfg.trainer.env_steps
    if cfg.policy.exploration.schedule == "linear_decay":
        raise ConfigError(f"policy.exploration.schedule=linear_decay decays over the run's "
                          f"trials: it needs a run bounded by trials, not trainer.env_steps="
                          f"{steps} (or use schedule=time_decay)")
    if str(cfg.approximator._target_).endswith("ScatteredNRBF"):
        raise ConfigError(f"approximator=nrbf_som places its centres up to the last trial: it "
                          f"needs a run bounded by trials, not trainer.env_steps={steps}")


def validate_monitor(cfg: DictConfig) -> None:
    """Checks of ``monitor`` (``monitor=som``)."""
    require_choice(cfg, "monitor.kind", ("som",))
    som_settings.validate(cfg, "monitor.map")
    for key in ("rows", "cols", "every", "max_samples"):
        require_positive_int(cfg, f"monitor.{key}")
    require_bool(cfg, "monitor.include_value")
    require_int(cfg, "monitor.learner", ge=0, lt=cfg.population,
                what="a learner index of the population")


def build_run(cfg: DictConfig, callbacks=None, record_trajectory: bool = False,
              shaped_start: bool = True) -> tuple[CTTrainer, list[torch.Generator]]:
    """Every object of a training run, wired into a trainer (nothing runs yet);
    ``shaped_start=False`` skips ``init=lqr``'s start where a checkpoint's weights replace it
    (a resumed run, an evaluation)."""
    dtype, device = torch_dtype(cfg), torch.device(cfg.device)
    P = cfg.population
    plant = _plant.build_plant(cfg)
    gens = build.generators(cfg.seed, P)
    model = build.build_model(cfg, plant, P, gens, dtype, device)
    value = build.build_approximator(cfg.approximator, P, plant.state_low, plant.state_high,
                                     plant.periodic, 1, gens, dtype, device,
                                     goal=build.goal_of(cfg, plant))
    if cfg.init.kind == "lqr" and shaped_start:
        err = build.lqr_start(_plant.with_lqr_floor(cfg, plant), plant, value)
        goal = list(lqr.design_model(plant).goal_state)
        print(f"init=lqr: every value starts at the LQR value at {goal} "
              f"(largest error {err:.3f} on its check states)", flush=True)
    learner = build.build_value_learner(cfg, value, plant.dt)
    policy = build.build_policy(cfg, plant, model)
    env = plant.trials(P, gens, dtype, device)
    missing = {plant.goal_name, "success", "duration", "return"} - set(env.metrics)
    if missing:
        raise ConfigError(f"plant {cfg.env._target_}: its trials' metrics {list(env.metrics)} "
                          f"lack {sorted(missing)}, which the ct task reports (docs/plants.md)")
    block = getattr(plant, "longest_trial_steps", round(NOISE_BLOCK_S / plant.dt))
    noise = build.build_noise(cfg, P, plant.action_dim, plant.dt, block, gens, dtype, device)
    steps = env_steps_budget(cfg)
    trainer = build.build_trainer(cfg, env, learner, policy, noise,
                                  trials=cfg.trials if steps is None else None, max_steps=steps,
                                  early_stop=cfg.learner.early_stop,
                                  record_trajectory=record_trajectory, plant=plant)
    for hook in callbacks or []:
        trainer.register("post_trial", hook)
    for hook in som_build.placement_callbacks(cfg, trainer):                   # nrbf_som
        trainer.register("post_learner_trial", hook, name="som_placement")
    return trainer, gens


def env_steps_budget(cfg: DictConfig) -> int | None:
    """``trainer.env_steps`` (the run's bound in environment steps per learner), or ``None``
    for a run bounded by ``trials``."""
    return OmegaConf.select(cfg, "trainer.env_steps")


def run_test_trial(trainer: CTTrainer) -> CTTrainer:
    """One trial per learner from the plant's nominal start (the pendulum's ``(pi, 0)``) with
    learning and exploration off (figure 5.4), its states and actions recorded."""
    return _ct_eval.test_trials(trainer, 1, record_trajectory=True)


def final_test(trainer: CTTrainer, test: CTTrainer, episodes: int) -> final.TestRun:
    """The final test of ``summary.json``'s ``final_*`` keys: the test trial ``test`` (one
    episode), or ``episodes`` greedy episodes per learner, episode ``k`` from seed
    ``_final_test.EPISODE_SEED + k`` (``_ct_eval.episode_tests``), each learner's metrics its
    means over them (a Gymnasium plant: issue 31's mean return of 10 episodes)."""
    if episodes == 1:
        return final.TestRun.of(test)
    return _ct_eval.mean_test(trainer.P, _ct_eval.episode_tests(trainer, episodes))


def first_success(success: torch.Tensor) -> list[int | None]:
    """1-based index of each learner's first successful trial (``None``: never)."""
    out = []
    for row in success:
        hits = (row == 1).nonzero()
        out.append(int(hits[0]) + 1 if len(hits) else None)
    return out


def median_first_success(first: list[int | None]) -> float | None:
    """Median first-success trial; learners that never succeeded count as infinitely late."""
    med = statistics.median([math.inf if f is None else f for f in first])
    return None if math.isinf(med) else float(med)


def _checkpoint_config(cfg: DictConfig) -> dict:
    return checkpoint_config(cfg, RESUMABLE)


def _save(path: Path, trainer: CTTrainer, gens: list[torch.Generator], cfg: DictConfig) -> None:
    state = {"trainer": trainer.state_dict(), "generators": [g.get_state() for g in gens],
             "env_steps_budget": env_steps_budget(cfg)}
    save_checkpoint(path, state, _checkpoint_config(cfg))


def require_same_bound(cfg: DictConfig, state: dict, trainer: CTTrainer) -> None:
    """A resumed run keeps its checkpoint's kind of bound (``trials`` or ``trainer.env_steps``),
    and a step budget no smaller than the steps it has run."""
    saved, steps = state.get("env_steps_budget"), env_steps_budget(cfg)
    if (saved is None) != (steps is None):
        was = f"trainer.env_steps={saved}" if saved is not None else "trials"
        now = f"trainer.env_steps={steps}" if steps is not None else "trials"
        raise ConfigError(f"resume={cfg.resume}: the run was bounded by {was}, this command by "
                          f"{now}: resume it with the same kind of bound")
    if steps is not None and steps < trainer.env_steps:
        raise ConfigError(f"trainer.env_steps={steps} is below the {trainer.env_steps} "
                          f"environment steps resume={cfg.resume} has run")


def progress_fields(goal: str, learns: bool) -> list[str]:
    """The columns of a ct run's ``progress.csv``: what a row is (``kind``: ``trial`` or
    ``eval``), where the run is, the trial's population means, the evaluation's."""
    trial = [goal, "duration", "success_rate", "ever_success_rate", "return", "td_rms",
             "value_mean", *(["model_rms"] if learns else [])]
    return ["kind", "trial", "env_steps", "wall_s", *dict.fromkeys(trial),
            *_ct_eval.fields(goal)]


def _compile_s(trainer: CTTrainer) -> float:
    """Seconds the trainer's step has spent compiling so far (0 eager)."""
    return trainer.compiled.compile_s or 0.0


class TrialReporter:
    """Trainer callback: per-trial TensorBoard scalars, progress lines and checkpoints. The
    learner-steps/s of a trial are its own steps over its own wall time, compile time left out
    (``compiled.Plan`` reports that once); after a compile, the first trial's count from the
    moment the compiled step was ready (``Plan.ready``: the eager probe and loading left out)."""

    def __init__(self, cfg: DictConfig, logger: RunLogger, run_dir: Path, goal: str,
                 unit: str = " s", progress: ProgressCSV | None = None) -> None:
        self.cfg, self.logger, self.run_dir, self.goal = cfg, logger, run_dir, goal
        self.unit = unit                  # of the goal metric (a Gymnasium plant's return: none)
        self.progress = progress          # progress.csv, a row per trial
        self.gens: list[torch.Generator] = []
        self._mark = (0, 0.0)             # (learner steps, wall s less compile) at the last report

    def start(self, trainer: CTTrainer) -> None:
        """Count the first trial's rate from here (a run's start, or its resume)."""
        self._mark = (trainer.learner_steps, trainer.elapsed - _compile_s(trainer))

    def _trial_rate(self, trainer: CTTrainer) -> float:
        """Learner-steps/s since the last report (or since the compiled step was ready, where
        that came later), compile time left out."""
        steps, wall = trainer.learner_steps, trainer.elapsed - _compile_s(trainer)
        ready = trainer.compiled.ready
        mark = ready if ready is not None and ready[1] > self._mark[1] else self._mark
        rate = (steps - mark[0]) / max(wall - mark[1], 1e-9)
        self._mark = (steps, wall)
        return rate

    def __call__(self, trainer: CTTrainer, k: int) -> None:
        h = trainer.history
        col = {name: h[name][:, k] for name in h.data}
        ever = (h["success"][:, : k + 1] == 1).any(1).double().mean().item()
        rate = self._trial_rate(trainer)
        step, env_steps = k + 1, trainer.env_steps
        means = {name: col[name].nanmean().item() for name in col}
        charts = {self.goal: means[self.goal], "duration": means["duration"],
                  "success_rate": means["success"], "ever_success_rate": ever,
                  "return": means["return"]}
        self.logger.scalars({
            **{f"charts/{name}": v for name, v in charts.items()},
            "charts/env_steps": env_steps,
            "losses/td_rms": means["td_rms"],
            "values/v_mean": means["value_mean"],
            "perf/learner_steps_per_s": rate,
        }, step)
        self.logger.scalars({f"env_steps/{name}": charts[name] for name in
                             (self.goal, "success_rate", "return")}, env_steps)
        if trainer.model.learns:
            self.logger.scalar("losses/model_rms", means["model_rms"], step)
        if self.progress is not None:
            learned = {"td_rms": means["td_rms"], "value_mean": means["value_mean"],
                       **({"model_rms": means["model_rms"]} if trainer.model.learns else {})}
            self.progress.write({"kind": "trial", "trial": step, "env_steps": env_steps,
                                 "wall_s": round(trainer.elapsed, 3), **charts, **learned})
        every = self.cfg.logger.progress_every
        if every and (step % every == 0 or step == trainer.trials):
            budget = f"/{trainer.trials}" if trainer.trials is not None else ""
            steps = f"{env_steps:,}" + (f"/{trainer.max_steps:,}" if trainer.trials is None
                                        else "")
            print(f"trial {step:4d}{budget} | success {col['success'].nanmean():.2f} "
                  f"(ever {ever:.2f}) | {self.goal} {col[self.goal].nanmean():5.2f}{self.unit} "
                  f"| TD rms {col['td_rms'].nanmean():.3f} | {steps} env steps | "
                  f"{rate:,.0f} learner-steps/s", flush=True)
        ck = self.cfg.logger.checkpoint_every
        if ck and step % ck == 0:
            _save(self.run_dir / "checkpoint.pt", trainer, self.gens, self.cfg)


def plant_name(plant) -> str:
    """The plant for the run's header: its environment id (a Gymnasium plant's
    ``Pendulum-v1``), else its class name (``Pendulum``, ``CartPole``, ...)."""
    name = getattr(plant, "id", None)
    return name if isinstance(name, str) else type(plant).__name__


def run(cfg: DictConfig, run_dir: Path) -> dict:
    if cfg.learner.get("kind") == "fvi":
        return _fvi.run(cfg, run_dir)
    logger = RunLogger(run_dir, tensorboard=cfg.logger.tensorboard, save_png=cfg.logger.figures)
    monitored = cfg.get("monitor") is not None
    trainer, gens = build_run(cfg, record_trajectory=monitored,
                              shaped_start=not cfg.get("resume"))
    plant = trainer.plant
    goal = plant.goal_name
    steps = env_steps_budget(cfg)
    if not cfg.get("resume"):                    # a new run's file (a resumed one appends)
        (run_dir / "progress.csv").unlink(missing_ok=True)
        (run_dir / "best.pt").unlink(missing_ok=True)     # an earlier run's, in this directory
    progress = ProgressCSV(run_dir / "progress.csv", progress_fields(goal, trainer.model.learns))
    reporter = TrialReporter(cfg, logger, run_dir, goal, getattr(plant, "goal_unit", " s"),
                             progress)
    reporter.gens = gens
    trainer.register("post_trial", reporter, name="reporter")
    if monitored:
        trainer.register("post_learner_trial", som_build.build_monitor(
            cfg, logger, trainer, plant.periodic), name="som_monitor")
    evaluation = build.validate_eval(cfg)
    if evaluation is not None:
        every, episodes = evaluation
        hook = _ct_eval.Evaluation(every, episodes, steps is not None, logger, progress,
                                   lambda path: _save(path, trainer, gens, cfg), run_dir)
        if steps is None:
            trainer.register("post_trial", hook, name="eval")
        else:
            trainer.register("interval", hook, name="eval", every=every)
    if cfg.get("resume"):
        state = load_checkpoint(Path(cfg.resume), _checkpoint_config(cfg),
                                normalise=comparable, resumable=RESUMABLE)["state"]
        trainer.load_state_dict(state["trainer"])
        require_same_bound(cfg, state, trainer)
        for g, s in zip(gens, state["generators"]):
            g.set_state(s)
        progress.rewind({"env_steps": trainer.env_steps, "trial": trainer.reported})
        print(f"resumed from {cfg.resume} at trial {trainer.reported}, env step "
              f"{trainer.env_steps:,}; writing into {where(run_dir, Path(cfg.resume))}",
              flush=True)
    P = cfg.population
    bound = f"{cfg.trials} trials" if steps is None else f"{steps:,} env steps per learner"
    print(f"{plant_name(plant)}: population {P}, {bound}, "
          f"{type(trainer.learner.value).__name__} value, {cfg.model.kind} model", flush=True)
    penalty = _plant.derived_penalty(cfg, plant)
    if penalty is not None:
        print(f"env.penalty_reward: none given, derived {penalty:.4g} at learner.tau_v="
              f"{cfg.learner.tau_v} (failing no better than holding the region's worst state; "
              f"docs/plants.md)", flush=True)
    _save(run_dir / "checkpoint.pt", trainer, gens, cfg)       # a good state to fall back on
    reporter.start(trainer)
    try:
        with interrupt.stopping(trainer) as stop:
            trainer.run()
    finally:
        logger.flush()
    _save(run_dir / "checkpoint.pt", trainer, gens, cfg)

    h = trainer.history
    first = first_success(h["success"])
    summary = {
        "task": "ct",
        "plant": str(cfg.env._target_),
        "population": P,
        "trials": cfg.trials if steps is None else None,      # None: bounded by env steps
        "trials_run": int(trainer.completed.max()),
        "env_steps": trainer.env_steps,                       # per learner
        "success_rate": sum(f is not None for f in first) / P,
        "first_success_trial": first,
        "first_success_trial_median": median_first_success(first),
        goal: [[None if math.isnan(v) else round(v, 4) for v in row] for row in
               (h[goal] if steps is None else h[goal][:, :int(trainer.completed.max())]
                ).tolist()],                   # a step-bounded history's spare slots left out
        "learner_steps_per_s": trainer.learner_steps / max(trainer.wall_s, 1e-9),
        "wall_s": trainer.wall_s,
        "status": ("interrupted" if stop.signal else "diverged" if trainer.diverged
                   else "ok"),
        "diverged": trainer.diverged,
    }
    if steps is not None:
        summary["env_steps_budget"] = steps
    if penalty is not None:
        summary["penalty_reward_derived"] = penalty
    if stop.signal:
        summary["interrupted_by"] = stop.signal
    if evaluation is not None:
        summary["eval_best"] = eval_best(hook, goal)
    x = cfg.trials if steps is None else trainer.env_steps     # eval/'s x-axis
    if cfg.learner.test_trial:
        test = run_test_trial(trainer)
        summary[f"test_{goal}"] = [v if math.isfinite(v) else None
                                    for v in test.history[goal][:, 0].tolist()]
        summary["test_success_rate"] = float(test.history["success"][:, 0].mean())
        episodes = _plant.test_episodes(cfg)
        summary.update(final.summary(plant, final_test(trainer, test, episodes)))
        summary["final_test_episodes"] = episodes
        logger.scalar(f"eval/test_{goal}", float(test.history[goal][:, 0].mean()), x)
        logger.scalar("eval/test_success_rate", summary["test_success_rate"], x)
    # for sweeps (conf/hydra/sweeper/): the end-of-training test where it ran, not the first
    # successes of the exploring trials (issue 31: a sweep optimises what exists at the end)
    summary["objective"] = summary.get("final_held_rate", summary["success_rate"])
    summary["objective_direction"] = "maximize"
    write_json(run_dir / "summary.json", summary)       # before the figures: kept if they fail
    if cfg.learner.test_trial and cfg.logger.figures:
        figures(logger, trainer, test, x)
    logger.hparams(flatten(cfg), {"success_rate": summary["success_rate"]})
    logger.close()
    print(result_line(summary, _compile_s(trainer)), flush=True)
    return summary


def where(run_dir: Path, checkpoint: Path) -> str:
    """Where a resumed run writes: its checkpoint's own run directory (train.py's default), or
    another one, both named."""
    if run_dir.resolve() == checkpoint.resolve().parent:
        return f"its run directory {run_dir}"
    return f"{run_dir} (the checkpoint's run is {checkpoint.parent})"


def eval_best(hook: _ct_eval.Evaluation, goal: str) -> dict | None:
    """``summary.json``'s ``eval_best``: the best evaluation's held rate and goal metric (its
    state is ``best.pt``), ``None`` before any evaluation."""
    if hook.best is None:
        return None
    held, value = hook.best
    return {"held_rate": held, goal: value if math.isfinite(value) else None,
            "evaluations": hook.count}


def result_line(summary: dict, compile_s: float) -> str:
    """The run's last line: the end-of-training test (``_final_test.headline``) where there is
    one, then success, median first success, the overall rate (with the compile time it
    includes), wall time, and how far an interrupted run got."""
    med = summary["first_success_trial_median"]
    compiled = f", incl. {compile_s:.1f} s compile" if compile_s else ""
    interrupted = ""
    if summary["status"] == "interrupted":
        done = (f"{summary['trials_run']}/{summary['trials']} trials"
                if summary.get("env_steps_budget") is None else
                f"{summary['env_steps']:,}/{summary['env_steps_budget']:,} env steps")
        interrupted = f" (interrupted after {done})"
    lead = f"{final.headline(summary)} | " if "final_held" in summary else ""
    return (f"{lead}success_rate {summary['success_rate']:.2f} | median first success trial "
            f"{'none' if med is None else f'{med:g}'} | {summary['learner_steps_per_s']:,.0f} "
            f"learner-steps/s overall{compiled} | {summary['wall_s']:.1f} s{interrupted}")


def gain_row(plant) -> int:
    """The row of ``df/du`` the learned-gain figure shows: the plant's ``gain_row``, else the
    state derivative the first action moves most at the nominal start."""
    if hasattr(plant, "gain_row"):
        return plant.gain_row
    x = torch.as_tensor(plant.initial_state(None), dtype=torch.float64)[None]
    return int(viz.jacobian_u(plant, x).abs().argmax())


def figures(logger: RunLogger, trainer: CTTrainer, test: CTTrainer, step: int,
            learner: int = 0) -> None:
    """Figures 5.2-5.5 of learner ``learner``: its value over the plant's value plane with its
    test trial, the time in the goal per trial, the test trial's states and actions, and a
    learned model's gain against the plant's own."""
    plant = trainer.plant
    steps = final.test_steps(final.TestRun.of(test), learner, plant.dt)
    states = torch.stack([x[learner] for x, _ in test.trajectory[:steps]])
    actions = torch.stack([u[learner] for _, u in test.trajectory[:steps]])
    goal = plant.goal_name
    logger.figure("figures/value_function",
                  viz.value_function(trainer.learner.value, learner, plant, states), step)
    ran = trainer.history[goal][:, :max(1, int(trainer.completed.max()))]   # no spare slots
    logger.figure(f"figures/{goal}", viz.time_in_goal(ran, plant.success_time, goal), step)
    logger.figure("figures/test_trial", viz.test_trial(states, plant.dt, plant, learner), step)
    logger.figure("figures/test_action", viz.actions(actions, plant.dt, plant.u_max,
                                                     viz.action_label(plant), learner), step)
    model = trainer.model
    if model.learns and hasattr(plant, "f"):
        row = gain_row(plant)

        def gain(states: torch.Tensor) -> torch.Tensor:               # this learner's gain
            x = states.to(trainer.env.x)[None].expand(trainer.P, -1, -1)
            return model.gain(x)[learner, :, row, 0]
        logger.figure("figures/model_gain", viz.model_gain(gain, viz.true_gain(plant, row),
                                                           plant, row), step)
