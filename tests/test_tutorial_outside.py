"""docs/plants.md's tutorial, run as a new user runs it: its two files written into a folder
outside the checkout (``tmp_path``), its commands run from there as documented (absolute
``PYTHONPATH`` and ``hydra.searchpath`` from ``$PWD``, ``train.py`` through ``$TORCH_CTRL``)."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "plants.md"
FENCE = re.compile(r"^```(\w+)(?: (\S+))?\n(.*?)^```", re.S | re.M)


def tutorial(workdir: Path) -> list[str]:
    """Write the tutorial's files into ``workdir``; return the commands of its block that runs
    from outside the checkout (the one that sets ``TORCH_CTRL``)."""
    commands = []
    for lang, path, body in FENCE.findall(DOC.read_text()):
        if path:
            (workdir / path).parent.mkdir(parents=True, exist_ok=True)
            (workdir / path).write_text(body)
        elif lang == "bash" and "export TORCH_CTRL=" in body:
            commands += [line for line in body.splitlines()
                         if line.strip() and not line.startswith("export TORCH_CTRL=")]
    return commands


def test_the_tutorial_trains_from_a_folder_outside_the_checkout(tmp_path):
    assert not tmp_path.resolve().is_relative_to(ROOT)
    commands = tutorial(tmp_path)
    assert len(commands) == 3 and all(c.startswith('PYTHONPATH="$PWD/my_plants"')
                                      for c in commands)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(TORCH_CTRL=str(ROOT), MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    lines = []
    for command in commands:
        out = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-3000:]
        lines.append(out.stdout.strip().splitlines()[-2])       # the result line
    assert "success_rate 1.00 | median first success trial 5" in lines[0], lines[0]
    assert "success_rate 1.00" in lines[1], lines[1]
    assert "final_held_rate 1.00 (4/4 final tests hold)" in lines[2], lines[2]
    assert "median first success trial 1 " in lines[2], lines[2]
    runs = sorted(tmp_path.glob("outputs/*/*/summary.json"))
    assert len(runs) == 3                              # in the user's folder, not the checkout
    assert {json.loads(p.read_text())["plant"] for p in runs} == {"my_plant.MassSpringDamper"}
