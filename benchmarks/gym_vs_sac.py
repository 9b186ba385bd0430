"""The continuous-time learners beside SAC on a Gymnasium id (issues 20, 32; docs/gym.md,
docs/fvi.md).

    python benchmarks/gym_vs_sac.py --env Pendulum-v1 [--seeds 0 1 2 3 4] [--ctrl-steps 20000]
        [--sac-steps 20000] [--fvi-steps 3000] [--eval-every 200] [--only ctrl fvi sac]
        [--ctrl experiment=gym_pendulum] [--fvi experiment=gym_pendulum_fvi]
        [--json PATH] [--replot PATH ...] [--figure PATH]

For each seed, the CT learner (``python train.py <--ctrl>``'s config, population 1, seed ``s``:
learner ``i`` of the ``ct`` task's population is this run at seed ``s + i``), fitted value
iteration on a model fitted to its own transitions (``--fvi``'s config, ``model=fitted``, its
acting bounded by ``--fvi-steps``; tested after every iteration, the last iterations plan on the
final model) and Stable-Baselines3 SAC train on the id; every ``--eval-every`` environment steps both are tested
on the same 10 deterministic episodes (copy ``k`` reset with seed ``10_000 + k``; the greedy
action: the CT learner without exploration, SAC's mean action). Reported: environment steps and
wall seconds of training to the first test whose mean return reaches each threshold (``--thresholds``,
default: Pendulum-v1 -200 and -150; MountainCarContinuous-v0 90; the two DMC swing-ups 800). Test
episodes count in neither, nor does building the learner. Every learner runs its whole budget
(``--ctrl-steps``, ``--sac-steps``; FVI its preset's iterations, acting up to ``--fvi-steps``):
a run that stopped at its first success would report no result. The final return of a run: the
mean of its last 5 tests (issue 32).

SAC's hyperparameters are rl-baselines3-zoo's for the id where it has them
(hyperparams/sac.yml, commit 00128b5: Pendulum-v1 ``learning_rate 1e-3``, ``n_timesteps 2e4``,
the rest Stable-Baselines3's defaults; MountainCarContinuous-v0 its tuned set below), else
Stable-Baselines3's defaults. One thread each (``torch.set_num_threads(1)``), one run after the
other. Results go to ``--json`` after every run (``--replot`` redraws the table and figure from
one or more such files, merging their runs, and writes the merge to ``--json`` where given: the
two arms may run as two processes). The figure: ``--figure``, else
``docs/figures/gym_vs_sac_<id>.png`` (a ``dm_control/`` id by its task's name). Last line:
``gym_vs_sac_<id>_median_steps_to_<first threshold>: ctrl=<v> sac=<v>``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from _common import ROOT, compose_cfg, setup  # noqa: E402
from torch_ctrl.ct.fvi import value_and_gradient  # noqa: E402
from torch_ctrl.experiments import _fvi  # noqa: E402
from torch_ctrl.experiments.ct import build_run  # noqa: E402
from torch_ctrl.systems.gym import make_env  # noqa: E402

EVAL_SEED = 10_000
THRESHOLDS = {"Pendulum-v1": [-200.0, -150.0], "MountainCarContinuous-v0": [90.0],
              "dm_control/cartpole-swingup-v0": [800.0], "dm_control/pendulum-swingup-v0": [800.0]}
FVI = {"Pendulum-v1": ["experiment=gym_pendulum_fvi"]}
LAST = 5          # tests whose mean is a run's final return
CTRL = {"Pendulum-v1": ["experiment=gym_pendulum"],
        "MountainCarContinuous-v0": ["experiment=gym_mountaincar"],
        "dm_control/cartpole-swingup-v0": ["experiment=dmc_cartpole_swingup"],
        "dm_control/pendulum-swingup-v0": ["experiment=dmc_pendulum_swingup"]}
# rl-baselines3-zoo, hyperparams/sac.yml (commit 00128b5), by id; n_timesteps is the budget
ZOO = {"Pendulum-v1": {"n_timesteps": 20_000, "learning_rate": 1e-3},
       "MountainCarContinuous-v0": {
           "n_timesteps": 50_000, "learning_rate": 3e-4, "buffer_size": 50_000,
           "batch_size": 512, "ent_coef": 0.1, "train_freq": 32, "gradient_steps": 32,
           "gamma": 0.9999, "tau": 0.01, "learning_starts": 0, "use_sde": True,
           "policy_kwargs": {"log_std_init": -3.67, "net_arch": [64, 64]}}}


# ----------------------------------------------------------------------------- testing
def test_return(env_id: str, act, episodes: int = 10) -> float:
    """Mean return of ``episodes`` deterministic test episodes of ``act(obs (N, d)) -> action
    (N, m)``, run side by side (copy ``k`` reset with seed ``EVAL_SEED + k``); each copy's
    first episode counts."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv
    vec = SyncVectorEnv([lambda: make_env(env_id) for _ in range(episodes)],
                        autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = vec.reset(seed=[EVAL_SEED + k for k in range(episodes)])
    ret, running = np.zeros(episodes), np.ones(episodes, dtype=bool)
    while running.any():
        obs, r, term, trunc, _ = vec.step(act(obs))
        ret += np.where(running, r, 0.0)
        running &= ~(term | trunc)
    vec.close()
    return float(ret.mean())


class Clock:
    """Training steps and wall seconds with the tests left out; records each test and the
    first step and time each threshold was reached."""

    def __init__(self, thresholds: list[float]) -> None:
        self.thresholds, self.curve = thresholds, []
        self.reached: dict[str, dict | None] = {str(t): None for t in thresholds}
        self.start, self.tests_s = time.perf_counter(), 0.0

    def test(self, steps: int, run_test) -> None:
        """Run ``run_test()`` (its time left out), recording the thresholds it reaches."""
        wall = time.perf_counter() - self.start - self.tests_s
        t = time.perf_counter()
        ret = run_test()
        self.tests_s += time.perf_counter() - t
        self.curve.append((steps, ret))
        print(f"  test at {steps} steps ({wall:.1f} s): mean return {ret:.1f}", flush=True)
        for thr in self.thresholds:
            if ret >= thr and self.reached[str(thr)] is None:
                self.reached[str(thr)] = {"steps": steps, "wall_s": wall}


# ----------------------------------------------------------------------------- CT learner
def ctrl_act(trainer):
    """The CT learner's greedy action on a batch of observations (eq. 3.20, no noise)."""
    plant, value, policy = trainer.plant, trainer.learner.value, trainer.policy
    dtype = trainer.env.x.dtype

    def act(obs: np.ndarray) -> np.ndarray:
        x = plant.state(torch.as_tensor(obs, dtype=torch.float64)).to(dtype)[None]
        x.requires_grad_(True)
        with torch.enable_grad():
            (grad,) = torch.autograd.grad(value(x).sum(), x)
        with torch.no_grad():
            return plant.action(policy.act(x.detach(), grad, None)[0])
    return act


def ctrl_run(env_id: str, seed: int, args) -> dict:
    """The CT learner at ``seed`` for its budget."""
    cfg = compose_cfg([*args.ctrl, f"env.id={env_id}", "population=1", f"seed={seed}",
                       "trials=100000", "learner.test_trial=false", "logger=none",
                       "trainer.compile=false"])     # eager: a compile would count in its time
    clock = Clock(args.thresholds)
    trainer, _ = build_run(cfg)
    act = ctrl_act(trainer)

    def every_steps(trainer, tr) -> None:
        steps = trainer.learner_steps
        if steps % args.eval_every == 0 or steps >= args.ctrl_steps:
            clock.test(steps, lambda: test_return(env_id, act))
            if steps >= args.ctrl_steps:
                trainer.request_stop("benchmark: budget spent")
    trainer.register("post_step", every_steps, name="benchmark_tests")
    clock.start = time.perf_counter()
    trainer.run()
    return {"curve": clock.curve, "reached": clock.reached, "steps": trainer.learner_steps,
            "diverged": bool(trainer.diverged)}


# ----------------------------------------------------------------------------- FVI
def fvi_run(env_id: str, seed: int, args) -> dict:
    """Fitted value iteration on a fitted model at ``seed``: its preset's iterations, acting up
    to ``--fvi-steps``, a test after every iteration."""
    cfg = compose_cfg([*args.fvi, f"env.id={env_id}", "population=1", f"seed={seed}",
                       f"trainer.env_steps={args.fvi_steps}", "learner.test_every=0",
                       "logger=none"])
    clock = Clock(args.thresholds)
    trainer, _, policy = _fvi.build_run(cfg)
    plant, dtype = trainer.plant, next(trainer.value.parameters()).dtype

    def act(obs: np.ndarray) -> np.ndarray:
        x = plant.state(torch.as_tensor(obs, dtype=torch.float64)).to(dtype)[None]
        _, grad = value_and_gradient(trainer.value, x)
        with torch.no_grad():
            return plant.action(policy.act(x, grad)[0])

    trainer.test = None                                # the benchmark's own tests
    trainer.register("post_iteration", lambda tr, k: clock.test(
        tr.experience.env_steps, lambda: test_return(env_id, act)), name="benchmark_tests")
    clock.start = time.perf_counter()
    trainer.run()
    return {"curve": clock.curve, "reached": clock.reached, "steps": trainer.experience.env_steps}


# ----------------------------------------------------------------------------- SAC
def sac_run(env_id: str, seed: int, args) -> dict:
    """SAC (rl-baselines3-zoo's settings for the id) at ``seed`` for its budget."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    kwargs = {k: v for k, v in ZOO.get(env_id, {}).items() if k != "n_timesteps"}
    clock = Clock(args.thresholds)

    class Tests(BaseCallback):
        def _on_step(self) -> bool:
            n = self.num_timesteps
            if n % args.eval_every and n != args.sac_steps:   # (train_freq may step past it)
                return True
            act = lambda obs: self.model.predict(obs, deterministic=True)[0]  # noqa: E731
            clock.test(n, lambda: test_return(env_id, act))
            return True

    model = SAC("MlpPolicy", make_env(env_id), seed=seed, verbose=0, **kwargs)
    clock.start = time.perf_counter()
    model.learn(args.sac_steps, callback=Tests())
    return {"curve": clock.curve, "reached": clock.reached, "steps": model.num_timesteps}


# ----------------------------------------------------------------------------- report
def median(values: list) -> float | None:
    """Median over seeds, a seed that never reached counting as infinitely late (no seeds:
    ``None``)."""
    if not values:
        return None
    med = statistics.median([float("inf") if v is None else v for v in values])
    return None if med == float("inf") else med


def table(results: dict, env_id: str, thresholds: list[float], budgets: dict) -> str:
    lines = [f"`{env_id}`: environment steps and wall seconds (training only) to the first "
             f"test mean return >= threshold, per seed; median over seeds (a seed that did not "
             f"reach counts as never).", "",
             "| learner | budget (steps) | threshold | steps per seed | median steps | "
             "wall s per seed | median wall s |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name in LABEL:
        runs = results.get(name, {})
        if not runs:
            continue
        for thr in thresholds:
            hits = [runs[s]["reached"][str(thr)] for s in sorted(runs, key=int)]
            steps = [h["steps"] if h else None for h in hits]
            wall = [h["wall_s"] if h else None for h in hits]
            ms, mw = median(steps), median(wall)
            lines.append(
                f"| {LABEL[name]} | {budgets[name]:,} | {thr:g} | "
                f"{', '.join('never' if s is None else f'{s:,}' for s in steps)} | "
                f"{'never' if ms is None else f'{ms:,.0f}'} | "
                f"{', '.join('never' if w is None else f'{w:.1f}' for w in wall)} | "
                f"{'never' if mw is None else f'{mw:.1f}'} |")
    return "\n".join(lines)


LABEL = {"ctrl": "CT learner", "fvi": "FVI, fitted model", "sac": "SAC"}


def final_returns(results: dict, budgets: dict) -> str:
    """Per learner and seed the final return (the mean of the last ``LAST`` tests), with the
    interquartile mean over seeds and its 95% percentile-bootstrap interval (rliable's
    ``aggregate_iqm``, written out: benchmarks/fvi_table.py)."""
    from fvi_table import iqm_interval
    lines = [f"Final return (mean of the last {LAST} tests of 10 episodes), per seed:", "",
             "| learner | budget (steps) | final return per seed | IQM [95% CI] |",
             "| --- | --- | --- | --- |"]
    for name in LABEL:
        runs = results.get(name, {})
        if not runs:
            continue
        finals = [float(np.mean([r for _, r in runs[s]["curve"][-LAST:]]))
                  for s in sorted(runs, key=int)]
        mid, lo, hi = iqm_interval(np.array(finals))
        lines.append(f"| {LABEL[name]} | {budgets[name]:,} | "
                     f"{', '.join(f'{f:.1f}' for f in finals)} | {mid:.1f} [{lo:.1f}, {hi:.1f}] |")
    return "\n".join(lines)


def figure(results: dict, env_id: str, thresholds: list[float], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, colour in (("ctrl", "tab:blue"), ("fvi", "tab:green"), ("sac", "tab:orange")):
        for k, s in enumerate(sorted(results.get(name, {}), key=int)):
            steps, ret = zip(*results[name][s]["curve"])
            ax.plot(steps, ret, color=colour, alpha=0.7, lw=1,
                    label=LABEL[name] if k == 0 else None)
    for thr in thresholds:
        ax.axhline(thr, color="grey", ls=":", lw=1)
    ax.set_xlabel("environment steps (training)")
    ax.set_ylabel("mean return, 10 test episodes")
    ax.set_title(env_id)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="Pendulum-v1")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--thresholds", type=float, nargs="+", default=None)
    p.add_argument("--ctrl", nargs="+", default=None, help="the CT learner's overrides")
    p.add_argument("--ctrl-steps", type=int, default=20_000)
    p.add_argument("--fvi", nargs="+", default=None, help="the FVI learner's overrides")
    p.add_argument("--fvi-steps", type=int, default=3000)
    p.add_argument("--sac-steps", type=int, default=None, help="default: the zoo's n_timesteps")
    p.add_argument("--eval-every", type=int, default=200)
    p.add_argument("--only", nargs="+", choices=list(LABEL), default=list(LABEL))
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--replot", type=Path, nargs="+", default=None,
                   help="redraw from these --json files (their runs merged)")
    p.add_argument("--figure", type=Path, default=None)
    args = p.parse_args()
    setup(threads=1)
    args.thresholds = args.thresholds or THRESHOLDS.get(args.env) or p.error(
        f"--thresholds: none known for {args.env}")
    args.ctrl = args.ctrl or CTRL.get(args.env) or ["env=gym", "model=affine"]
    args.fvi = args.fvi or FVI.get(args.env) or ["env=gym", "learner=fvi", "model=fitted",
                                                 "approximator=mlp"]
    args.sac_steps = args.sac_steps or ZOO.get(args.env, {}).get("n_timesteps", 100_000)
    if args.replot:
        results, budgets = {}, {}
        for path in args.replot:
            saved = json.loads(path.read_text())
            for name, runs in saved["results"].items():
                results.setdefault(name, {}).update(runs)
                budgets[name] = saved["budgets"][name]
            args.ctrl = saved.get("ctrl", args.ctrl)
        if args.json:        # the merge, one file (docs/figures keeps these)
            args.json.write_text(json.dumps({"env": args.env, "budgets": budgets,
                                             "ctrl": args.ctrl, "results": results}))
    else:
        results, budgets = {}, {}
        if args.json and args.json.exists():                        # runs of an earlier call
            saved = json.loads(args.json.read_text())
            results, budgets = saved["results"], saved["budgets"]
        asked = {"ctrl": args.ctrl_steps, "fvi": args.fvi_steps, "sac": args.sac_steps}
        budgets.update({name: asked[name] for name in args.only})
        for name in args.only:
            for seed in args.seeds:
                run = {"ctrl": ctrl_run, "fvi": fvi_run, "sac": sac_run}[name]
                out = run(args.env, seed, args)
                results.setdefault(name, {})[str(seed)] = out
                print(f"{LABEL[name]} seed {seed}: {out['reached']} ({out['steps']} steps)",
                      flush=True)
                if args.json:
                    args.json.write_text(json.dumps({"env": args.env, "budgets": budgets,
                                                     "ctrl": args.ctrl, "results": results}))
    print(table(results, args.env, args.thresholds, budgets))
    print()
    print(final_returns(results, budgets))
    fig = args.figure or ROOT / "docs" / "figures" / (     # dm_control/...: the task's name
        "gym_vs_sac_" + args.env.split("/")[-1].replace("-", "_").lower() + ".png")
    figure(results, args.env, args.thresholds, fig)
    print(f"figure: {fig}")
    thr = args.thresholds[0]
    meds = {name: median([r["reached"][str(thr)] and r["reached"][str(thr)]["steps"]
                          for r in results.get(name, {}).values()]) for name in LABEL}
    tag = args.env.split("/")[-1]
    print(f"gym_vs_sac_{tag}_median_steps_to_{thr:g}: "
          + " ".join(f"{name}={meds[name]}" for name in LABEL))


if __name__ == "__main__":
    main()
