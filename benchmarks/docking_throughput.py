"""Steps per second of the docking's value-gradient learner, eager and compiled, side by side.

    python benchmarks/docking_throughput.py [--threads 1] [--sizes 8 64] [--blocks 3]

The docking keeps a host clock (which controller step is a plant step, which plant step a sensor
instant), so ``trainer.compile=true`` compiles learning and acting as one graph and the
simulator's plant step as kernels of its own (docs/performance.md). For each setting and number
of simulations P it builds an eager and a compiled trainer (float64, the docking's dtype), warms
both up past the first sensor instant (the compiled one compiles there; the difference of the
two warm-up times is printed as the compile time), then times interleaved blocks of steps, the
best block of each counting (this machine is shared: a burst of load falls on both). Both
trainers take the same steps, so the largest difference of their value weights at the end is
printed too (compiled and eager agree to float64 rounding, amplified by learning over the
steps). Settings:

- ``thesis rates``: ``experiment=docking_ctrl`` (controller 0.02 s, plant and sensor 1 s: 49 of
  50 controller steps hold the plant);
- ``uniform 1 s``: the bound-holding setting of benchmarks/docking_table.py at 1 s rates (every
  step a plant step and a sensor instant);
- ``MIMO 9^4, 1 s``: ``experiment=docking_mimo``.

``--hold`` also times a controller step's commands within a plant step (``LateralTrials._hold``:
the PD array, a concatenation, the saturation and a sum), eager against ``torch.compile``d, the
reason it stays eager.

Last line: ``compiled_over_eager_thesis_P8: value``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import DOCKING_ONE_S  # noqa: E402
from tests.conftest import make_cfg  # noqa: E402
from torch_ctrl.experiments.docking import build_run  # noqa: E402

SLOW = ("policy.c=1.35", "learner.tau_v=30", "learner.eta_v=0.1")
SETTINGS = {   # name: (overrides, warm-up steps, steps per timing block)
    "thesis rates": (("experiment=docking_ctrl",), 120, 1000),
    "uniform 1 s": (("experiment=docking_ctrl", *SLOW, *DOCKING_ONE_S), 5, 200),
    "MIMO 9^4, 1 s": (("experiment=docking_mimo",), 5, 200),
}


def trainer_for(overrides: tuple[str, ...], population: int, mode: str, warm: int):
    """A trainer of ``overrides`` after ``warm`` steps, and the wall seconds they took."""
    cfg = make_cfg(*overrides, f"population={population}", "env.duration=100000",
                   "logger.tensorboard=false", "logger.figures=false",
                   "logger.progress_every=0", "logger.checkpoint_every=0",
                   f"trainer.compile={mode}")
    trainer = build_run(cfg)[0]
    start = time.perf_counter()
    for _ in range(warm):
        trainer.step()
    return trainer, time.perf_counter() - start


def compare(name: str, population: int, blocks: int) -> float:
    """One row of the table; returns compiled over eager."""
    overrides, warm, steps = SETTINGS[name]
    eager, eager_warm = trainer_for(overrides, population, "false", warm)
    comp, comp_warm = trainer_for(overrides, population, "true", warm)
    best = {"eager": float("inf"), "compiled": float("inf")}
    for _ in range(blocks):
        for key, trainer in (("eager", eager), ("compiled", comp)):
            start = time.perf_counter()
            for _ in range(steps):
                trainer.step()
            best[key] = min(best[key], (time.perf_counter() - start) / steps)
    diff = max(float((p - q).detach().abs().max()) for p, q in zip(comp._params, eager._params))
    learners = eager.P
    ratio = best["eager"] / best["compiled"]
    print(f"| {name} | {population} | {learners} | {1e6 * best['eager']:,.0f} | "
          f"{1e6 * best['compiled']:,.0f} | {ratio:.1f} | {comp_warm - eager_warm:.1f} | "
          f"{diff:.1e} |", flush=True)
    return ratio


def hold_cost(population: int, blocks: int, calls: int = 3000) -> None:
    """Microseconds per ``LateralTrials._hold`` call, eager and compiled (best of ``blocks``
    interleaved blocks)."""
    trainer = trainer_for(SETTINGS["thesis rates"][0], population, "false", 0)[0]
    env = trainer.env
    thrust = torch.zeros(env.sim.population, 2, dtype=env.dtype)
    compiled = torch.compile(env._hold, dynamic=False)
    for _ in range(5):
        compiled(thrust)
    best = {"eager": float("inf"), "compiled": float("inf")}
    for _ in range(blocks):
        for key, fn in (("eager", env._hold), ("compiled", compiled)):
            start = time.perf_counter()
            for _ in range(calls):
                fn(thrust)
            best[key] = min(best[key], (time.perf_counter() - start) / calls)
    print(f"\ncommands within a plant step (LateralTrials._hold, P={population}): eager "
          f"{1e6 * best['eager']:.1f} us, compiled {1e6 * best['compiled']:.1f} us", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 64],
                    help="numbers of simulations P")
    ap.add_argument("--blocks", type=int, default=3, help="timing blocks per trainer")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--hold", action="store_true",
                    help="also time a controller step's commands, eager and compiled")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print("| setting | P (simulations) | learners | eager us/step | compiled us/step | "
          "compiled / eager | compile s | largest weight difference |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    ratios = {(name, p): compare(name, p, args.blocks)
              for name in args.settings for p in args.sizes}
    if args.hold:
        hold_cost(args.sizes[0], args.blocks)
    print(f"compiled_over_eager_thesis_P8: {ratios.get(('thesis rates', 8), float('nan')):.2f}")


if __name__ == "__main__":
    main()
