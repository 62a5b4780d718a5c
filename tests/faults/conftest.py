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
    """A fresh copy of the world for one case (without the per-camera keypoint files: fewer files to copy and
    compare)."""
    dest = tmp_path / "w"
    shutil.copytree(world, dest, symlinks=True, ignore=lambda d, names: ["keypoints"] if Path(d) == world else [])
    return dest


@pytest.fixture
def work_keypoints(work, world) -> Path:
    """:func:`work` with the per-camera plain CSVs, DeepLabCut CSVs and OpenPose folders beside the rest."""
    for item in (world / "keypoints").iterdir():
        (shutil.copytree if item.is_dir() else shutil.copy)(item, work / item.name)
    return work


