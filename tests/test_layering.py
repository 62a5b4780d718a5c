"""A stage imports only earlier stages: capture <- triangulate <- teaching <- match <- mitori."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["capture", "triangulate", "teaching", "match", "mitori"]


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & set(ORDER)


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
