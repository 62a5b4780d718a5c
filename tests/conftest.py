"""Shared fixtures."""

from __future__ import annotations

import json
import zlib

import numpy as np
import pytest
from rigs import make_rig

from capture.cameras.group import CameraGroup


@pytest.fixture
def rig4() -> CameraGroup:
    return make_rig(4)


@pytest.fixture
def rng(request) -> np.random.Generator:
    """A generator seeded from the test id, so a failure reproduces on its own."""
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """One ``mitori demo`` for the whole test session: ``(out folder, summary)``. Tests that rerun steps in it
    must leave its outputs as they found them (a rerun with the same config writes the same bytes)."""
    from mitori.cli import main

    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


#: The longest files, run first: on two workers (``-n auto --dist loadfile``) each starts at once beside the rest
#: instead of starting last and running alone (the session's demo alone is ~40 s).
LONGEST_FIRST = ("tests/mitori/test_demo.py", "tests/triangulate/test_sync.py")


def pytest_collection_modifyitems(items):
    first = {name: rank for rank, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: first.get(item.nodeid.split("::")[0], len(first)))
