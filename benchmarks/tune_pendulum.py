"""Tuning at scale: search the thesis pendulum's learning parameters with the population (issue 13).

    python benchmarks/tune_pendulum.py [--settings 256] [--seeds-per-setting 4] [--trials 12]
        [--top 8] [--validation-seeds 16] [--test-seeds 32] [--seed 0]

1. Search: ``--settings`` random settings of ``(eta_v, kappa, c, sigma_0, tau_n)`` (log-uniform
   around the thesis values, ``kappa <= tau_v``), each on ``--seeds-per-setting`` seeds, trained
   as ONE population of ``settings x seeds`` learners (seeds 0 ...); score: median first-success
   trial over its seeds (never = ``trials + 1``), then the mean.
2. Validation: the ``--top`` settings again, on ``--validation-seeds`` new seeds (10000 ...),
   each through the config (``python train.py`` overrides); the best median wins.
3. Test: the winner and the thesis preset on ``--test-seeds`` seeds used nowhere before (20000 ...),
   through the config: the held-out median first success of both.

The search sets the per-learner values on the built learner, policy and noise (the config takes a
per-learner list for ``eta_v`` only); the backward-Euler forms of the thesis (``learner.integrator
=euler``, ``exploration.discretisation=euler``) are required for that. Prints the tables, the
winner's overrides, and last ``tune_pendulum_heldout_median: thesis=<m> tuned=<m>``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
import torch

from _common import compose_cfg, setup, train_population  # noqa: E402
from torch_ctrl.experiments.pendulum import build_run, first_success  # noqa: E402

THESIS = {"eta_v": 50.0, "kappa": 0.1, "c": 0.1, "sigma_0": 0.5, "tau_n": 0.5}
RANGES = {"eta_v": (10.0, 250.0), "kappa": (0.02, 0.5), "c": (0.02, 0.5),
          "sigma_0": (0.1, 2.0), "tau_n": (0.1, 2.0)}
KEYS = {"eta_v": "learner.eta_v", "kappa": "learner.kappa", "c": "policy.c",
        "sigma_0": "policy.exploration.sigma_0", "tau_n": "policy.exploration.tau_n"}


def sample(n: int, seed: int) -> list[dict[str, float]]:
    """``n`` log-uniform settings (3 significant digits), the thesis setting first."""
    rng = np.random.default_rng(seed)
    out = [dict(THESIS)]
    while len(out) < n:
        out.append({k: float(f"{math.exp(rng.uniform(math.log(lo), math.log(hi))):.3g}")
                    for k, (lo, hi) in RANGES.items()})
    return out


def overrides(setting: dict[str, float]) -> list[str]:
    return [f"{KEYS[k]}={v}" for k, v in setting.items()]


def set_per_learner(trainer, values: dict[str, torch.Tensor], dt: float) -> None:
    """Give learner ``i`` the setting ``values[k][i]`` (the Euler forms of eq. 3.28-3.31 and of
    the noise filter 3.37, as ``ValueLearner`` and ``FilteredNoise`` build them)."""
    learner, policy, noise = trainer.learner, trainer.policy, trainer.noise
    ref = learner.params[0]
    t = {k: v.to(ref) for k, v in values.items()}
    learner.eta_v = t["eta_v"].clone()
    shape = (-1,) + (1,) * (ref.dim() - 1)
    learner.trace_decay = (1 - dt / t["kappa"]).view(shape)
    policy.c = t["c"][:, None]
    noise.sigma_0 = t["sigma_0"]
    noise.keep, noise.gain = (1 - dt / t["tau_n"])[:, None], (dt / t["tau_n"])[:, None]


def search(settings: list[dict], seeds: int, trials: int) -> list[dict]:
    """All settings x seeds as one population; per setting its first-success trials."""
    P = len(settings) * seeds
    cfg = compose_cfg([f"population={P}", "seed=0", f"trials={trials}",
                       "learner.test_trial=false", "learner.early_stop=true"])
    if cfg.learner.integrator != "euler" or cfg.policy.exploration.discretisation != "euler":
        raise SystemExit("the search needs learner.integrator=euler and "
                         "policy.exploration.discretisation=euler")
    trainer, _ = build_run(cfg)
    values = {k: torch.tensor([s[k] for s in settings for _ in range(seeds)],
                              dtype=torch.float64) for k in THESIS}
    set_per_learner(trainer, values, float(cfg.env.dt))
    start = time.perf_counter()
    trainer.run()
    wall = time.perf_counter() - start
    first = first_success(trainer.history["success"])
    print(f"search: {len(settings)} settings x {seeds} seeds = population {P}, {trials} trials, "
          f"{wall:.0f} s ({trainer.learner_steps / wall:,.0f} learner-steps/s)", flush=True)
    out = []
    for k, s in enumerate(settings):
        f = [trials + 1 if v is None else v for v in first[k * seeds:(k + 1) * seeds]]
        out.append({"setting": s, "first": f, "median": statistics.median(f),
                    "mean": statistics.fmean(f)})
    return out


def held_out(setting: dict, population: int, seed: int, trials: int) -> dict:
    r = train_population([f"population={population}", f"seed={seed}", f"trials={trials}",
                          "learner.test_trial=false", "learner.early_stop=true",
                          *overrides(setting)])
    return {"median": r["first_success_median"], "success_rate": r["success_rate"],
            "wall_s": r["wall_s"]}


def _fmt(s: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in s.items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", type=int, default=256)
    ap.add_argument("--seeds-per-setting", type=int, default=4)
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--validation-seeds", type=int, default=16)
    ap.add_argument("--test-seeds", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0, help="seed of the random settings")
    args = ap.parse_args()
    setup()
    ranked = sorted(search(sample(args.settings, args.seed), args.seeds_per_setting,
                           args.trials), key=lambda r: (r["median"], r["mean"]))
    thesis_rank = next(i for i, r in enumerate(ranked) if r["setting"] == THESIS) + 1
    print(f"thesis setting ranks {thesis_rank} of {len(ranked)} in the search")
    print("\n| search rank | setting | search median (mean) | validation median "
          f"({args.validation_seeds} seeds) |")
    print("| ---: | --- | ---: | ---: |")
    validated = []
    for i, r in enumerate(ranked[:args.top]):
        v = held_out(r["setting"], args.validation_seeds, 10000, args.trials)
        validated.append((v["median"] if v["median"] is not None else math.inf, i, r))
        print(f"| {i + 1} | {_fmt(r['setting'])} | {r['median']:g} ({r['mean']:.2f}) | "
              f"{v['median']} |", flush=True)
    _, _, best = min(validated, key=lambda t: (t[0], t[1]))
    winner = best["setting"]
    print(f"\nwinner: {' '.join(overrides(winner))}")
    print(f"\n| held-out test ({args.test_seeds} seeds from 20000, {args.trials} trials) | "
          "median first success | success rate | wall [s] |")
    print("| --- | ---: | ---: | ---: |")
    result = {}
    for name, s in (("thesis", THESIS), ("tuned", winner)):
        r = result[name] = held_out(s, args.test_seeds, 20000, args.trials)
        print(f"| {name}: {_fmt(s)} | {r['median']} | {r['success_rate']:.2f} | "
              f"{r['wall_s']:.0f} |", flush=True)
    print(f"tune_pendulum_heldout_median: thesis={result['thesis']['median']} "
          f"tuned={result['tuned']['median']}")


if __name__ == "__main__":
    main()
