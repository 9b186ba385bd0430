"""How far a compiled run drifts from its eager twin, step by step: float rounding, or a fault?

    python benchmarks/compiled_drift.py                  # docking_ctrl at uniform 1 s, 300 steps
    python benchmarks/compiled_drift.py --steps 2000 --every 100 experiment=docking_ctrl

An eager and a compiled trainer of the same config (float64) take the same steps side by side;
every ``--every`` steps it prints the largest difference of their value weights and of their
plant states, and both trainers' completed trials. Rounding amplified by a chaotic closed loop
grows smoothly (by a roughly constant factor per step) from about 1e-16; a fault in one of the
two paths shows as a jump. Compiled and eager summaries of a long run agree only while that
difference stays small (docs/performance.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import DOCKING_ONE_S  # noqa: E402
from tests.conftest import make_cfg  # noqa: E402
from torch_ctrl.experiments import ct, docking  # noqa: E402

QUIET = ("logger.tensorboard=false", "logger.figures=false", "logger.progress_every=0",
         "logger.checkpoint_every=0")


def trainer(overrides: list[str], mode: str):
    """A built, not yet stepped trainer of ``overrides`` with ``trainer.compile=mode``."""
    cfg = make_cfg(*overrides, *QUIET, "dtype=float64", f"trainer.compile={mode}")
    return (docking if cfg.task == "docking" else ct).build_run(cfg)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("overrides", nargs="*", default=["experiment=docking_ctrl", *DOCKING_ONE_S])
    args = ap.parse_args()
    torch.set_num_threads(1)
    eager, comp = trainer(args.overrides, "false"), trainer(args.overrides, "true")
    print("| step | largest weight difference | largest state difference | trials eager, "
          "compiled |\n| ---: | ---: | ---: | ---: |")
    for k in range(1, args.steps + 1):
        eager.step()
        comp.step()
        if k % args.every == 0:
            dw = max(float((p - q).detach().abs().max())
                     for p, q in zip(eager._params, comp._params))
            dx = float((eager.env.x - comp.env.x).abs().max())
            print(f"| {k} | {dw:.2e} | {dx:.2e} | {int(eager.completed.sum())}, "
                  f"{int(comp.completed.sum())} |", flush=True)


if __name__ == "__main__":
    main()
