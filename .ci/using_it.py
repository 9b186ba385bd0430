"""README.md's "Using it" block, run top to bottom as a user would (issue 23), by hand: not
part of CI (about 20 minutes on 2 cores).

    python .ci/using_it.py                 # from a checkout installed as README.md says
    python .ci/using_it.py --dry-run       # print the commands it would run

Each command runs as written, with three kinds of edit, each printed beside it:
- placeholders get real values: ``outputs/<...>/checkpoint.pt`` becomes the checkpoint of the
  block's first run of the default configuration (``trainer.compile=true``),
  ``my_module.MyPlant`` the tutorial plant of docs/plants.md;
- commands that take an hour or more here are shortened by the overrides in ``SHORTER``
  (the cart-pole's 300 trials, the optuna sweeps' 20 runs);
- ``tensorboard`` (a server) runs for 20 s and passes where it printed its address.
Expected exit codes: 0, except the cluster line on a machine without SLURM (2, one line).
Prints one line per command and last ``using_it: N of M as expected``.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHORTER = {                       # pattern of the command -> overrides appended to it
    r"experiment=cartpole_swingup": ["trials=2"],
    r"hydra/sweeper=": ["hydra.sweeper.n_trials=2"],
}
PLACEHOLDER = re.compile(r"outputs/(<[^>]+>/)+checkpoint\.pt")


def block() -> list[str]:
    """The shell commands of README.md's "Using it" block, continuation lines joined and
    comments dropped."""
    text = (ROOT / "README.md").read_text()
    body = text.split("## Using it", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    commands, pending = [], ""
    for line in body.splitlines():
        code = line.split("  #", 1)[0].rstrip() if not line.lstrip().startswith("#") else ""
        if not code.strip():
            continue
        pending += code.strip()
        if pending.endswith("\\"):
            pending = pending[:-1].rstrip() + " "
            continue
        commands.append(pending)
        pending = ""
    return commands


def tutorial_plant(folder: Path) -> None:
    """docs/plants.md's tutorial plant as ``my_module.MyPlant`` in ``folder``."""
    doc = (ROOT / "docs" / "plants.md").read_text()
    code = doc.split("```python my_plants/my_plant.py\n", 1)[1].split("```", 1)[0]
    (folder / "my_module.py").write_text(code + "\n\nMyPlant = MassSpringDamper\n")


def resumable(command: str) -> bool:
    """Whether ``command`` is a single run of the default configuration (overrides of the keys a
    resume may change only), so that README's ``resume=... trials=40`` line continues it."""
    words = shlex.split(command)
    return words[:2] == ["python", "train.py"] and len(words) > 2 and all(
        w.startswith(("trials=", "logger.", "trainer.")) for w in words[2:])


def prepared(command: str, checkpoint: Path) -> tuple[list[str], list[str]]:
    """``command`` as argv with its placeholders filled and its shortening appended, and the
    edits made (for the report)."""
    edits = []
    if PLACEHOLDER.search(command):
        command = PLACEHOLDER.sub(str(checkpoint), command)
        edits.append(f"checkpoint {checkpoint}")
    if "my_module.MyPlant" in command:
        edits.append("my_module.MyPlant: the tutorial plant")
    argv = shlex.split(command)
    for pattern, extra in SHORTER.items():
        if re.search(pattern, command):
            argv[2:2] = extra            # before any flag: Hydra reads overrides first
            edits.append(" ".join(extra))
    if argv[0] in ("python", "python3"):
        argv[0] = sys.executable
    return argv, edits


def run(argv: list[str], cwd: Path, env: dict) -> tuple[int, str]:
    """Exit code and output tail; ``tensorboard`` stopped after 20 s (0 where it served)."""
    if Path(argv[0]).name == "tensorboard":
        argv = [shutil.which("tensorboard") or "tensorboard", *argv[1:]]
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        time.sleep(20)
        proc.terminate()
        out = proc.communicate()[0]
        return (0 if "http://" in out else 1), out[-300:]
    out = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    return out.returncode, (out.stdout + out.stderr)[-300:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="using_it_"))
    tutorial_plant(work)
    env = {**os.environ, "PYTHONPATH": str(work), "MPLBACKEND": "Agg"}
    commands, checkpoint, good = block(), None, 0
    for i, command in enumerate(commands):
        argv, edits = prepared(command, checkpoint or Path("<default run>/checkpoint.pt"))
        expected = 2 if "hydra/launcher=slurm" in command and not shutil.which("srun") else 0
        if args.dry_run:
            print(" ".join(argv[1:]) if argv[0] == sys.executable else " ".join(argv), edits)
            continue
        if argv[0] == sys.executable and argv[1] == "train.py" and "-m" not in argv:
            argv.insert(2, f"hydra.run.dir={work / f'run{i}'}")
        start = time.time()
        code, tail = run(argv, ROOT, env)
        written = work / f"run{i}" / "checkpoint.pt"
        if checkpoint is None and resumable(command) and written.is_file():
            checkpoint = written
        ok = code == expected
        good += ok
        print(f"{'ok ' if ok else 'BAD'} exit {code} ({time.time() - start:.0f} s) {command}"
              + (f"  [{'; '.join(edits)}]" if edits else ""), flush=True)
        if not ok:
            print("    " + tail.replace("\n", "\n    "), flush=True)
    if not args.dry_run:
        print(f"using_it: {good} of {len(commands)} as expected")


if __name__ == "__main__":
    main()
