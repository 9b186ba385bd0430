"""A failed trial's statistics include the sample where it crossed the bound."""

from __future__ import annotations

from tests.conftest import make_cfg
from torch_ctrl.experiments.docking import simulate


def test_failed_trial_records_the_crossing_sample():
    cfg = make_cfg("experiment=docking_pd", "population=2", "env.duration=400",
                   "env.success_time=400", "policy.bandwidth=0.001",
                   "env.sensor.position_noise=0", "env.sensor.angle_noise=0",
                   "logger.figures=false", "logger.tensorboard=false")
    result = simulate(cfg)
    failed = [r for rs in result["records"] for r in rs if not r["success"]]
    assert failed
    p_bound, r_bound = float(cfg.env.bounds.error), float(cfg.env.bounds.rate)
    for rec in failed:
        assert rec["max_e_p2p"] >= p_bound or rec["max_e_p2p_rate"] >= r_bound
