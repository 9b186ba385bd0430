"""Layering (docs/architecture.md#layers): every package of ``torch_ctrl`` imports only from the
layers below its own, and no folder imports, through others, a folder that imports it. Checked
on the import statements of each module (a lazy import inside a function, or one under
``TYPE_CHECKING``, counts too)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "torch_ctrl"
# bottom to top: a package may import the packages of the layers below its own, none of its own
# layer or above (docs/architecture.md#layers says what each layer is)
LAYERS = (
    ("errors",),
    ("config", "io", "logging", "interrupt"),
    ("systems",),
    ("approximators",),
    ("som",),
    ("ct", "tabular", "classic", "fuzzy"),
    ("viz",),
    ("trainers",),
    ("experiments",),
    ("envs", "export"),
)
LAYER = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def packages() -> list[str]:
    """The subpackages and top-level modules of ``torch_ctrl``."""
    return sorted(p.name if p.is_dir() else p.stem for p in PACKAGE.iterdir()
                  if (p.is_dir() and (p / "__init__.py").exists())
                  or (p.suffix == ".py" and p.name != "__init__.py"))


def modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def imports(path: Path) -> set[str]:
    """The ``torch_ctrl`` modules and packages a module imports (dotted names; relative imports
    resolved; ``from a import b`` names ``a.b`` where ``b`` is a module of ``a``)."""
    package = path.relative_to(ROOT).parent.parts
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package[:len(package) - node.level + 1]
                base = ".".join((*parent, *([base] if base else [])))
            for alias in node.names:
                name = f"{base}.{alias.name}"
                out.add(name if _exists(name) else base)
    return {name for name in out if name.split(".")[0] == "torch_ctrl"}


def _exists(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _top(name: str) -> str | None:
    """The package of ``torch_ctrl`` a dotted name is in (``None``: the root package)."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def folder(name: str) -> str:
    """The folder of a module, relative to ``torch_ctrl`` (a top-level module is its own
    folder: ``config``, ``errors`` ...)."""
    parts = name.split(".")[1:]
    if not parts:
        return "."
    path = PACKAGE.joinpath(*parts)
    if (path / "__init__.py").exists():
        return "/".join(parts)
    return "/".join(parts[:-1]) if len(parts) > 1 else parts[0]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_every_package_has_a_layer():
    assert sorted(LAYER) == packages()


@pytest.mark.parametrize("package", packages())
def test_package_imports_only_layers_below_it(package):
    bad = {}
    for path in modules():
        name = module_name(path)
        if _top(name) != package:
            continue
        wrong = sorted({_top(m) for m in imports(path)
                        if _top(m) not in (None, package) and LAYER[_top(m)] >= LAYER[package]})
        if wrong:
            bad[str(path.relative_to(PACKAGE))] = wrong
    assert bad == {}, f"{package} (layer {LAYER[package]}) imports from its layer or above"


def folder_graph() -> dict[str, dict[str, set[str]]]:
    """``{folder: {imported folder: the modules that import it}}``."""
    graph: dict[str, dict[str, set[str]]] = {}
    for path in modules():
        src = folder(module_name(path))
        for target in {folder(m) for m in imports(path)} - {src, "."}:
            graph.setdefault(src, {}).setdefault(target, set()).add(
                str(path.relative_to(PACKAGE)))
    return graph


def cycles(graph: dict[str, dict[str, set[str]]]) -> list[list[str]]:
    """The strongly connected components of more than one folder (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycles_are_found():
    graph = {"a": {"b": {"a/x.py"}}, "b": {"c": {"b/y.py"}}, "c": {"a": {"c/z.py"}},
             "d": {"a": {"d/w.py"}}}
    assert cycles(graph) == [["a", "b", "c"]]


def test_no_folder_level_import_cycle():
    graph = folder_graph()
    assert "systems/docking" in graph and "classic" in graph      # the graph sees subfolders
    found = {" <-> ".join(c): {f"{a} -> {b}": sorted(graph[a][b]) for a in c for b in c
                               if b in graph.get(a, {})} for c in cycles(graph)}
    assert found == {}


def test_the_architecture_sections_cited_exist():
    """Every ``docs/architecture.md#<section>`` cited in code, docs and config names a heading."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    anchors = {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
               for h in re.findall(r"^#+ (.+)$", text, flags=re.M)}
    files = [*PACKAGE.rglob("*.py"), *(ROOT / "tests").rglob("*.py"), *(ROOT / "docs").glob("*.md"),
             *(ROOT / "conf").rglob("*.yaml"), ROOT / "README.md", ROOT / "train.py"]
    cited = {(str(f.relative_to(ROOT)), a) for f in files
             for a in re.findall(r"architecture\.md#([\w-]+)", f.read_text())}
    assert cited, "nothing cites docs/architecture.md"
    assert sorted((f, a) for f, a in cited if a not in anchors) == []
