"""Do this tree's runs write the summaries of another checkout's, bit for bit (eager), and its
compiled runs the eager ones to float rounding? Issue 22's check that its refactoring changed
no number.

    git worktree add /tmp/before 5d106d5          # the commit before issue 22's changes
    python benchmarks/same_summaries.py --baseline /tmp/before
    python benchmarks/same_summaries.py --baseline /tmp/before --runs "pendulum 32 float64"

Each run is ``python train.py <overrides>`` in a subprocess with its tree first on the path
(``PYTHONPATH``, cwd): eager (``trainer.compile=false``) in both trees, and compiled
(``trainer.compile=true``) in this one. ``summary.json``s are compared key by key, less the
wall-clock keys; a key only one tree writes is listed, not compared. Eager: exact equality.
Compiled against this tree's eager: numbers within ``--rtol``, anything else equal. Prints one
table row per run and, last, ``same_summaries: <equal runs>/<runs>``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import DOCKING_ONE_S, ROOT

WALL_CLOCK = {"wall_s", "steps_per_second", "learner_steps_per_s", "compile_s"}
QUIET = ("logger.tensorboard=false", "logger.figures=false")
RUNS = {   # name: overrides (the docking's at shortened durations: the same code, fewer steps)
    "pendulum 32 float64": ("population=32", "dtype=float64", *QUIET),
    "docking_pd": ("experiment=docking_pd", *QUIET),
    "docking_lqg": ("experiment=docking_lqg", *QUIET),
    "docking_neurofuzzy": ("experiment=docking_neurofuzzy", *QUIET),
    "docking_ctrl 1 s": ("experiment=docking_ctrl", *DOCKING_ONE_S, *QUIET),
    "docking_ctrl thesis rates, 1,200 s": ("experiment=docking_ctrl", "env.duration=1200",
                                           *QUIET),
    "docking_mimo": ("experiment=docking_mimo", "env.duration=4000", *QUIET),
}


def summary(tree: Path, overrides: tuple[str, ...], mode: str, out: Path) -> dict:
    """The ``summary.json`` of ``python train.py`` run in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "train.py", *overrides, f"trainer.compile={mode}",
                           f"hydra.run.dir={out}"], cwd=tree, env=env, capture_output=True,
                          text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: train.py {' '.join(overrides)} failed:\n{proc.stderr[-2000:]}")
    return {k: v for k, v in json.loads((out / "summary.json").read_text()).items()
            if k not in WALL_CLOCK}


def differences(a, b, rtol: float, path: str = "") -> list[str]:
    """Where ``a`` and ``b`` differ (numbers beyond ``rtol``; ``rtol=0``: exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) & set(b)) for d in differences(a[k], b[k], rtol,
                                                                        f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b))
                for d in differences(x, y, rtol, f"{path}[{i}]")]
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b))
    if numbers and rtol > 0:
        same = (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=rtol,
                                                                  abs_tol=rtol)
    else:
        same = a == b or (numbers and math.isnan(a) and math.isnan(b))
    return [] if same else [f"{path.lstrip('.')}: {a!r} vs {b!r}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", type=Path, required=True, help="another checkout's root")
    ap.add_argument("--runs", nargs="+", default=list(RUNS), choices=list(RUNS))
    ap.add_argument("--rtol", type=float, default=1e-6,
                    help="compiled against eager: numbers within this relative tolerance")
    ap.add_argument("--no-compiled", action="store_true", help="eager comparison only")
    args = ap.parse_args()
    print(f"| run | eager = baseline's eager | compiled = eager (rtol {args.rtol:g}) "
          "| keys in one tree only |")
    print("| --- | --- | --- | --- |")
    equal = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(args.runs):
            overrides, out = RUNS[name], Path(tmp) / str(i)
            here = summary(ROOT, overrides, "false", out / "here")
            base = summary(args.baseline.resolve(), overrides, "false", out / "base")
            diff = differences(here, base, 0.0)
            only = sorted(set(here) ^ set(base))
            eager = "yes" if not diff else f"no ({len(diff)}: {diff[0]})"
            compiled = "not run"
            if not args.no_compiled:
                cdiff = differences(summary(ROOT, overrides, "true", out / "compiled"), here,
                                    args.rtol)
                compiled = "yes" if not cdiff else f"no ({len(cdiff)}: {cdiff[0]})"
            equal += not diff
            print(f"| {name} | {eager} | {compiled} | {', '.join(only) or '-'} |", flush=True)
    print(f"same_summaries: {equal}/{len(args.runs)}")


if __name__ == "__main__":
    main()
