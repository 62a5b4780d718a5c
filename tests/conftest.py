"""Shared fixtures."""

from __future__ import annotations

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
