"""Every script in benchmarks/ imports (its imports of the library are the ones that break when a
function moves: benchmarks/lqg_lateral.py did, unnoticed), and runs nothing at import."""

from __future__ import annotations

import importlib.util
import re
import sys
import tomllib
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))
EXTRAS = tomllib.loads((BENCHMARKS.parent / "pyproject.toml").read_text())["project"][
    "optional-dependencies"]


def canonical(name: str) -> str:
    """A distribution's or import's name, compared the way pip does (``-``, ``_``, ``.`` alike)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def extra_of(module: str | None) -> str | None:
    """The extra of pyproject.toml outside ``dev`` that installs the top-level ``module`` (by its
    import name: ``stable_baselines3`` is ``stable-baselines3``), if any."""
    if module is None:
        return None
    top = canonical(module.split(".")[0])
    for extra, requirements in EXTRAS.items():
        names = {canonical(re.split(r"[<>=\[;! ]", r, maxsplit=1)[0]) for r in requirements}
        if extra != "dev" and top in names:
            return extra
    return None


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_every_benchmark_imports_and_has_a_main(script, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))   # (a script's own sys.path edits persist)
    spec = importlib.util.spec_from_file_location(f"benchmark_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    try:
        spec.loader.exec_module(module)
    except ModuleNotFoundError as exc:   # a third-party package of an extra the tests lack
        if extra_of(exc.name) is None:
            raise
        pytest.skip(f"{script.name} needs {exc.name}: pip install -e '.[{extra_of(exc.name)}]'")
    assert callable(getattr(module, "main", None)), f"{script.name} has no main()"
    assert 'if __name__ == "__main__":' in script.read_text()
