"""Smoke: ``train(cfg)`` of both presets with a short run writes summary, TensorBoard and figures."""

from __future__ import annotations

import json

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import train
from tests.conftest import make_cfg


@pytest.mark.parametrize("preset", ["docking_pd", pytest.param("docking_neurofuzzy", marks=pytest.mark.slow)])
def test_train_writes_summary_tensorboard_and_figures(preset, tmp_path):
    cfg = make_cfg(f"experiment={preset}", "population=2", "env.duration=100",
                   "env.success_time=50", "policy.explore_until=50" if "fuzzy" in preset
                   else "env.reward=linear")
    summary = train.train(cfg, tmp_path)
    disk = json.loads((tmp_path / "summary.json").read_text())
    assert disk["objective"] == summary["objective"] == summary["last_400s"]["rms_e_p2p"]
    assert summary["trial_success_rate"] == 1.0 and summary["trials"] == 4
    assert summary["trial_durations"] == [[50.0, 50.0], [50.0, 50.0]]
    for key in ("rms_e_p2p", "max_e_p2p", "rms_e_p2p_rate", "max_e_p2p_rate", "fuel_per_400s"):
        assert 0 < summary["last_400s"][key] < float("inf")
    for name in ("errors", "rates", "forces", "trial_durations"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 1000
    ev = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0, "images": 0})
    ev.Reload()
    tags = ev.Tags()["scalars"]
    assert {"charts/l1/trial_duration", "charts/l0/trial_rms_e_p2p",
            "charts/window_success_rate", "perf/steps_per_second"} <= set(tags)
    assert [s.step for s in ev.Scalars("charts/l0/trial_duration")] == [0, 1]
    assert "figures/errors" in ev.Tags()["images"]
