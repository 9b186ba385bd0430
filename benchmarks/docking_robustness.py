"""Docking controllers when the plant departs from their design model (issue 12; thesis ch. 8).

    python benchmarks/docking_robustness.py                  # 8 seeds, 10,000 s, every row and case
    python benchmarks/docking_robustness.py --population 2 --duration 2000 --rows PD CT-RL-PD
    python benchmarks/docking_robustness.py --json results.json   # also write the summaries

The thesis's conclusion claims that learning "compensates for incomplete modelling of the system
dynamics, wear, and environmental fluctuations"; this measures it. Each case changes only the
simulated plant (``env.mismatch``): every controller keeps its nominal design (PD gains from the
nominal mass, LQG from the nominal model, the neuro-fuzzy and CT-RL PD start, CT-RL's known
model). Cases: nominal; chaser mass +30 % (fuel burnt the other way: a heavier plant);
lateral thrusters delivering 70 % of the command; port motion of twice the amplitude and half the
period; three times the amplitude and half the period, where PD first leaves a bound.
Every row runs ``train.py``'s docking task (``docking_table.run_row``: float64, seeds
``seed..seed+P-1``, uniform ``--controller-dt`` with ``learner.integrator=exact`` for CT-RL at
1 s). Prints a markdown table (mean over seeds, ± the standard deviation) and, last, the number
of cases in which a CT-RL row keeps every window of the last 2,000 s inside the bounds while PD or
LQG does not: ``ctrl_holds_where_linear_fails: value``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_docking_run_args  # noqa: E402
from docking_table import run_row  # noqa: E402

CT = ("experiment=docking_ctrl",)
SLOW = ("policy.c=1.35", "learner.tau_v=30", "learner.eta_v=0.1")   # docs/docking.md's setting
ROWS = {
    "PD": ("experiment=docking_pd",),
    "LQG": ("experiment=docking_lqg",),
    "LQG-error": ("experiment=docking_lqg", "policy.state_weight=error"),
    "NF": ("experiment=docking_neurofuzzy",),
    "CT-RL-PD": CT,
    "CT-RL-PD-affine": CT + ("model=affine",),
    "CT-RL-PD-slow": CT + SLOW,
    "CT-RL-PD-slow-9x9": CT + SLOW + ("approximator.counts=[9,9]",),
    "CT-RL-PD-slow-affine": CT + SLOW + ("model=affine",),
    "CT-RL-PD-slow-decay": CT + SLOW + ("policy.exploration.v0=5", "policy.exploration.v1=10",
                                        "policy.exploration.schedule=time_decay"),
    "CT-RL-MIMO": ("experiment=docking_mimo",),
    "CT-RL-MIMO-affine": ("experiment=docking_mimo", "model=affine",
                          "model.network.counts=[5,5,5,5]"),
}
NAMES = {"PD": "PD (w 0.2)", "LQG": "LQG (reward Q, R 3e-5)",
         "LQG-error": "LQG (error Q, R 3e-5)", "NF": "neuro-fuzzy",
         "CT-RL-PD": "CT-RL PD init, known model", "CT-RL-PD-affine": "CT-RL PD init, model=affine",
         "CT-RL-PD-slow": "CT-RL PD init, known model, c 1.35, tau_v 30, eta_v 0.1",
         "CT-RL-PD-slow-9x9": "CT-RL PD init, known model, NRBF 9x9, c 1.35, tau_v 30, "
                              "eta_v 0.1",
         "CT-RL-PD-slow-affine": "CT-RL PD init, model=affine, c 1.35, tau_v 30, eta_v 0.1",
         "CT-RL-PD-slow-decay": "CT-RL PD init, known model, c 1.35, tau_v 30, eta_v 0.1, "
                                "exploration decaying",
         "CT-RL-MIMO": "CT-RL MIMO, NRBF 9^4, known model, c 1.35, tau_v 30, eta_v 0.1",
         "CT-RL-MIMO-affine": "CT-RL MIMO, NRBF 9^4, model=affine, c 1.35, tau_v 30, eta_v 0.1"}
CASES = {
    "nominal": (),
    "mass +30%": ("env.mismatch.mass=0.3",),
    "thrust 70%": ("env.mismatch.thrust=0.7",),
    "port x2 amplitude, /2 period": ("env.mismatch.disturbance=[2.0,0.5]",),
    "port x3 amplitude, /2 period": ("env.mismatch.disturbance=[3.0,0.5]",),   # PD's limit
}
LINEAR = ("PD", "LQG", "LQG-error")
LEARNING = ("CT-RL-PD", "CT-RL-PD-affine", "CT-RL-PD-slow", "CT-RL-PD-slow-9x9",
            "CT-RL-PD-slow-affine",
            "CT-RL-PD-slow-decay", "CT-RL-MIMO", "CT-RL-MIMO-affine")


def row_facts(s: dict) -> dict:
    """The table's numbers of one run's summary (per-seed arrays where there is a spread)."""
    last = s["last_400s_per_simulation"]
    return {"windows": s["windows_inside_bounds"],
            "windows_last_2000s": s["windows_inside_bounds_last_2000s"],
            "failures": s["failures_per_simulation"],
            "rms_mm": (np.asarray(last["rms_e_p2p"]) * 1e3).tolist(),
            "fuel": np.asarray(last["fuel_per_400s"]).tolist(),
            "status": s["status"], "wall_s": s["bench_wall_s"]}


def holds_where_linear_fails(results: dict) -> int:
    """Cases where a learning row keeps all windows of the last 2,000 s and a linear one does
    not."""
    count = 0
    for case, rows in results.items():
        learned = any(rows[r]["windows_last_2000s"] == 1.0 for r in LEARNING if r in rows)
        linear = any(rows[r]["windows_last_2000s"] < 1.0 for r in LINEAR if r in rows)
        count += learned and linear
    return count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_docking_run_args(parser)
    parser.add_argument("--rows", nargs="*", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for every row")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results: dict[str, dict[str, dict]] = {}
    for case in args.cases:
        results[case] = {}
        for row in args.rows:
            facts = row_facts(run_row(ROWS[row] + CASES[case], args))
            results[case][row] = facts
            print(f"# {case} / {row}: {facts['wall_s']:.0f} s", file=sys.stderr, flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1))
    print(f"Seeds {args.seed}..{args.seed + args.population - 1}, {args.duration:.0f} s, "
          f"controller dt {args.controller_dt:g} s, float64; RMS e_p2p: the true port-to-port "
          "error of the last 400 s, both lateral axes; fuel: the commanded lateral impulse per "
          "400 s (a 70 % thruster burns it for 70 % of the impulse).\n")
    print("| case | controller | windows inside bounds | last 2,000 s | failures per seed "
          "| RMS e_p2p (mm) | fuel per 400 s (N s) | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for case, rows in results.items():
        for row, r in rows.items():
            rms, fuel = np.asarray(r["rms_mm"]), np.asarray(r["fuel"])
            status = "" if r["status"] == "ok" else f" ({r['status']})"
            print(f"| {case} | {NAMES[row]}{status} | {r['windows']:.3f} "
                  f"| {r['windows_last_2000s']:.3f} | {r['failures']:.1f} "
                  f"| {rms.mean():.2f} ± {rms.std():.2f} | {fuel.mean():.0f} ± {fuel.std():.0f} "
                  f"| {r['wall_s']:.0f} |")
    print(f"\nctrl_holds_where_linear_fails: {holds_where_linear_fails(results)}")


if __name__ == "__main__":
    main()
