"""A ``hydra.searchpath`` entry that is not there (a relative folder from another directory, a
package not on the path) is one line naming it and the current directory, exit 2, before
anything is composed, whether or not the run would compose without it (issue 34)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ["population=1", "trials=1", "env.trial_time=0.5", "logger=none"]


def _train(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("entry, says", [
    ("file://my_plants/conf", "no folder my_plants/conf in the current directory {cwd} "),
    ("file://{cwd}/none", "no folder {cwd}/none"),
    ("pkg://no_such_package.conf", "no package no_such_package.conf on the Python path"),
])
@pytest.mark.parametrize("group", [["env=spring"], []])     # fails to compose, or would not
def test_a_missing_search_path_is_one_line_and_exit_2(tmp_path, entry, says, group):
    entry = entry.format(cwd=tmp_path)
    out = _train(tmp_path, f"hydra.searchpath=[{entry}]", *group, *TINY)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and out.stdout == ""
    assert out.stderr.startswith(f"config error: hydra.searchpath: {entry}: "
                                 f"{says.format(cwd=tmp_path)}")
    assert "UserWarning" not in out.stderr and not (tmp_path / "outputs").exists()


def test_a_search_path_that_is_there_runs(tmp_path):
    conf = tmp_path / "my_conf" / "env"
    conf.mkdir(parents=True)
    (conf / "spring.yaml").write_text((ROOT / "conf" / "env" / "pendulum.yaml").read_text())
    out = _train(tmp_path, "hydra.searchpath=[file://my_conf]", "env=spring", *TINY,
                 f"hydra.run.dir={tmp_path / 'run'}")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "run" / "summary.json").is_file()
