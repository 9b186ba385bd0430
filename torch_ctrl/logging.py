"""TensorBoard writer wrapper: scalars, figures (also saved as PNG), histograms, hparams,
embeddings.

Tags are grouped with ``/`` (``charts/``, ``losses/``, ``values/``, ``policy/``, ``eval/``,
``perf/``, ``figures/``); each experiment documents its tags and their x-axis in ``docs/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from torch.utils.tensorboard import SummaryWriter  # noqa: E402


class RunLogger:
    """Writes one run's TensorBoard events into ``run_dir/tb`` and its figures into
    ``run_dir/figures/*.png``.

    With ``tensorboard=False`` nothing is written to TensorBoard, but figures are still saved as
    PNG (``save_png=False`` turns that off too).
    """

    def __init__(self, run_dir: str | Path, tensorboard: bool = True, save_png: bool = True,
                 flush_secs: int = 10) -> None:
        self.run_dir = Path(run_dir)
        self.figure_dir = self.run_dir / "figures"
        self.save_png = save_png
        self.writer = (SummaryWriter(log_dir=str(self.run_dir / "tb"), flush_secs=flush_secs)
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
