"""TensorBoard writer wrapper: scalars, figures (also saved as PNG), histograms, hparams,
embeddings.

Tags are grouped with ``/`` (``charts/``, ``losses/``, ``values/``, ``policy/``, ``eval/``,
``perf/``, ``figures/``); each experiment documents its tags and their x-axis in ``docs/``.

TensorBoard names a run by its events' folder under ``--logdir``. A single run's events are in
``<run dir>/tb``; a sweep job's in ``<run dir>/tb/<its overrides>`` (``sweep_run_name``), so
that ``tensorboard --logdir multirun/DATE/TIME`` names each job's run ``0/tb/learner.eta_v=25``,
not by its number alone.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from torch.utils.tensorboard import SummaryWriter  # noqa: E402


NAME_CHARS = 160        # a sweep job's run name at most (a file name may hold 255 bytes)


def sweep_run_name() -> str | None:
    """The TensorBoard run name of the Hydra sweep job now running: its overrides, sorted and
    joined by ``,`` (``learner.eta_v=25,seed=1``; a ``/`` becomes ``_``, a name longer than
    ``NAME_CHARS`` is cut and ends in a digest of the whole); ``None`` outside a sweep."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return None
    overrides = sorted(HydraConfig.get().overrides.task)
    name = re.sub(r"[/\\\0]", "_", ",".join(overrides)) or "job"
    if len(name) > NAME_CHARS:
        digest = hashlib.sha256(name.encode()).hexdigest()[:8]
        name = f"{name[:NAME_CHARS - 9]}~{digest}"
    return name


class RunLogger:
    """Writes one run's TensorBoard events into ``run_dir/tb`` (a sweep job's into
    ``run_dir/tb/<run_name>``) and its figures into ``run_dir/figures/*.png``.

    With ``tensorboard=False`` nothing is written to TensorBoard, but figures are still saved as
    PNG (``save_png=False`` turns that off too). ``run_name`` (default: ``sweep_run_name()``,
    ``None`` outside a sweep) names the run's events folder under ``tb/``.
    """

    def __init__(self, run_dir: str | Path, tensorboard: bool = True, save_png: bool = True,
                 flush_secs: int = 10, run_name: str | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.figure_dir = self.run_dir / "figures"
        self.save_png = save_png
        name = run_name if run_name is not None else sweep_run_name()
        self.events_dir = self.run_dir / "tb" / name if name else self.run_dir / "tb"
        self.writer = (SummaryWriter(log_dir=str(self.events_dir), flush_secs=flush_secs)
                       if tensorboard else None)

    def scalar(self, tag: str, value: float, step: int) -> None:
        """Log one scalar ``value`` under ``tag`` at x-axis position ``step``."""
        if self.writer is not None:
            self.writer.add_scalar(tag, float(value), step)

    def scalars(self, values: Mapping[str, float], step: int) -> None:
        """Log several scalars (``{tag: value}``) at the same ``step``."""
        for tag, value in values.items():
            self.scalar(tag, value, step)

    def histogram(self, tag: str, values: torch.Tensor, step: int) -> None:
        """Log a histogram of ``values``."""
        if self.writer is not None:
            self.writer.add_histogram(tag, values.detach().float().cpu(), step)

    def figure(self, tag: str, fig: plt.Figure, step: int = 0) -> Path | None:
        """Save ``fig`` as ``figures/<tag tail>.png`` and log it under ``tag``; closes it."""
        path = None
        if self.save_png:
            self.figure_dir.mkdir(parents=True, exist_ok=True)
            path = self.figure_dir / f"{tag.split('/')[-1]}.png"
            fig.savefig(path, dpi=110, bbox_inches="tight")
        if self.writer is not None:
            self.writer.add_figure(tag, fig, step, close=False)
        plt.close(fig)
        return path

    def embedding(self, mat: torch.Tensor, metadata: list | None = None,
                  metadata_header: list[str] | None = None, tag: str = "default",
                  step: int = 0) -> None:
        """Log vectors to TensorBoard's embedding projector."""
        if self.writer is not None:
            self.writer.add_embedding(mat.detach().float().cpu(), metadata=metadata,
                                      metadata_header=metadata_header, tag=tag, global_step=step)

    def hparams(self, hparams: Mapping[str, Any], metrics: Mapping[str, float]) -> None:
        """Write flat ``hparams`` and final ``metrics`` into this run (``hparams/`` plugin)."""
        if self.writer is None:
            return
        clean = {k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                 for k, v in hparams.items()}
        self.writer.add_hparams(clean, {f"hparam/{k}": float(v) for k, v in metrics.items()},
                                run_name=".")

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
