"""Layering (DESIGN 1, issue 10): data flows one way; builders live in experiments/. Checked on
the import statements of each package's modules (a lazy import inside a function counts too)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "torch_ctrl"
# package -> the torch_ctrl packages it must never import
FORBIDDEN = {
    "som": ("viz", "experiments", "trainers"),
    "systems": ("experiments", "trainers", "viz", "ct", "som"),
    "ct": ("experiments", "trainers", "viz", "som"),
    "approximators": ("experiments", "trainers", "viz", "som", "ct"),
    "tabular": ("experiments", "trainers", "viz"),
    "viz": ("experiments", "trainers"),
    "trainers": ("experiments",),
}


def imported(path: Path) -> set[str]:
    """The ``torch_ctrl`` subpackages a module imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        for name in names:
            parts = name.split(".")
            if parts[0] == "torch_ctrl" and len(parts) > 1:
                out.add(parts[1])
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_layers_below_it(package):
    bad = {str(p.relative_to(PACKAGE)): sorted(imported(p) & set(FORBIDDEN[package]))
           for p in (PACKAGE / package).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}
