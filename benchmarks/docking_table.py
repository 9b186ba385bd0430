"""Docking controllers on the same seeds and disturbances (thesis 7.1 comparison).

    python benchmarks/docking_table.py                     # population 8, 10,000 s
    python benchmarks/docking_table.py --population 2 --duration 2000

Prints a markdown table (mean and standard deviation over learners = seeds 0..P-1) of the last
400 s of the run and the whole-run trial success rate, then ``neurofuzzy_vs_pd_rms_ratio: value``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.conftest import make_cfg  # noqa: E402
from torch_ctrl.experiments.docking import simulate, summarise  # noqa: E402

CONTROLLERS = {"PD": "docking_pd", "neuro-fuzzy": "docking_neurofuzzy"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10000.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows, rms = [], {}
    for name, preset in CONTROLLERS.items():
        overrides = [f"experiment={preset}", f"population={args.population}",
                     f"seed={args.seed}", f"env.duration={args.duration}", "logger=none"]
        if preset == "docking_neurofuzzy":
            overrides.append(f"policy.explore_until={max(args.duration - 400.0, 1.0)}")
        cfg = make_cfg(*overrides)
        s = summarise(cfg, simulate(cfg))
        last = s["last_400s_per_learner"]
        rms[name] = np.asarray(last["rms_e_p2p"])

        def ms(key: str, scale: float = 1.0) -> str:
            v = np.asarray(last[key]) * scale
            return f"{v.mean():.2f} ± {v.std():.2f}"

        rows.append(f"| {name} | {s['trial_success_rate']:.3f} | {s['windows_inside_bounds']:.3f} "
                    f"| {ms('rms_e_p2p', 1e3)} | {ms('max_e_p2p', 1e3)} "
                    f"| {ms('rms_e_p2p_rate', 1e3)} | {ms('fuel_per_400s')} |")
    ratio = rms["neuro-fuzzy"] / rms["PD"]
    print(f"Seeds {args.seed}..{args.seed + args.population - 1}, {args.duration:.0f} s run; "
          "e_p2p columns: last 400 s, true port-to-port error, both lateral axes.\n")
    print("| controller | trial success rate | 400 s windows inside bounds | RMS e_p2p (mm) "
          "| max e_p2p (mm) | RMS de_p2p/dt (mm/s) | fuel per 400 s (N s) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))
    print(f"\nneuro-fuzzy RMS / PD RMS per seed: {np.round(ratio, 3).tolist()} "
          f"(better on {int((ratio < 1).sum())} of {len(ratio)} seeds)")
    print(f"neurofuzzy_vs_pd_rms_ratio: {rms['neuro-fuzzy'].mean() / rms['PD'].mean():.4f}")


if __name__ == "__main__":
    main()
