from types import SimpleNamespace

import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from torch_ctrl.logging import RunLogger
from torch_ctrl.viz.som import projection_figure
from torch_ctrl.som.monitor import SOMMonitor, wrap_periodic
from torch_ctrl.som.settings import SOMSettings
from torch_ctrl.som.sources import swing_up_value, synthetic_swing_up


def test_monitor_fits_every_k_trials_and_logs_figure_embedding_and_scalars(tmp_path):
    visited = synthetic_swing_up(600)
    logger = RunLogger(tmp_path, tensorboard=True)
    monitor = SOMMonitor(logger, SOMSettings(epochs=5), rows=3, cols=4, every=2,
                         value=swing_up_value, periodic=(True, False), max_samples=250,
                         draw=projection_figure)
    trainer = SimpleNamespace(trajectory=[], completed=torch.zeros(2, dtype=torch.long))
    for part in visited.states.chunk(4):                  # four "trials" of a population of 2
        trainer.trajectory += [(torch.stack([x, -x]), torch.zeros(2, 1)) for x in part]
        monitor(trainer, torch.tensor([False, True]))     # the other learner's trial end: no-op
        trainer.completed += 1
        monitor(trainer, torch.tensor([True, True]))
    logger.flush()
    assert [h["trial"] for h in monitor.history] == [2, 4]
    assert all(h["samples"] <= 250 for h in monitor.history)
    assert all(0 < h["variance_kept"] <= 1 for h in monitor.history)
    events = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0, "images": 0})
    events.Reload()
    assert [e.step for e in events.Scalars("som/quantization_error")] == [2, 4]
    assert [e.step for e in events.Images("figures/som_monitor")] == [2, 4]
    assert (tmp_path / "figures" / "som_monitor.png").exists()
    meta = list((tmp_path / "tb").glob("*/som_monitor/metadata.tsv"))
    assert len(meta) == 2 and meta[0].read_text().splitlines()[0] == "V\thits"
    logger.close()


def test_wrap_periodic_wraps_only_angles():
    x = torch.tensor([[3 * torch.pi / 2, 7.0]], dtype=torch.float64)
    assert torch.allclose(wrap_periodic(x, (True, False)),
                          torch.tensor([[-torch.pi / 2, 7.0]], dtype=torch.float64))
