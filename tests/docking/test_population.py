"""Population contract (docs/architecture.md#population-contract): learner i of a seed-s run
equals a population-1 run of s + i."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import make_cfg
from tests.docking.helpers import records, run

SHORT = ("env.duration=120", "env.success_time=40", "logger=none",
         "env.disturbance.amplitude=[0.3,0.3]", "env.loops.lateral.bandwidth=0.05")


@pytest.mark.parametrize("preset", ["docking_pd", "docking_neurofuzzy", "docking_ctrl"])
def test_learner_i_equals_population_one_with_seed_plus_i(preset):
    extra = ("env.controller_dt=1.0", "learner.integrator=exact",
             "policy.exploration.discretisation=unit", "init.grid_points=9") \
        if preset == "docking_ctrl" else ()
    big, big_rec = run(make_cfg(f"experiment={preset}", "population=3", "seed=5", *SHORT, *extra))
    assert sum(r["success"] == 0 for i in range(3) for r in records(big, i)) > 0  # trials fail
    for i in range(3):
        one, one_rec = run(make_cfg(f"experiment={preset}", "population=1", f"seed={5 + i}",
                                    *SHORT, *extra))
        assert records(one, 0) == records(big, i)
        assert {k: v[0] for k, v in one_rec.values("last").items()} == \
            {k: v[i] for k, v in big_rec.values("last").items()}
        assert torch.equal(one.env.sim.x[0], big.env.sim.x[i])
        if one.learner is not None:
            for a, b in zip(one.learner.params, big.learner.params):
                assert torch.equal(a, b[2 * i: 2 * i + 2])
        if hasattr(one.policy, "controller"):
            assert torch.equal(one.policy.controller.q[0], big.policy.controller.q[i])
