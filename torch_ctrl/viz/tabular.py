"""Figures of tabular learning runs (thesis section 2.6): RMS error per episode of several learners
side by side, and the fraction of a population whose greedy policy is optimal."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import torch

SHOWN_LEARNERS = 5  # individual learners drawn faintly behind each population mean


def rms_error_figure(rms: Mapping[str, torch.Tensor]) -> plt.Figure:
    """One panel per learner (``{name: (P, episodes)}`` RMS errors): population mean, 10-90 %
    band and a few individual learners, against the episode index."""
    fig, axes = plt.subplots(1, len(rms), figsize=(4.2 * len(rms), 3.4), sharey=True,
                             squeeze=False)
    for ax, (name, err) in zip(axes[0], rms.items()):
        err = err.detach().double().cpu()
        episode = torch.arange(1, err.shape[1] + 1)
        for row in err[:SHOWN_LEARNERS]:
            ax.plot(episode, row, color="0.75", lw=0.6)
        low, high = torch.quantile(err, torch.tensor([0.1, 0.9], dtype=err.dtype), dim=0)
        ax.fill_between(episode, low, high, color="C0", alpha=0.25, label="10-90 %")
        ax.plot(episode, err.mean(0), color="C0", lw=1.5, label=f"mean of {err.shape[0]}")
        ax.set_title(name)
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("RMS error to the exact values")
    axes[0][0].legend(loc="upper right")
    fig.tight_layout()
    return fig


def greedy_optimal_figure(greedy_optimal: Mapping[str, torch.Tensor]) -> plt.Figure:
    """Fraction of the population whose greedy policy is optimal after each episode, one line per
    learner (``{name: (P, episodes) bool}``)."""
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for name, ok in greedy_optimal.items():
        ok = ok.detach().cpu().double()
        ax.plot(torch.arange(1, ok.shape[1] + 1), ok.mean(0), lw=1.2, label=name)
    ax.set_xscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("fraction with optimal greedy policy")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig
