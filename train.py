"""Hydra entry point: compose the config, validate it, run its task, print the summary.

    python train.py                                  # thesis pendulum swing-up (chapter 5)
    python train.py population=32 trials=20 seed=0  # 32 independent learners in one batch
    python train.py experiment=random_walk_td0       # any preset under conf/experiment/
    python train.py -m learner.eta_v=25,50,100       # a sweep

``train(cfg, run_dir)`` is the plain, testable function behind the ``@hydra.main`` wrapper.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from torch_ctrl import experiments
from torch_ctrl.errors import CheckpointError, ConfigError, DivergenceError


def train(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate ``cfg``, run its task into ``run_dir``, return the summary dict."""
    return experiments.run(cfg, run_dir)


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        summary = train(cfg, run_dir)
    except ConfigError as exc:
        print(f"config error: {exc}", file=sys.stderr)
        sys.exit(2)
    except (DivergenceError, CheckpointError) as exc:
        print(f"run stopped: {exc}", file=sys.stderr)
        sys.exit(3)
    objective = summary.get("objective")
    print(f"summary: {run_dir / 'summary.json'}")
    return None if objective is None else float(objective)


if __name__ == "__main__":
    main()
