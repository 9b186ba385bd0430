"""States per second of fitted value iteration at several sample sizes (docs/fvi.md).

    python benchmarks/fvi_throughput.py [--sizes 256 1024 4096 16384] [--population 1 16]
        [--device cpu] [--threads 1] [--repeats 3] [--extra KEY=VALUE ...]

One iteration of ``experiment=pendulum_fvi`` (its config, no greedy test): sampling, the
lambda-return target (``learner.horizon`` model steps) and the fit (``learner.epochs`` passes),
timed as the best of ``--repeats`` after a warm-up, for each population and number of states per
learner. Prints a markdown table of the seconds per iteration, the states per second (learners x
states / seconds) and each size's rate over the smallest size's (one run, one machine: the ratio
is the measure; the machine is shared). ``--device cuda`` where a GPU is present.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from torch_ctrl.experiments import _fvi

CONF = Path(__file__).resolve().parents[1] / "conf"


def iteration_s(population: int, samples: int, device: str, repeats: int,
                extra: list[str]) -> float:
    """The best seconds of one iteration (module docstring)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[
            "experiment=pendulum_fvi", f"population={population}", f"learner.samples={samples}",
            f"learner.batch={min(256, samples)}", f"device={device}", "learner.test_every=0",
            *extra])
    trainer, _, _ = _fvi.build_run(cfg)
    trainer.test = None
    best = float("inf")
    for k in range(repeats + 1):                 # the first: warm-up
        if device == "cuda":
            torch.cuda.synchronize()
        start = time.perf_counter()
        trainer.iterate()
        if device == "cuda":
            torch.cuda.synchronize()
        if k:
            best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 1024, 4096, 16384])
    ap.add_argument("--population", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--extra", nargs="*", default=[])
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"device {args.device}, {args.threads} threads")
    print("| learners | states per learner | s per iteration | states/s | rate / smallest |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for P in args.population:
        first = None
        for n in args.sizes:
            s = iteration_s(P, n, args.device, args.repeats, args.extra)
            rate = P * n / s
            first = first or rate
            print(f"| {P} | {n} | {s:.3f} | {rate:,.0f} | {rate / first:.2f} |", flush=True)
    print(f"fvi_throughput_states_per_s_at_{args.sizes[-1]}: {rate:,.0f}")


if __name__ == "__main__":
    main()
