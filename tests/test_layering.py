"""The layout's rules, checked on the source: layering (base <- capture <- triangulate <- teaching <- match <-
mitori), unique module names, no import cycles, and a base layer free of heavy libraries."""

from __future__ import annotations

import ast
import collections
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["base", "capture", "triangulate", "teaching", "match", "mitori"]
#: File names that every package may have once.
SHARED_NAMES = {"__init__.py", "config.py", "run.py"}
#: Libraries the base layer must not import (it is imported by everything, so it stays light and portable).
HEAVY = {"cv2", "h5py", "matplotlib", "pycolmap", "ezc3d", "tqdm", "distributed", "dask"}


@functools.cache
def _modules() -> dict[str, Path]:
    """``{dotted module name: path}`` of every module of the six packages (walked once per test process: the
    cycle check asks for it once per edge)."""
    out = {}
    for package in ORDER:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


@functools.cache
def _imports(path: Path) -> frozenset[str]:
    """Every absolute module an ``import`` or ``from ... import`` names, anywhere in the file (function-level too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return frozenset(found)


def _imported_packages(path: Path) -> set[str]:
    return {name.split(".")[0] for name in _imports(path)} & set(ORDER)


@pytest.mark.parametrize("package", ORDER)
def test_stage_imports_only_earlier_stages(package):
    allowed = set(ORDER[: ORDER.index(package) + 1])
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"package {package} has no modules"
    bad = {f"{p.relative_to(ROOT)} imports {sorted(_imported_packages(p) - allowed)}"
           for p in files if _imported_packages(p) - allowed}
    assert not bad, "layering violated:\n" + "\n".join(sorted(bad))


def test_the_checker_sees_a_violation(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("import numpy\nfrom match.matcher import x\ndef f():\n    import mitori.cli\n")
    assert _imported_packages(bad) == {"match", "mitori"}


def test_base_imports_no_heavy_library():
    bad = {f"{p.relative_to(ROOT)} imports {sorted(heavy)}" for p in (ROOT / "base").rglob("*.py")
           if (heavy := {n.split(".")[0] for n in _imports(p)} & HEAVY)}
    assert not bad, "\n".join(sorted(bad))


def test_no_two_modules_share_a_file_name():
    names = collections.defaultdict(list)
    for path in _modules().values():
        if path.name not in SHARED_NAMES:
            names[path.name].append(str(path.relative_to(ROOT)))
    twice = {name: paths for name, paths in names.items() if len(paths) > 1}
    assert not twice, f"module file names used twice: {twice}"


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = set()
        for imported in _imports(path):
            # "from pkg import sub" names a module when pkg.sub is one; otherwise the nearest enclosing module
            target = imported
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                deps.add(target)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a list of modules, first = last), or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                return stack[stack.index(dep):] + [dep]
            if dep not in state and (found := visit(dep)):
                return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycles():
    """Function-level imports count too: a cycle there is still two modules that need each other. A package's
    ``__init__`` is left out (its lazy re-exports are strings, and a submodule importing its own package's
    ``__init__`` is how Python imports packages)."""
    graph = {m: {d for d in deps if not _is_package(d)} for m, deps in _graph().items() if not _is_package(m)}
    assert _cycle(graph) is None, "import cycle: " + " -> ".join(_cycle(graph))


def _is_package(name: str) -> bool:
    return _modules()[name].name == "__init__.py"


def test_the_cycle_finder_sees_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
