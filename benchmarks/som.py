"""Training time and map quality of torch_ctrl's SOM beside MiniSom, in one process, on the same
data, lattice, kernel, schedule, initial reference vectors and (online) order of presentation.

    python benchmarks/som.py                       # 10,000 samples in R^10, 20x20 map
    python benchmarks/som.py --samples 2000 --online-epochs 1 --batch-epochs 5   # quick look

Data: a fixed mixture of 8 Gaussian clusters in R^10 (seed 0). Lattice: rectangular 20x20 (MiniSom's
Gaussian kernel is ``exp(-dx^2/2s^2) exp(-dy^2/2s^2)``, the same as eq. 4.6 there). Schedules:
learning rate linear 0.5 -> 0, width linear 10 -> 1 over the steps (online) or passes (batch),
MiniSom's ``linear_decay_to_zero`` / ``linear_decay_to_one``. Kohonen's batch map has no learning
rate: MiniSom's ``train_batch_offline`` is given a constant rate 1. Both start from the same PCA
initialisation. Quantization error (eq. 4.7) and topographic error (4-neighbour adjacency) are
computed by the same function for both maps. Prints a markdown table; the last line is the batch
map's speed-up.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import time

import numpy as np
import torch
from minisom import MiniSom

from torch_ctrl.som import kernels
from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import (SelfOrganisingMap, generators, init_pca, sample_order,
                                train_batch, train_online)
from torch_ctrl.som.schedules import Schedule


def benchmark_data(samples: int, dim: int, clusters: int = 8, seed: int = 0) -> torch.Tensor:
    """The fixed synthetic set: ``clusters`` Gaussian blobs (std 1) around centres of std 3."""
    g = torch.Generator().manual_seed(seed)
    centres = 3.0 * torch.randn(clusters, dim, generator=g, dtype=torch.float64)
    label = torch.randint(clusters, (samples,), generator=g)
    return centres[label] + torch.randn(samples, dim, generator=g, dtype=torch.float64)


def minisom_like(rows: int, cols: int, dim: int, init: torch.Tensor, sigma: float,
                 rate: float, constant_rate: bool) -> MiniSom:
    som = MiniSom(rows, cols, dim, sigma=sigma, learning_rate=rate,
                  neighborhood_function="gaussian", topology="rectangular",
                  decay_function=(lambda lr, t, T: lr) if constant_rate else "linear_decay_to_zero",
                  sigma_decay_function="linear_decay_to_one", random_seed=0)
    som._weights = init.reshape(rows, cols, dim).cpu().numpy().astype(np.float64).copy()
    return som


def quality(lattice: Lattice, weights: torch.Tensor, data: torch.Tensor) -> tuple[float, float]:
    som = SelfOrganisingMap(lattice, weights.reshape(1, lattice.size, -1).to(torch.float64))
    return float(som.quantization_error(data)[0]), float(som.topographic_error(data)[0])


def timed(fn) -> tuple[float, object]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--dim", type=int, default=10)
    parser.add_argument("--side", type=int, default=20)
    parser.add_argument("--online-epochs", type=int, default=2)
    parser.add_argument("--batch-epochs", type=int, default=20)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    data = benchmark_data(args.samples, args.dim)
    lattice = Lattice(args.side, args.side, "rectangular")
    init = init_pca(lattice, data[None]).weights
    sigma0 = args.side / 2
    alpha, width = Schedule("linear", 0.5, 0.0), Schedule("linear", sigma0, 1.0)
    order = sample_order(args.samples, args.online_epochs, generators(0, 1))
    gauss = kernels.get("gaussian")
    rows = []

    def torch_run(rule: str, dtype: torch.dtype):
        x = data.to(device=args.device, dtype=dtype)
        som = SelfOrganisingMap(lattice, init.to(device=args.device, dtype=dtype).clone())
        if rule == "online":
            train_online(som, x, gauss, alpha, width, order)
        else:
            train_batch(som, x, gauss, width, args.batch_epochs)
        if som.weights.is_cuda:
            torch.cuda.synchronize()
        return som.weights.cpu()

    torch_run("online", torch.float64)  # warm-up (first-call overheads), not timed
    for rule in ("online", "batch"):
        ms = minisom_like(args.side, args.side, args.dim, init, sigma0, 1.0 if rule == "batch"
                          else 0.5, constant_rate=rule == "batch")
        xn = data.numpy()
        if rule == "online":
            t_ref, _ = timed(lambda: ms.train(xn[order[0].numpy()], order.shape[1]))
        else:
            t_ref, _ = timed(lambda: ms.train_batch_offline(xn, args.batch_epochs))
        qe_ref, te_ref = quality(lattice, torch.from_numpy(ms.get_weights()), data)
        rows.append(("MiniSom " + importlib.metadata.version("minisom"), rule, "float64",
                     t_ref, qe_ref, te_ref, 1.0, 0.0))
        for dtype in (torch.float64, torch.float32):
            t, w = timed(lambda: torch_run(rule, dtype))
            qe, te = quality(lattice, w, data)
            rows.append((f"torch_ctrl ({args.device})", rule, str(dtype).split(".")[-1], t, qe, te,
                         t_ref / t, 100 * (qe - qe_ref) / qe_ref))

    steps = f"online: {order.shape[1]} steps; batch: {args.batch_epochs} passes"
    print(f"\n{args.samples} samples in R^{args.dim}, {args.side}x{args.side} rectangular lattice, "
          f"Gaussian kernel, {steps}, torch threads {args.threads}\n")
    print("| implementation | rule | dtype | train time (s) | quantization error | "
          "topographic error | speed-up | QE vs MiniSom (%) |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for name, rule, dt, t, qe, te, speed, dqe in rows:
        print(f"| {name} | {rule} | {dt} | {t:.3f} | {qe:.4f} | {te:.4f} | {speed:.1f}x | "
              f"{dqe:+.3f} |")
    batch = [r for r in rows if r[1] == "batch" and r[0].startswith("torch") and r[2] == "float32"]
    print(f"\nbatch_map_speedup_vs_minisom: {batch[0][6]:.1f}")


if __name__ == "__main__":
    main()
