"""RMS port-to-port error against fuel: the docking controllers' frontier (issue 12).

    python benchmarks/docking_frontier.py                    # 8 seeds, 10,000 s; writes the PNG
    python benchmarks/docking_frontier.py --population 2 --duration 2000 --png /tmp/f.png
    python benchmarks/docking_frontier.py --bandwidths 0.15 0.2 --weights 1e-5 3e-5 --points NF
    python benchmarks/docking_frontier.py --json new.json --reuse old.json   # rerun only new points
    python benchmarks/docking_frontier.py --reuse docs/figures/docking_frontier.json \
        --json docs/figures/docking_frontier.json     # issue 31: runs only the new FVI points

Two curves of linear controllers, each a sweep of its one design knob: PD (``policy.bandwidth``,
damping 0.7) and LQG with the error weight alone (``policy.state_weight=error``, the frontier's
weight per docs/lqg.md; a sweep of ``policy.control_weight`` R), and the points of the
neuro-fuzzy controller and of the CT-RL controllers (PD init; known model and ``model=affine``;
per axis and MIMO, ``experiment=docking_mimo``), and of fitted value iteration
(``experiment=docking_fvi``, issue 31: values planned offline on the known lateral model, flown
with learning off) at ``policy.c`` 0.45, 1.35, 4.05 (LQG's ``R`` 1e-5, 3e-5, 9e-5 per N^2:
``R = c / (2 thrust_max^2)``), with the docking learner's reward 7.5 and with the frontier's error
weight (``learner.state_weight=error``).
Every run is ``train.py``'s docking task through ``docking_table.run_row`` on the same seeds
(float64, uniform ``--controller-dt``, ``learner.integrator=exact`` for CT-RL at 1 s: Euler is
unstable at ``dt >= kappa = 0.1``, so it has no valid point at these rates). Both axes of the
last 400 s: RMS of the true ``e_p2p`` and the lateral fuel (commanded impulse) per 400 s, mean
over seeds. A point's "vs LQG" / "vs PD" is its RMS over the curve's RMS at the same fuel (log-log
interpolation along the curve; ``-`` outside its fuel range): below 1 is better than that linear
controller. Prints the markdown table and, last, the best CT-RL point's RMS over LQG's at its
fuel (``-`` if none lies within the LQG curve's fuel range): ``best_ctrl_rms_vs_lqg_at_equal_fuel:
value``; and the best FVI point's (``best_fvi_rms_vs_lqg_at_equal_fuel``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker
import numpy as np
import torch

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_docking_run_args  # noqa: E402
from docking_table import run_row  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CT = ("experiment=docking_ctrl",)
SLOW = ("policy.c=1.35", "learner.tau_v=30", "learner.eta_v=0.1")   # docs/docking.md's setting
POINTS = {
    "NF": ("neuro-fuzzy", ("experiment=docking_neurofuzzy",)),
    "CT-RL-PD": ("CT-RL PD init, known model", CT),
    "CT-RL-PD-affine": ("CT-RL PD init, model=affine", CT + ("model=affine",)),
    "CT-RL-PD-slow": ("CT-RL PD init, c 1.35, tau_v 30, eta_v 0.1", CT + SLOW),
    "CT-RL-PD-slow-affine": ("CT-RL PD init, model=affine, c 1.35, tau_v 30, eta_v 0.1",
                             CT + SLOW + ("model=affine",)),
    "CT-RL-PD-slow-9x9": ("CT-RL PD init, NRBF 9x9, c 1.35, tau_v 30, eta_v 0.1",
                          CT + SLOW + ("approximator.counts=[9,9]",)),
    "CT-RL-PD-slow-decay": ("CT-RL PD init, c 1.35, tau_v 30, eta_v 0.1, exploration decaying",
                            CT + SLOW + ("policy.exploration.v0=5", "policy.exploration.v1=10",
                                         "policy.exploration.schedule=time_decay")),
    "CT-RL-MIMO": ("CT-RL MIMO, NRBF 9^4, c 1.35, tau_v 30, eta_v 0.1",
                   ("experiment=docking_mimo",)),
    "CT-RL-MIMO-affine": ("CT-RL MIMO, NRBF 9^4, model=affine, c 1.35, tau_v 30, eta_v 0.1",
                          ("experiment=docking_mimo", "model=affine",
                           "model.network.counts=[5,5,5,5]")),
    **{f"FVI-{c}": (f"FVI planned, reward 7.5, c {c}", ("experiment=docking_fvi",
                                                        f"policy.c={c}"))
       for c in ("0.45", "1.35", "4.05")},
    **{f"FVI-error-{c}": (f"FVI planned, error weight, c {c}",
                          ("experiment=docking_fvi", "learner.state_weight=error",
                           f"policy.c={c}")) for c in ("0.45", "1.35", "4.05")},
}


def facts(s: dict) -> dict:
    """Mean and spread over seeds of the last 400 s, and the windows, of one run's summary."""
    last = s["last_400s_per_simulation"]
    rms, fuel = np.asarray(last["rms_e_p2p"]) * 1e3, np.asarray(last["fuel_per_400s"])
    out = {"rms": float(rms.mean()), "rms_std": float(rms.std()), "fuel": float(fuel.mean()),
           "fuel_std": float(fuel.std()), "windows": s["windows_inside_bounds"],
           "windows_last_2000s": s["windows_inside_bounds_last_2000s"], "status": s["status"],
           "rms_per_seed": [float(v) for v in rms], "fuel_per_seed": [float(v) for v in fuel],
           "wall_s": s.get("bench_wall_s")}
    if "fvi" in s:           # a planned point: its planning time and gains (``_docking_fvi``)
        out["fvi"] = {k: s["fvi"][k] for k in ("train_s", "k_p", "k_d", "fixed_point")}
    return out


def at_fuel(curve: list[dict], fuel: float) -> float:
    """The curve's RMS at ``fuel`` (straight in log RMS against log fuel between its points, as
    the figure draws them; NaN outside them)."""
    pts = sorted((c["fuel"], c["rms"]) for c in curve)
    f, r = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    if len(f) < 2 or not f[0] <= math.log(fuel) <= f[-1]:
        return math.nan
    return float(np.exp(np.interp(math.log(fuel), f, r)))


def ratio(point: dict, curve: list[dict]) -> float:
    return point["rms"] / at_fuel(curve, point["fuel"])


def per_seed_ratios(points: dict[str, dict], curve: list[dict]) -> dict[str, list[float]]:
    """Each point's per-seed RMS over the curve's at that seed's fuel, the curve drawn through
    the same seed's runs (points and curve runs whose facts hold ``rms_per_seed``)."""
    if not curve or not all("rms_per_seed" in c for c in curve):
        return {}
    out = {}
    for name, p in points.items():
        if "rms_per_seed" not in p:
            continue
        out[name] = [rms / at_fuel([{"fuel": c["fuel_per_seed"][i], "rms": c["rms_per_seed"][i]}
                                    for c in curve], fuel)
                     for i, (rms, fuel) in enumerate(zip(p["rms_per_seed"],
                                                         p["fuel_per_seed"]))]
    return out


MARKERS = ("^", "D", "*", "P", "X", "v", "<", ">", "h", "p", "d", "8")
COLOURS = plt.cm.tab20   # from its 5th colour: the curves are C0 and C1 (blue, orange)
ZOOM = ((2000.0, 20000.0), (3.5, 25.0))   # fuel, RMS of the right panel: the linear curves


def plot(curves: dict[str, list[dict]], points: dict[str, dict], path: Path, title: str) -> None:
    """Left: every point; right: the region of the linear curves (points outside it are off
    the panel)."""
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 5.6))
    for ax in axes:
        for (name, curve), style in zip(curves.items(), ("o-", "s-")):
            fuel = [c["fuel"] for c in curve]
            ax.errorbar(fuel, [c["rms"] for c in curve], yerr=[c["rms_std"] for c in curve],
                        fmt=style, capsize=2, label=name)
            for c in curve:
                ax.annotate(c["label"], (c["fuel"], c["rms"]), fontsize=7,
                            textcoords="offset points", xytext=(4, 4))
        for k, (name, p) in enumerate(points.items()):
            ax.errorbar([p["fuel"]], [p["rms"]], xerr=[p["fuel_std"]], yerr=[p["rms_std"]],
                        fmt=MARKERS[k % len(MARKERS)], color=COLOURS(4 + k % 16),
                        markersize=8, capsize=2, label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("lateral fuel per 400 s (N s), last 400 s")
        ax.set_ylabel("RMS e_p2p (mm), last 400 s")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].set_xlim(*ZOOM[0])
    axes[1].set_ylim(*ZOOM[1])
    axes[0].set_title(title, fontsize=9)
    axes[1].set_title("the linear curves' region", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7)
    fig.tight_layout(rect=(0, 0.2, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fmt_ratio(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_docking_run_args(parser)
    parser.add_argument("--bandwidths", nargs="*", type=float,
                        default=[0.1, 0.14, 0.2, 0.28, 0.4])
    parser.add_argument("--weights", nargs="*", type=float,
                        default=[1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3])
    parser.add_argument("--points", nargs="*", default=list(POINTS), choices=list(POINTS))
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for every run")
    parser.add_argument("--png", type=Path, default=ROOT / "docs/figures/docking_frontier.png")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--reuse", type=Path, default=None,
                        help="an earlier --json of the same seeds, duration and rates: its runs "
                             "of the same label and overrides are taken, not rerun (to add "
                             "points to a figure)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    settings = {k: getattr(args, k) for k in ("population", "seed", "duration", "controller_dt",
                                              "extra")}
    done: dict[str, dict] = {}
    if args.reuse is not None:
        old = json.loads(args.reuse.read_text())
        if old.get("settings") != settings:
            raise SystemExit(f"--reuse {args.reuse}: other settings {old.get('settings')}")
        done = {r["label"]: r for curve in old["curves"].values() for r in curve}
        done.update({r["label"]: r for r in old["points"].values()})

    def run(overrides: tuple[str, ...], label: str) -> dict:
        if done.get(label, {}).get("overrides") == list(overrides):
            return done[label]                      # the same run: taken, not rerun
        r = facts(run_row(overrides, args))
        print(f"# {label}: {r['rms']:.2f} mm, {r['fuel']:.0f} N s", file=sys.stderr, flush=True)
        return {**r, "label": label, "overrides": list(overrides)}

    curves = {
        "PD (bandwidth sweep)": [run(("experiment=docking_pd", f"policy.bandwidth={w}"),
                                     f"w {w:g}") for w in args.bandwidths],
        "LQG (error Q, R sweep)": [run(("experiment=docking_lqg", "policy.state_weight=error",
                                        f"policy.control_weight={r}"), f"R {r:g}")
                                   for r in args.weights],
    }
    points = {POINTS[k][0]: run(POINTS[k][1], POINTS[k][0]) for k in args.points}
    pd_curve, lqg_curve = curves.values()
    if args.json is not None:
        args.json.write_text(json.dumps({"settings": settings, "curves": curves,
                                         "points": points}, indent=1))
    title = (f"docking frontier: seeds {args.seed}..{args.seed + args.population - 1}, "
             f"{args.duration:.0f} s, controller dt {args.controller_dt:g} s")
    plot(curves, points, args.png, title)
    print(f"Seeds {args.seed}..{args.seed + args.population - 1}, {args.duration:.0f} s, "
          f"controller dt {args.controller_dt:g} s, float64; last 400 s, both lateral axes; "
          f"figure: {args.png.name}.\n")
    print("| controller | setting | RMS e_p2p (mm) | fuel per 400 s (N s) | windows inside "
          "bounds | last 2,000 s | RMS vs LQG at equal fuel | RMS vs PD at equal fuel |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = [(name.split(" (")[0], c) for name, curve in curves.items() for c in curve]
    rows += [(name, p) for name, p in points.items()]
    for name, r in rows:
        setting = r["label"] if r["label"] != name else ""
        status = "" if r["status"] == "ok" else f" ({r['status']})"
        print(f"| {name}{status} | {setting} | {r['rms']:.2f} ± {r['rms_std']:.2f} "
              f"| {r['fuel']:.0f} ± {r['fuel_std']:.0f} | {r['windows']:.3f} "
              f"| {r['windows_last_2000s']:.3f} | {fmt_ratio(ratio(r, lqg_curve))} "
              f"| {fmt_ratio(ratio(r, pd_curve))} |")
    seeds = per_seed_ratios(points, lqg_curve)
    if seeds:
        print("\nPer seed (seed i's RMS over seed i's LQG curve at seed i's fuel; points and "
              "curve runs that recorded their seeds):")
        for name, rs in seeds.items():
            print(f"- {name}: " + " ".join(fmt_ratio(r) for r in rs))
    for prefix, key in (("CT-RL", "ctrl"), ("FVI", "fvi")):
        ct = [ratio(p, lqg_curve) for name, p in points.items() if name.startswith(prefix)]
        best = min((r for r in ct if not math.isnan(r)), default=math.nan)
        print(f"\nbest_{key}_rms_vs_lqg_at_equal_fuel: {fmt_ratio(best)}")


if __name__ == "__main__":
    main()
