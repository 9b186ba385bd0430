"""Tune the CT learner on a Gymnasium id by the benchmark's own measure (docs/gym.md, "Tuning").

    python benchmarks/gym_tune.py [--env Pendulum-v1] [--base experiment=gym_pendulum]
        [--population 5] [--trials 15] [--threshold -200] [--episodes 10]
        [--variant NAME OVERRIDE ...] ...

Each variant (``--variant name key=value ...``; ``base``: none) trains one population, learner
``i`` at seed ``i`` (the same run as ``benchmarks/gym_vs_sac.py``'s seed ``i``: the population
contract), and after every trial tests every learner greedily on ``gym_vs_sac.py``'s 10
deterministic episodes. Reported per variant: each learner's environment steps to the first test
whose mean return reaches ``--threshold`` (``never`` within ``--trials``), their median, and the
last test's returns (a table after every variant has run; each trial's tests print as they
come), then per variant the share of all (learner, trial) tests at or above the threshold, the
best test and the mean test of the last 5 trials. ``--episodes`` (default 10, the benchmark's) fewer test episodes make the
tests cheaper; they never change the training (the tests draw nothing from the learners'
generators), but a mean over fewer episodes reaches a threshold at other steps than
``gym_vs_sac.py``'s. Last line: ``gym_tune_best: <variant> <median steps>``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from _common import compose_cfg, setup
from gym_vs_sac import EVAL_SEED
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.systems.gym import make_env


def population_test(trainer, env_id: str, episodes: int = 10) -> np.ndarray:
    """``(P,)``: each learner's mean return over the benchmark's ``episodes`` test episodes
    (greedy, eq. 3.20 without noise), all learners and episodes side by side."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv
    plant, value, policy, P = trainer.plant, trainer.learner.value, trainer.policy, trainer.P
    dtype = trainer.env.x.dtype
    vec = SyncVectorEnv([lambda: make_env(env_id) for _ in range(P * episodes)],
                        autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = vec.reset(seed=[EVAL_SEED + k for _ in range(P) for k in range(episodes)])
    ret, running = np.zeros(P * episodes), np.ones(P * episodes, dtype=bool)
    while running.any():
        x = plant.state(torch.as_tensor(obs, dtype=torch.float64)).to(dtype)
        x = x.view(P, episodes, -1).requires_grad_(True)
        with torch.enable_grad():
            (grad,) = torch.autograd.grad(value(x).sum(), x)
        with torch.no_grad():
            u = policy.act(x.detach(), grad, None).reshape(P * episodes, -1)
        obs, r, term, trunc, _ = vec.step(plant.action(u))
        ret += np.where(running, r, 0.0)
        running &= ~(term | trunc)
    vec.close()
    return ret.reshape(P, episodes).mean(1)


def run_variant(args, overrides: list[str]) -> dict:
    cfg = compose_cfg([*args.base, f"env.id={args.env}", f"population={args.population}",
                       "seed=0", f"trials={args.trials}", "learner.test_trial=false",
                       "trainer.compile=false", "logger=none", *overrides])
    first: list[int | None] = [None] * args.population
    tests: list[np.ndarray] = []            # (P,) per trial

    def after_trial(trainer, k: int) -> None:
        last = population_test(trainer, args.env, args.episodes)
        tests.append(last)
        steps = trainer.learner_steps // trainer.P       # trials of equal length (no ends)
        print(f"  trial {k + 1}, {steps} steps: tests {', '.join(f'{v:.0f}' for v in last)}",
              flush=True)
        for i, ret in enumerate(last):
            if first[i] is None and ret >= args.threshold:
                first[i] = steps
        if all(f is not None for f in first):
            trainer.request_stop("every learner reached the threshold")

    trainer, _ = build_run(cfg, callbacks=[after_trial])
    t = time.perf_counter()
    trainer.run()
    med = statistics.median([float("inf") if f is None else f for f in first])
    every = np.stack(tests)                                  # (trials, P)
    return {"first": first, "median": med, "last": every[-1].round().tolist(),
            "wall_s": time.perf_counter() - t, "best": float(every.max()),
            "share": float((every >= args.threshold).mean()),
            "last5": float(every[-5:].mean())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="Pendulum-v1")
    p.add_argument("--base", nargs="+", default=["experiment=gym_pendulum"])
    p.add_argument("--population", type=int, default=5)
    p.add_argument("--trials", type=int, default=15)
    p.add_argument("--threshold", type=float, default=-200.0)
    p.add_argument("--episodes", type=int, default=10, help="test episodes per learner")
    p.add_argument("--variant", nargs="+", action="append", default=None,
                   metavar="NAME [OVERRIDE ...]")
    args = p.parse_args()
    if args.episodes < 1:
        p.error(f"--episodes {args.episodes}: at least 1 test episode per learner")
    setup(threads=1)
    variants = args.variant or [["base"]]
    rows, stats, best = [], [], None
    for name, *overrides in variants:
        print(f"variant {name}:", flush=True)
        out = run_variant(args, overrides)
        steps = ", ".join("never" if f is None else str(f) for f in out["first"])
        med = "never" if out["median"] == float("inf") else f"{out['median']:.0f}"
        rows.append(f"| {name} | {' '.join(overrides) or '-'} | {steps} | {med} | "
                    f"{', '.join(f'{v:.0f}' for v in out['last'])} | {out['wall_s']:.0f} |")
        stats.append(f"{name}: {out['share']:.2f} of the (learner, trial) tests at or above "
                     f"{args.threshold:g}; best test {out['best']:.0f}; mean test of the last "
                     f"5 trials {out['last5']:.0f}")
        if best is None or out["median"] < best[1]:
            best = (name, out["median"])
    print("| variant | overrides | steps to threshold per learner | median | last test returns |"
          " wall s |\n| --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows), "", "\n".join(stats), sep="\n")
    print(f"gym_tune_best: {best[0]} {best[1]}")


if __name__ == "__main__":
    main()
