"""Where LQG lands against PD on the docking's lateral loops: RMS e_p2p against fuel per 400 s.

    python benchmarks/lqg_lateral.py                           # population 8, 10,000 s, 1 s rates
    python benchmarks/lqg_lateral.py --controller-dt 0.02 --duration 2000 --weights 1e-4 \
        --bandwidths 0.2                                        # the thesis's 0.02 s / 1 s rates

Drives the full ``DockingSim`` as ``experiments/docking.py`` does (range and attitude loops on
PD) with the lateral loops on PD (``env.loops.lateral`` damping, a sweep of the bandwidth) or on
LQG (``torch_ctrl.classic.lqg``, a sweep of ``R``, both state weights) fed the raw sensor
measurement of ``e_rtrans`` or ``e_p2p`` (``geometry.raw_lateral_error`` of the simulator's
``Step.measurement``, taken before any restart). Same seeds, so every controller sees the same disturbance and
sensor noise. Prints a markdown table (mean ± standard deviation over learners = seeds) of the
whole run and of its last 400 s (true ``e_p2p``, both axes), then
``lqg_rms_at_pd_fuel_ratio: value`` (``frontier_line``). The estimate error is the RMS, at the
sensor instants, of the controller's input error minus the truth: the Kalman estimate for LQG, the
alpha-beta navigation's ``e_rtrans`` for PD. The saddle cost is the mean of ``-r`` of eq. 7.5 per
axis and second on the true error: the state part of LQG's own cost.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.conftest import make_cfg  # noqa: E402
from torch_ctrl.classic.lqg import MEASUREMENTS, STATE_WEIGHTS, LQG, design_lqg  # noqa: E402
from torch_ctrl.experiments._docking_build import loop_pd  # noqa: E402
from torch_ctrl.experiments._docking_config import from_config  # noqa: E402
from torch_ctrl.systems.docking.geometry import raw_lateral_error  # noqa: E402
from torch_ctrl.systems.docking.params import DockingParams  # noqa: E402
from torch_ctrl.systems.docking.rewards import saddle  # noqa: E402
from torch_ctrl.systems.docking.simulator import DockingSim  # noqa: E402
from torch_ctrl.systems.docking.trials import IntervalStats  # noqa: E402


def true_error(sim: DockingSim, err: dict[str, torch.Tensor], measurement: str) -> torch.Tensor:
    """The true lateral error (P, 2) now: ``p2p`` ``-delta_p`` or ``rtrans`` ``-delta_p + d_c rho``.
    Rows of learners that restarted this instant are not meaningful (``sim.z`` is after the
    restart; their estimate is reset right after)."""
    e = err["e_real"]
    return e + sim.p.port_arm * sim.z[:, 4:6] if measurement == "rtrans" else e


def run(p: DockingParams, population: int, seed: int, bandwidth: float,
        lqg: LQG | None, measurement: str = "rtrans") -> dict[str, np.ndarray]:
    """One run; metrics (each (P,)) of the whole run (``run_*``) and its last 400 s (``last_*``)."""
    sim = DockingSim(p, population, seed)
    pd = loop_pd(p, bandwidth, p.loops["lateral"].damping, sim.u_max)
    whole = IntervalStats(population, sim.dtype, sim.device)
    last = IntervalStats(population, sim.dtype, sim.device)
    failures = torch.zeros(population, dtype=torch.long)
    cost = torch.zeros(population, dtype=torch.float64)
    estimate_sq = torch.zeros(population, dtype=torch.float64)
    estimates = 0
    last_start = p.duration - p.success_time + 1e-9
    for _ in range(round(p.duration / p.controller_dt)):
        u = pd.act(sim.e, sim.e_d)
        if lqg is not None:
            u[:, 1:3] = lqg.act()
        step = sim.step(u)
        if not step.plant_step:
            continue
        err = step.errors
        if step.measurement is not None:     # a sensor instant
            if lqg is not None:
                lqg.observe(raw_lateral_error(step.measurement, p.port_arm, measurement))
                estimate = lqg.estimate[..., 0]
                lqg.reset(step.failed)
            else:   # PD's input: the navigated R-transformed error
                estimate, measurement = err["e_rtrans"], "rtrans"
            estimate_sq += ((estimate - true_error(sim, err, measurement)) ** 2).mean(1)
            estimates += 1
        failures += step.failed.long()
        cost += -saddle(err["e_real"], err["e_real_d"]).mean(1) * p.plant_dt
        for stats in (whole, last) if sim.time > last_start else (whole,):
            stats.add(err["e_real"], err["e_real_d"], err["force"], p.plant_dt)
    out = {f"run_{k}": v.numpy() for k, v in whole.values().items()}
    out.update({f"last_{k}": v.numpy() for k, v in last.values().items()})
    out["failures"] = failures.numpy()
    out["saddle_cost"] = (cost / p.duration).numpy()
    out["estimate_rms"] = (estimate_sq / max(estimates, 1)).sqrt().numpy()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10000.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--controller-dt", type=float, default=None,
                        help="env.controller_dt (default: conf/env/docking.yaml)")
    parser.add_argument("--bandwidths", type=float, nargs="+", default=[0.1, 0.15, 0.2, 0.3])
    parser.add_argument("--weights", type=float, nargs="+", default=[1e-5, 3e-5, 1e-4, 3e-4],
                        help="policy.control_weight (R) values")
    parser.add_argument("--noise-scales", type=float, nargs="+", default=[1.0],
                        help="policy.filter.process_noise_scale values")
    parser.add_argument("--state-weights", nargs="+", default=["reward", "error"],
                        choices=list(STATE_WEIGHTS), help="policy.state_weight values")
    parser.add_argument("--measurements", nargs="+", default=["rtrans", "p2p"],
                        choices=list(MEASUREMENTS), help="policy.measurement values")
    args = parser.parse_args()
    torch.set_num_threads(1)
    overrides = ["experiment=docking_pd", f"env.duration={args.duration}"]
    if args.controller_dt is not None:
        overrides.append(f"env.controller_dt={args.controller_dt}")
    p = from_config(make_cfg(*overrides).env)
    rows = [("PD", f"w={bw:g}", bw, None, None) for bw in args.bandwidths]
    rows += [(f"LQG ({q}, {e})", f"R={w:g}, q x{s:g}", p.loops["lateral"].bandwidth,
              design_lqg(p, w, process_noise_scale=s, measurement=e,
                         state_weight=STATE_WEIGHTS[q]()), e)
             for e in args.measurements for q in args.state_weights for s in args.noise_scales
             for w in args.weights]
    print(f"Seeds {args.seed}..{args.seed + args.population - 1}, {args.duration:.0f} s run, "
          f"controller {p.controller_dt:g} s, plant {p.plant_dt:g} s, sensor "
          f"{p.sensor_period:g} s; true e_p2p, both lateral axes; mean ± std over seeds.\n")
    print("| controller | design | K_p, K_d (y) | RMS e_p2p (mm) | RMS de_p2p/dt (mm/s) "
          "| saddle cost (1/s) | fuel per 400 s (N s) | last 400 s RMS (mm) | max e_p2p (mm) "
          "| estimate error (mm) | failures | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    results = []
    for kind, label, bw, design, measurement in rows:
        wall = time.perf_counter()
        lqg = None if design is None else LQG(design, args.population)
        m = run(p, args.population, args.seed, bw, lqg, measurement)
        wall = time.perf_counter() - wall
        if design is None:
            kp, kd = p.mass * bw ** 2, 2 * p.loops["lateral"].damping * bw * p.mass
        else:
            kp, kd = design.gain[0].tolist()
        def ms(key: str, scale: float = 1.0, digits: int = 2) -> str:
            v = m[key] * scale
            return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"
        print(f"| {kind} | {label} | {kp:.0f}, {kd:.0f} | {ms('run_rms_e_p2p', 1e3)} "
              f"| {ms('run_rms_e_p2p_rate', 1e3)} | {ms('saddle_cost', 1.0, 4)} "
              f"| {ms('run_fuel_per_400s', 1.0, 0)} | {ms('last_rms_e_p2p', 1e3)} "
              f"| {m['run_max_e_p2p'].max() * 1e3:.1f} | {ms('estimate_rms', 1e3)} "
              f"| {int(m['failures'].sum())} "
              f"| {wall:.1f} |", flush=True)
        results.append((kind, m["run_rms_e_p2p"].mean(), m["run_fuel_per_400s"].mean()))
    print("\n" + frontier_line(results, p.loops["lateral"].bandwidth, args.bandwidths))


def frontier_line(results: list[tuple[str, float, float]], bandwidth: float,
                  bandwidths: list[float]) -> str:
    """``lqg_rms_at_pd_fuel_ratio``: the LQG curve's whole-run RMS at the fuel of PD with the
    env's bandwidth (linear interpolation between the LQG rows that bracket it, each weighting),
    over that PD's RMS; below 1: LQG beats PD at equal fuel."""
    if bandwidth not in bandwidths:
        return "lqg_rms_at_pd_fuel_ratio: - (PD at the env bandwidth not run)"
    pd_rms, pd_fuel = results[bandwidths.index(bandwidth)][1:]
    best = np.inf
    for kind in sorted({k for k, _, _ in results if k.startswith("LQG")}):
        pts = sorted((f, r) for k, r, f in results if k == kind)
        for (f0, r0), (f1, r1) in zip(pts, pts[1:]):
            if f0 <= pd_fuel <= f1:
                best = min(best, r0 + (r1 - r0) * (pd_fuel - f0) / (f1 - f0))
    if not np.isfinite(best):
        return "lqg_rms_at_pd_fuel_ratio: - (no LQG rows bracket PD's fuel)"
    return f"lqg_rms_at_pd_fuel_ratio: {best / pd_rms:.4f}"


if __name__ == "__main__":
    main()
