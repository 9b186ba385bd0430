"""Learner-steps per second of the thesis pendulum learner for several population sizes.

    python benchmarks/throughput.py [--populations 1 64 1024] [--steps 200] [--threads 1]

NRBF 15x15 value function, known model, float32, CPU unless --device is given. All sizes are
measured in one run, so the ratio at the end compares like with like on a noisy machine.
Last line: ``throughput_ratio_<max>_vs_<min>: value``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torch_ctrl.experiments.pendulum import build_run  # noqa: E402


def measure(population: int, steps: int, device: str, extra: list[str]) -> float:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=[f"population={population}", "trials=1",
                                           f"device={device}", *extra])
    trainer, _ = build_run(cfg)
    for _ in range(20):                     # warm-up
        trainer.step()
    start = time.perf_counter()
    for _ in range(steps):
        trainer.step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return population * steps / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--populations", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides, e.g. approximator=mlp")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rates = {p: measure(p, args.steps, args.device, args.overrides) for p in args.populations}
    base = rates[min(rates)]
    print(f"| population | learner-steps/s | ratio to P={min(rates)} |")
    print("| ---: | ---: | ---: |")
    for p, r in rates.items():
        print(f"| {p} | {r:,.0f} | {r / base:.1f} |")
    print(f"throughput_ratio_{max(rates)}_vs_{min(rates)}: {rates[max(rates)] / base:.1f}")


if __name__ == "__main__":
    main()
