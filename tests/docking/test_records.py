"""A failed trial's statistics include the sample where it crossed the bound."""

from __future__ import annotations

from tests.conftest import make_cfg
from tests.docking.helpers import records, run


def test_failed_trial_records_the_crossing_sample():
    cfg = make_cfg("experiment=docking_pd", "population=2", "env.duration=400",
                   "env.success_time=400", "policy.bandwidth=0.001",
                   "env.sensor.position_noise=0", "env.sensor.angle_noise=0",
                   "logger.figures=false", "logger.tensorboard=false")
    trainer, _ = run(cfg)
    h = trainer.history
    p_bound, r_bound = float(cfg.env.bounds.error), float(cfg.env.bounds.rate)
    failed = 0
    for i in range(2):                      # learners 2i (y) and 2i + 1 (z) share the trials
        for k, rec in enumerate(records(trainer, i)):
            if rec["success"] == 1:
                continue
            failed += 1
            axes = slice(2 * i, 2 * i + 2)
            assert (h["max_e_p2p"][axes, k] >= p_bound).any() or \
                (h["max_e_p2p_rate"][axes, k] >= r_bound).any()
    assert failed
