"""Shared test helpers: compose the project's Hydra config and run tiny experiments."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

os.environ.setdefault("MPLBACKEND", "Agg")
# inductor's first compile in a process checks each vector ISA the CPU reports by building and
# loading a test program (four g++ builds, ~20 s of CPU with a cold cache, ~5 s warm, in each
# xdist worker and train.py subprocess that compiles): the tests trust the CPU's flags instead
# (the ISA chosen is the same; a compiler that could not build it fails the compile tests).
# Set before torch._inductor.config is imported (``import torch`` does not import it)
os.environ.setdefault("TORCHINDUCTOR_VEC_ISA_OK", "1")
CONF = str(Path(__file__).resolve().parents[1] / "conf")
# every training preset: experiment=evaluate needs a trained checkpoint (tests/experiments/
# test_evaluate.py checks it). The dmc_* presets are left out for their cost, not their extra
# (shimmy is in .[dev]): every validation of one compiles its MuJoCo model (about 0.2 s), so
# test_validation_fuzz's ~300 probes of each took 43 s and 64 s (test_cli's checks of both 7 s);
# their keys are the Gymnasium plant's, which the gym_* presets cover, and
# tests/envs/test_gym_plant.py runs each dmc preset
TRAINING_PRESETS = sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml")
                          if p.stem != "evaluate" and not p.stem.startswith("dmc_"))
torch.set_num_threads(1)


def auto_compiles_with(monkeypatch, compile_fn) -> None:
    """``trainer.compile=auto`` compiles however few steps the run has ahead, with
    ``torch.compile`` replaced by ``compile_fn``."""
    from torch_ctrl.trainers import compiled
    monkeypatch.setattr(compiled, "AUTO_MIN_STEPS", 0)
    monkeypatch.setattr(compiled.torch, "compile", compile_fn)


_COMPOSED: dict[tuple[str, ...], object] = {}


def make_cfg(*overrides: str):
    """The composed config of ``python train.py <overrides>``; eager unless the overrides say
    ``trainer.compile`` (a test's run time must not depend on a remembered compile time).
    Each set of overrides is composed once per process (Hydra reads and merges the group YAML
    files anew at each compose: 0.1-0.2 s); every call gets its own deep copy."""
    if not any(o.lstrip("+").startswith("trainer.compile=") for o in overrides):
        overrides = (*overrides, "trainer.compile=false")
    if overrides not in _COMPOSED:
        with initialize_config_dir(config_dir=CONF, version_base="1.3"):
            _COMPOSED[overrides] = compose("config", overrides=list(overrides))
    return copy.deepcopy(_COMPOSED[overrides])


def assert_killed_run_resumes_exactly(args: list[str], tmp_path: Path) -> None:
    """``python train.py *args`` killed with SIGKILL mid-run (after its third periodic
    checkpoint), resumed from its last checkpoint, ends as the uninterrupted run (issue 10)."""
    import signal
    import subprocess
    import sys
    import time

    from torch_ctrl.errors import CheckpointError
    from torch_ctrl.io import load_checkpoint
    from train import train
    train(make_cfg(*args), tmp_path / "full")
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "train.py", *args, "trainer.compile=false",
                             f"hydra.run.dir={killed}"], cwd=Path(CONF).parent,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck, reported, deadline = killed / "checkpoint.pt", 0, time.time() + 60
    while reported < 3 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
        if ck.is_file():
            try:
                reported = load_checkpoint(ck)["state"]["trainer"]["reported"]
            except CheckpointError:
                pass                                 # caught between write and rename: retry
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    at_kill = load_checkpoint(ck)["state"]["trainer"]["reported"]
    assert 3 <= at_kill < make_cfg(*args).trials        # killed mid-run, after some checkpoints
    train(make_cfg(*args, f"resume={ck}"), tmp_path / "resumed")
    full, resumed = (load_checkpoint(tmp_path / d / "checkpoint.pt")["state"]["trainer"]
                     for d in ("full", "resumed"))
    for name, h in full["history"].items():
        assert torch.equal(resumed["history"][name].nan_to_num(-1), h.nan_to_num(-1)), name
    for key, w in full["value"].items():
        assert torch.equal(resumed["value"][key], w), key


@pytest.fixture
def cfg_factory():
    return make_cfg
