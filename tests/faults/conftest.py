"""Fixtures of the fault suite: the world of valid inputs (built once) and a fresh copy of it per case."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fault_world import write_world


@pytest.fixture(scope="session")
def world(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fault_world")
    write_world(root)
    return root


@pytest.fixture
def work(world, tmp_path) -> Path:
    """A fresh copy of the world for one case."""
    dest = tmp_path / "w"
    shutil.copytree(world, dest, symlinks=True)
    return dest


