"""Population contract (DESIGN 2.1): learner i of a seed-s run equals a population-1 run of s + i."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.experiments.docking import simulate

SHORT = ("env.duration=120", "env.success_time=40", "logger=none",
         "env.disturbance.amplitude=[0.3,0.3]", "env.loops.lateral.bandwidth=0.05")


@pytest.mark.parametrize("preset", ["docking_pd", "docking_neurofuzzy"])
def test_learner_i_equals_population_one_with_seed_plus_i(preset):
    big = simulate(make_cfg(f"experiment={preset}", "population=3", "seed=5", *SHORT))
    assert sum(not r["success"] for rs in big["records"] for r in rs) > 0  # trials do fail
    for i in range(3):
        one = simulate(make_cfg(f"experiment={preset}", "population=1", f"seed={5 + i}", *SHORT))
        assert one["records"][0] == big["records"][i]
        assert {k: v[0] for k, v in one["last"].items()} == {k: v[i] for k, v in big["last"].items()}
        assert torch.equal(one["sim"].x[0], big["sim"].x[i])
        if one["controller"] is not None:
            assert torch.equal(one["controller"].q[0], big["controller"].q[i])
