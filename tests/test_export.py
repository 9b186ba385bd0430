"""The exported greedy controller equals the library's policy on a grid of states and runs in a
fresh interpreter that has torch but not torch_ctrl."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import evaluate
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.export import GreedyController, export_ct, main
from train import main as main_of_train

ROOT = Path(__file__).resolve().parents[1]
RUN = ["population=2", "trials=2", "env.trial_time=2.0", "dtype=float64", "logger=none",
       "learner.test_trial=false", "trainer.compile=false"]


def _train(run_dir: Path, *extra: str) -> Path:
    """``python train.py`` of ``RUN`` into ``run_dir``, in-process (Hydra parses ``sys.argv``,
    as tests/test_cli.py: Hydra's own ``.hydra/``, no second interpreter to start)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["train.py", *RUN, *extra, f"hydra.run.dir={run_dir}",
                                 "hydra/job_logging=disabled", "hydra/hydra_logging=disabled"])
        main_of_train()                                 # returns: no SystemExit
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    return run_dir / "checkpoint.pt"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    return _train(tmp_path_factory.mktemp("run"))


def grid() -> torch.Tensor:
    th = torch.linspace(-math.pi, math.pi, 13, dtype=torch.float64)
    om = torch.linspace(-6.0, 6.0, 11, dtype=torch.float64)     # also outside omega_max
    return torch.stack(torch.meshgrid(th, om, indexing="ij"), -1).reshape(-1, 2)


def library_policy(checkpoint: Path, learner: int, states: torch.Tensor) -> torch.Tensor:
    """The library's greedy command of ``learner`` at each state: ``ValueLearner.evaluate`` for
    dV/dx, then ``ValueGradientPolicy.act`` without noise (as the run's test trial acts)."""
    trainer, _ = build_run(evaluate.run_config(checkpoint), shaped_start=False)
    trainer.load_state_dict(evaluate.load_checkpoint(checkpoint)["state"]["trainer"])
    out = []
    for s in states:
        x = s.expand(trainer.P, -1).clone()
        est = trainer.learner.evaluate(x, x)
        out.append(trainer.policy.act(x, est.grad_x)[learner])
    return torch.stack(out)


def test_exported_controller_equals_the_library_policy_in_a_fresh_interpreter(checkpoint,
                                                                              tmp_path):
    states = grid()
    torch.save(states, tmp_path / "states.pt")
    code = ("import torch\n"
            "try:\n    import torch_ctrl\nexcept ModuleNotFoundError:\n    pass\n"
            "else:\n    raise SystemExit('torch_ctrl is importable')\n"
            f"x = torch.load({str(tmp_path / 'states.pt')!r})\n")
    for learner in (0, 1):
        path = tmp_path / f"controller{learner}.pt"
        export_ct(checkpoint, learner).save(str(path))
        code += (f"c = torch.jit.load({str(path)!r})\n"
                 f"torch.save(c(x), {str(tmp_path / f'u{learner}.pt')!r})\n")
    # one fresh interpreter loads both controllers; -S: no site hooks (the editable install of
    # torch_ctrl lives in one), only torch's dir
    site = str(Path(torch.__file__).resolve().parents[1])   # torch's site-packages
    out = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": site, "PATH": os.environ["PATH"]},
                         timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    for learner in (0, 1):
        exported = torch.load(tmp_path / f"u{learner}.pt")
        expected = library_policy(checkpoint, learner, states)
        assert exported.shape == (len(states), 1) and exported.abs().max() > 1e-3
        torch.testing.assert_close(exported, expected, rtol=1e-12, atol=1e-12)


def test_exported_value_gradient_is_the_value_learners(checkpoint):
    program = export_ct(checkpoint, 1)
    states = grid()[:20]
    v, dv_dx = program.value(states)
    trainer, _ = build_run(evaluate.run_config(checkpoint))
    trainer.load_state_dict(evaluate.load_checkpoint(checkpoint)["state"]["trainer"])
    for s, vi, gi in zip(states, v, dv_dx):
        x = s.expand(2, 2).clone()
        est = trainer.learner.evaluate(x, x)
        torch.testing.assert_close(gi, est.grad_x[1], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(vi, est.value[1], rtol=1e-12, atol=1e-12)
    with torch.no_grad(), pytest.raises(Exception, match="grad mode"):
        program(states)
    assert program.gain.original_name == "ConstantGain"      # the pendulum's (0, 1/(m l^2))


def test_export_refuses_a_learner_the_checkpoint_lacks(checkpoint):
    with pytest.raises(ConfigError, match="learner=2 is invalid: the checkpoint has population 2"):
        export_ct(checkpoint, 2)


@pytest.mark.parametrize("plant,overrides", [
    ("pendulum", ["model=affine"]),                      # a learned control-affine model: b(x)
    ("pendulum", ["model=nrbf", "model.network.counts=[5,5,2]"]),   # a learned full model
    ("pendulum", ["model=mlp", "model.network.hidden=[8]"]),         # a learned MLP model
    ("cartpole", ["env=cartpole", "approximator.counts=[3,3,5,5]"]),   # known, gain of theta
])
def test_a_learned_or_state_dependent_model_gain_goes_into_the_program(tmp_path, plant,
                                                                       overrides):
    """Every model kind exports: the program differentiates the learner's own model inside it
    (its gain depends on the state) and commands what the library's policy commands."""
    checkpoint = _train(tmp_path / "run", *overrides)
    n = 4 if plant == "cartpole" else 2
    states = torch.rand(40, n, generator=torch.Generator().manual_seed(1),
                        dtype=torch.float64) * 4 - 2
    for learner in (0, 1):
        program = export_ct(checkpoint, learner)
        assert program.gain.original_name == "ModelGain"       # the model, not a constant
        expected = library_policy(checkpoint, learner, states)
        assert expected.abs().max() > 1e-3
        torch.testing.assert_close(program(states), expected, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_exported_docking_controller_equals_the_library_policy(tmp_path):
    """A docking CT-RL checkpoint's lateral learner, exported, commands as the library does."""
    from torch_ctrl.experiments import docking
    from torch_ctrl.export import export_docking
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run_dir = tmp_path / "run"
    out = subprocess.run([sys.executable, "train.py", "experiment=docking_ctrl", "population=1",
                          "env.controller_dt=1.0", "learner.integrator=exact",
                          "policy.exploration.discretisation=unit",
                          "env.duration=400", "init.grid_points=9", "logger=none",
                          f"hydra.run.dir={run_dir}"], capture_output=True, text=True, cwd=ROOT,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    checkpoint = run_dir / "checkpoint.pt"
    g = torch.linspace(-1.2, 1.2, 9, dtype=torch.float64)
    states = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    trainer = docking.build_run(evaluate.run_config(checkpoint))[0]
    trainer.learner.value.load_state_dict(
        evaluate.load_checkpoint(checkpoint)["state"]["trainer"]["value"])
    for learner in (0, 1):
        program = export_docking(checkpoint, learner)
        expected = []
        for s in states:
            x = s.expand(trainer.P, 2).clone()
            est = trainer.learner.evaluate(x, x)
            expected.append(trainer.policy.act(x, est.grad_x)[learner])
        expected = torch.stack(expected)
        assert expected.abs().max() > 0.5                 # the PD-shaped command, saturating
        torch.testing.assert_close(program(states), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_a_docking_learner_with_a_learned_model_exports_its_model(tmp_path):
    """``model=affine`` on the docking: the program carries each lateral learner's learned gain
    network (``ModelGain``) and commands as the library does."""
    from torch_ctrl.experiments import docking
    from torch_ctrl.export import export_docking
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run_dir = tmp_path / "run"
    out = subprocess.run([sys.executable, "train.py", "experiment=docking_ctrl", "model=affine",
                          "population=1", "env.controller_dt=1.0", "learner.integrator=exact",
                          "policy.exploration.discretisation=unit", "env.duration=400",
                          "init.grid_points=9", "logger=none", f"hydra.run.dir={run_dir}"],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    checkpoint = run_dir / "checkpoint.pt"
    trainer = docking.build_run(evaluate.run_config(checkpoint))[0]
    state = evaluate.load_checkpoint(checkpoint)["state"]["trainer"]
    trainer.learner.value.load_state_dict(state["value"])
    trainer.model.load_state_dict(state["model"])
    g = torch.linspace(-1.2, 1.2, 7, dtype=torch.float64)
    states = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    for learner in (0, 1):
        program = export_docking(checkpoint, learner)
        assert program.gain.original_name == "ModelGain"
        expected = []
        for s in states:
            x = s.expand(trainer.P, 2).clone().to(trainer.env.x)
            est = trainer.learner.evaluate(x, x)
            expected.append(trainer.policy.act(x, est.grad_x)[learner])
        expected = torch.stack(expected).double()
        assert expected.abs().max() > 0.5
        torch.testing.assert_close(program(states), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_exported_mimo_controller_commands_both_axes_and_refuses_a_missing_learner(tmp_path):
    """A MIMO checkpoint (one learner per simulation): the exported learner takes the 4-D joint
    state and commands ``(u_y, u_z)`` as the library does; learner 1 of a population of 1 does
    not exist and is refused by name."""
    from torch_ctrl.experiments import docking
    from torch_ctrl.export import export_docking
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run_dir = tmp_path / "run"
    out = subprocess.run([sys.executable, "train.py", "experiment=docking_mimo", "population=1",
                          "env.duration=400", "approximator.counts=[5,5,5,5]", "logger=none",
                          f"hydra.run.dir={run_dir}"], capture_output=True, text=True, cwd=ROOT,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    checkpoint = run_dir / "checkpoint.pt"
    states = torch.rand(30, 4, generator=torch.Generator().manual_seed(0),
                        dtype=torch.float64) * 2.4 - 1.2
    trainer = docking.build_run(evaluate.run_config(checkpoint))[0]
    trainer.learner.value.load_state_dict(
        evaluate.load_checkpoint(checkpoint)["state"]["trainer"]["value"])
    expected = []
    for s in states:                                                    # one learner (P = 1)
        x = s[None].clone()
        expected.append(trainer.policy.act(x, trainer.learner.evaluate(x, x).grad_x)[0])
    expected = torch.stack(expected)                                    # (30, 2)
    assert expected.shape == (30, 2) and expected.abs().max() > 0.5
    torch.testing.assert_close(export_docking(checkpoint, 0)(states), expected, rtol=1e-12,
                               atol=1e-12)
    with pytest.raises(ConfigError, match="learner=1"):
        export_docking(checkpoint, 1)


class _Quadratic(torch.nn.Module):
    """A one-learner value ``V(x) = |x|^2`` with the approximators' shapes (1, B, n) -> (1, B, 1)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x ** 2).sum(-1, keepdim=True)


def test_controller_answers_in_the_inputs_dtype_and_takes_one_state():
    value = torch.jit.trace(_Quadratic(), torch.zeros(1, 4, 2))
    gain = torch.tensor([[0.0], [1.0]])                              # a float32 run
    controller = torch.jit.script(GreedyController(value, gain, u_max=2.0, c=0.5))
    x = torch.tensor([[1.0, 0.5], [0.2, -0.3]], dtype=torch.float64)
    u = controller(x)
    assert u.dtype == torch.float64 and u.shape == (2, 1)
    one = controller(x[1])
    assert one.shape == (1,) and one.dtype == torch.float64 and torch.equal(one, u[1])
    v, dv = controller.value(x[0])
    assert v.shape == () and dv.shape == (2,) and dv.dtype == torch.float64
    assert torch.allclose(dv, 2 * x[0])


def _run_dir(tmp_path: Path, *overrides: str) -> Path:
    """A run directory holding the composed config of ``overrides`` and a stand-in checkpoint
    (refused before it is read)."""
    (tmp_path / ".hydra").mkdir(parents=True)
    OmegaConf.save(make_cfg(*overrides), tmp_path / ".hydra" / "config.yaml")
    (tmp_path / "checkpoint.pt").write_bytes(b"never read")
    return tmp_path / "checkpoint.pt"


@pytest.mark.parametrize("case", ["missing", "neurofuzzy", "random_walk", "damaged"])
def test_export_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    if case == "missing":
        checkpoint, named = tmp_path / "nothing.pt", "no such file"
    elif case == "neurofuzzy":
        checkpoint = _run_dir(tmp_path, "experiment=docking_neurofuzzy")
        named = "policy=neurofuzzy has no value function to export"
    elif case == "random_walk":
        checkpoint = _run_dir(tmp_path, "experiment=random_walk_td0")
        named = "a task=random_walk run has no greedy controller to export"
    else:
        checkpoint = _run_dir(tmp_path, *RUN)
        named = "damaged"
    with pytest.raises(SystemExit) as exc:
        main([str(checkpoint), str(tmp_path / "out.pt")])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.startswith("export error: ") and named in err and err.count("\n") == 1
    assert not (tmp_path / "out.pt").exists()


def test_a_fitted_value_iteration_checkpoint_exports_its_greedy_controller(tmp_path):
    """``learner=fvi``: the exported controller of learner 1 commands what the run's policy
    commands on learner 1's value (the goal-peaked value, nested approximators and all), and
    ``experiment=evaluate`` refuses the run in one line, naming the export."""
    from torch_ctrl.ct.fvi import value_and_gradient
    from torch_ctrl.experiments import _fvi

    run_dir = tmp_path / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", [
            "train.py", "experiment=pendulum_fvi", "population=2", "dtype=float64", "logger=none",
            "learner.iterations=2", "learner.samples=128", "learner.horizon=4",
            "learner.epochs=1", "learner.batch=64", "learner.test_every=0",
            "approximator.hidden=[8]", "env.trial_time=2.0", f"hydra.run.dir={run_dir}",
            "hydra/job_logging=disabled", "hydra/hydra_logging=disabled"])
        main_of_train()
    ck = run_dir / "checkpoint.pt"
    controller = export_ct(ck, learner=1)
    trainer, _, policy = _fvi.build_run(evaluate.run_config(ck))
    trainer.load_state_dict(evaluate.load_checkpoint(ck)["state"]["trainer"])
    x = grid()
    _, g = value_and_gradient(trainer.value, x[None].expand(trainer.P, -1, -1))
    expected = policy.act(x[None].expand(trainer.P, -1, -1), g)[1]
    assert torch.allclose(controller(x), expected, atol=1e-10, rtol=0)
    cfg = make_cfg("experiment=evaluate", f"evaluate.checkpoint={ck}")
    with pytest.raises(ConfigError, match="a learner=fvi run .*torch_ctrl.export"):
        experiments.validate(cfg)
