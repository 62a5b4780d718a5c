"""Which modules a command loads: a deterministic check that the CLI starts at once (timings are in
``benchmarks/startup.py``). Each case runs in a fresh interpreter, since this test process has imported much more."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from base.joints import COCO17

PROJECT = ("base", "capture", "triangulate", "teaching", "match", "mitori")
#: Libraries a start-up must not pay for unless its command needs them.
HEAVY = ("numpy", "scipy", "h5py", "cv2", "matplotlib", "pydantic", "tqdm", "ezc3d", "pycolmap", "distributed",
         "ai_edge_litert")

_PROBE = """
import json, sys
from mitori.cli import main
try:
    main({argv!r})
except SystemExit:
    pass
print("\\nMODULES " + json.dumps(sorted(sys.modules)))
"""


def _loaded(code: str) -> tuple[set[str], set[str]]:
    """(project modules, heavy top-level libraries) loaded by running ``code`` in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    modules = json.loads(out.rpartition("MODULES ")[2])
    return ({m for m in modules if m.split(".")[0] in PROJECT},
            {m.split(".")[0] for m in modules if m.split(".")[0] in HEAVY})


def _cli(*argv: str):
    return _loaded(_PROBE.format(argv=list(argv)))


def test_help_loads_only_the_cli():
    project, heavy = _cli("--help")
    assert heavy == set()
    assert project == {"base", "base.errors", "base.files", "base.interrupts", "mitori", "mitori.cli",
                       "mitori.commands",
                       *(f"mitori.commands.{c}" for c in ("annotate", "calibrate", "calibrate_subject", "camera_sync",
                                                          "common", "demo", "detect", "init", "match", "run", "teach",
                                                          "triangulate", "view"))}


@pytest.mark.parametrize("command", ["annotate", "view"])
def test_the_pages_help_loads_no_server_and_no_opencv(command):
    project, heavy = _cli(command, "--help")
    assert heavy == set()
    assert not {m for m in project if m.startswith("mitori.web")}


def test_detect_help_loads_neither_the_detector_nor_opencv():
    project, heavy = _cli("detect", "--help")
    assert heavy == set()
    assert not {m for m in project if m.split(".")[0] == "capture"}


def test_config_schema_loads_only_the_stages_config_modules():
    project, heavy = _loaded("import mitori.config\nimport json, sys\nprint('MODULES ' + "
                             "json.dumps(sorted(sys.modules)))")
    assert heavy <= {"numpy", "pydantic"}                      # numpy: base.losses (the loss names' module)
    stage_modules = {m for m in project if m.split(".")[0] in ("capture", "triangulate", "teaching", "match")}
    assert stage_modules == {"capture", "capture.calibration", "capture.calibration.config", "capture.detect",
                             "capture.detect.config", "triangulate",
                             "triangulate.config", "teaching", "teaching.config", "match", "match.config"}
    assert {m for m in project if m.startswith("base.")} <= {"base.config", "base.errors", "base.files",
                                                             "base.lazy", "base.losses"}


@pytest.fixture(scope="module")
def teaching_set(tmp_path_factory):
    from teaching import ops
    from triangulate.motion import Motion3D

    path = tmp_path_factory.mktemp("startup") / "set.h5"
    ops.add(path, Motion3D(np.random.default_rng(0).normal(size=(20, 17, 3)), COCO17, 60.0, "a"))
    return path


def test_teach_info_loads_h5py_but_no_numerics_or_pictures(teaching_set):
    project, heavy = _cli("teach", "info", str(teaching_set))
    assert heavy == {"numpy", "h5py", "pydantic"}
    assert not {m for m in project if m.split(".")[0] in ("capture", "match")}
    assert not {"triangulate.dlt", "triangulate.refine", "triangulate.filters"} & project
