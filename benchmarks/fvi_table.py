"""End-of-training results of both learners on the pendulum, the cart-pole and DeepMind Control's
cart-pole (docs/fvi.md).

    python benchmarks/fvi_table.py [--only NAME ...] [--population 16] [--seed 0]
        [--out outputs/fvi_table.json]

Each row is one ``python train.py`` preset (the overrides printed beside it), run through the
library's own task on 16 learners (seeds ``seed .. seed + 15``; the DeepMind Control rows 5).
Printed per row: the final greedy test of every learner (``t_up`` of a 20 s trial from the
standard start, ``*`` where it holds: to the time limit, upright at the end, at least 15 s up;
DeepMind Control: the return, the mean of the test's episodes), the number that hold, the
interquartile mean of the final score over learners with its 95% percentile-bootstrap interval
(rliable's ``aggregate_iqm`` and interval, written out here: rliable 1.2 pins arch 5.3, whose
import fails under pandas >= 2.2; one task, so its stratified bootstrap is the plain one), the
training seconds, and for fitted value iteration the share of the
greedy tests of the last 20 iterations that hold. The JSON file keeps every summary.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from torch_ctrl import experiments

CONF = Path(__file__).resolve().parents[1] / "conf"
ROWS = {
    "pendulum TD (thesis)": ["experiment=pendulum_thesis"],
    "pendulum FVI": ["experiment=pendulum_fvi"],
    "cart-pole TD (LQR start), 100 trials": ["experiment=cartpole_swingup", "trials=100"],
    "cart-pole TD, goal-peaked, 100 trials": ["experiment=cartpole_swingup", "trials=100",
                                              "approximator=goal_peaked", "init=zero"],
    "cart-pole TD, goal-peaked, eta_v 0.03, 100 trials": [
        "experiment=cartpole_swingup", "trials=100", "approximator=goal_peaked", "init=zero",
        "learner.eta_v=0.03"],
    "cart-pole FVI": ["experiment=cartpole_fvi"],
    "cart-pole FVI, V* fixed": ["experiment=cartpole_fvi", "approximator.learn_peak=false"],
    "DMC cart-pole TD (LQR start)": ["experiment=dmc_cartpole_swingup", "population=5"],
    "DMC cart-pole FVI (design model)": ["experiment=dmc_cartpole_fvi", "population=5"],
}
LAST = 20         # iterations over which FVI's keeping is measured
FLOOR = {"t_up": 0.0}   # a diverged learner's score: no time up (a return: left out, NaN)


def run(overrides: list[str]) -> dict:
    """The summary of ``python train.py <overrides>`` (no figures, no TensorBoard)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, "logger.figures=false",
                                           "logger.tensorboard=false", "logger.progress_every=0",
                                           "logger.checkpoint_every=0"])
    with tempfile.TemporaryDirectory() as run_dir:
        return experiments.run(cfg, run_dir)


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean: the mean of the middle half, a quarter cut from each end
    (rliable's ``aggregate_iqm``, ``scipy.stats.trim_mean(scores, 0.25)``)."""
    cut = int(0.25 * len(scores))
    return float(np.sort(scores)[cut:len(scores) - cut].mean())


def iqm_interval(scores: np.ndarray, reps: int = 2000, seed: int = 0
                 ) -> tuple[float, float, float]:
    """The IQM of ``scores`` (one per learner) and its 95% percentile-bootstrap interval over
    learners (``reps`` resamples)."""
    rng = np.random.default_rng(seed)
    boot = [iqm(rng.choice(scores, size=len(scores))) for _ in range(reps)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return iqm(scores), float(lo), float(hi)


def keeping(summary: dict) -> str:
    """FVI: the share of the last ``LAST`` iterations' greedy tests that hold."""
    held = [h for h in summary.get("held_per_iteration", [])[-LAST:] if h is not None]
    return f"{np.mean(held):.2f}" if held else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=list(ROWS), choices=list(ROWS))
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="outputs/fvi_table.json")
    args = ap.parse_args()
    print("| row | final test per learner (* holds) | hold | IQM [95% CI] | "
          "training [s] | last-20 tests held |")
    print("| --- | --- | ---: | --- | ---: | ---: |")
    results = {}
    for name in args.only:
        own = any(o.startswith("population=") for o in ROWS[name])   # a row's own population
        overrides = [*ROWS[name], *([] if own else [f"population={args.population}"]),
                     f"seed={args.seed}"]
        s = results[name] = {"overrides": overrides, "summary": run(overrides)}["summary"]
        goal = s["final_goal_name"]
        score = np.array([np.nan if t is None else t for t in s[f"final_test_{goal}"]])
        cells = " ".join(("diverged" if np.isnan(t) else f"{t:.1f}") + ("*" if h else "")
                         for t, h in zip(score, s["final_held"]))
        score = np.nan_to_num(score, nan=FLOOR.get(goal, np.nan))  # a diverged learner's test
        iqm, lo, hi = iqm_interval(score[np.isfinite(score)])
        train = s.get("train_s", s.get("wall_s"))
        print(f"| {name} | {goal}: {cells} | {sum(s['final_held'])}/{len(score)} | {iqm:.1f} "
              f"[{lo:.1f}, {hi:.1f}] | {train:.0f} | {keeping(s)} |", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({k: {"overrides": [*ROWS[k]], "summary": v}
                                          for k, v in results.items()}, indent=1))
    print(f"summaries: {args.out}")


if __name__ == "__main__":
    main()
