"""One home per default: a setting's default lives in its stage's schema, never again in a function signature; and
every way of overriding a setting validates."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from pathlib import Path

import pytest

from base.errors import ConfigError
from capture.calibration.config import CalibrateConfig
from capture.detect.config import DetectConfig
from match.config import DEFAULT, FitConfig, IndexConfig, MatchConfig, ViterbiConfig
from teaching.config import TeachConfig, ValidateConfig
from triangulate.config import RefineConfig, SyncConfig, TriangulateConfig

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = {"capture": (CalibrateConfig, DetectConfig), "triangulate": (TriangulateConfig, SyncConfig, RefineConfig),
           "teaching": (TeachConfig, ValidateConfig), "match": (MatchConfig, FitConfig, IndexConfig, ViterbiConfig)}
#: Parameters that share a schema field's name on purpose, and why.
ALLOWED = {
    "capture.calibration.boards.CharucoBoard.dictionary": "a board's own attribute, like its size: the [calibrate] "
                                                          "table describes one such board",
    "capture.cameras.group.CameraGroup.fisheye": "a camera's own lens model (pinhole unless said); [calibrate] "
                                                 "fisheye says which model a calibration fits",
    "capture.footage.footage.open_footage.start": "a reader's frame range: the whole source unless told; detect "
                                                  "passes its start and step explicitly",
    "capture.footage.footage.open_footage.step": "a reader's stride: every frame unless told (as start)",
    "triangulate.holdout.plain_dlt.score_gate": "the leave-one-camera-out yardstick's own gate (score >= 0.3, as "
                                                "issue 13 defines it), not the refinement's [refine] score_gate",
    "triangulate.holdout.leave_one_camera_out.score_gate": "the yardstick's gate, as plain_dlt's",
    "capture.keypoints.readers.read_tracks.fps": "the rate assumed for keypoint files that record none; detect's "
                                                 "fps overrides a video's own rate, a different setting",
}


def _modules(package: str):
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] not in ("__init__", "config"):
            yield importlib.import_module(".".join(parts))


def _callables(module):
    """``(qualified name, callable)`` of every public function, class and method defined in ``module``."""
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield f"{module.__name__}.{name}", obj
        elif inspect.isclass(obj):
            yield f"{module.__name__}.{name}", obj
            for attr, member in vars(obj).items():
                func = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                if inspect.isfunction(func) and not attr.startswith("_"):
                    yield f"{module.__name__}.{name}.{attr}", func


def _second_defaults(package: str) -> list[str]:
    fields = {f for schema in SCHEMAS[package] for f in schema.model_fields}
    found = []
    for module in _modules(package):
        for qualname, obj in _callables(module):
            try:
                params = inspect.signature(obj).parameters.values()
            except (TypeError, ValueError):
                continue
            for p in params:
                where = f"{qualname}.{p.name}" if inspect.isclass(obj) else f"{qualname}({p.name})"
                if (p.name in fields and p.default is not inspect.Parameter.empty and p.default is not None
                        and f"{qualname}.{p.name}" not in ALLOWED):
                    found.append(f"{where} = {p.default!r}")
    return found


@pytest.mark.parametrize("package", sorted(SCHEMAS))
def test_no_function_repeats_a_schema_default(package):
    """A parameter named like a field of its stage's schema takes no default of its own: it is required, or None
    meaning "the schema's", or the function takes the config object."""
    assert not _second_defaults(package), "a second default:\n" + "\n".join(_second_defaults(package))


def test_the_checker_sees_a_second_default(monkeypatch):
    import triangulate.points

    def triangulate_again(cameras, xy, min_cameras=2):
        return cameras, xy, min_cameras

    triangulate_again.__module__ = "triangulate.points"
    monkeypatch.setattr(triangulate.points, "triangulate_again", triangulate_again, raising=False)
    assert "triangulate.points.triangulate_again(min_cameras) = 2" in _second_defaults("triangulate")


def test_no_options_dataclass_copies_a_schema():
    """The dataclasses that used to copy a schema by hand (FitOptions, MatchSettings, RefineOptions, ...) are gone:
    no stage dataclass has three or more fields with defaults named like its schema's."""
    for package, schemas in SCHEMAS.items():
        fields = {f for schema in schemas for f in schema.model_fields}
        for module in _modules(package):
            for name, obj in vars(module).items():
                if dataclasses.is_dataclass(obj) and getattr(obj, "__module__", None) == module.__name__:
                    shared = {f.name for f in dataclasses.fields(obj)
                              if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
                    shared &= fields
                    assert len(shared) < 3, f"{module.__name__}.{name} copies {sorted(shared)}"


@pytest.mark.parametrize("schema, update, message", [
    (TriangulateConfig, {"min_cameras": 0}, "min_cameras: Input should be greater than or equal to 2"),
    (TriangulateConfig, {"robust": "yes"}, "robust: Input should be a valid boolean"),
    (TriangulateConfig, {"bogus": 1}, "unknown key 'bogus'"),
    (MatchConfig, {"fit.loss": "none"}, "fit.loss: Input should be"),
    (MatchConfig, {"fit.sigma_img_px": -1.0}, "fit.sigma_img_px: Input should be greater than 0"),
    (MatchConfig, {"fit.bogus": 1}, "unknown key 'fit.bogus'"),
    (MatchConfig, {"index": {"candidates": 0}}, "index.candidates: Input should be greater than or equal to 1"),
    (TeachConfig, {"dedup_threshold_mm": -5.0}, "dedup_threshold_mm: Input should be greater than or equal to 0"),
    (CalibrateConfig, {"loss": "l2"}, "loss: Input should be"),
])
def test_programmatic_replacement_validates(schema, update, message):
    """``model_copy(update=...)`` is pydantic's unvalidated path; the schemas' own validates like a file."""
    with pytest.raises(ConfigError, match=message) as info:
        schema().model_copy(update=update)
    assert info.value.exit_code == 2


def test_all_invalid_at_once_names_the_first_and_counts_the_rest():
    with pytest.raises(ConfigError, match=r"unknown key 'bogus'.*\(and 2 more problems\)"):
        TriangulateConfig().model_copy(update={"min_cameras": 0, "robust": "yes", "bogus": 1})


def test_valid_replacement_keeps_the_other_values():
    conf = DEFAULT.model_copy(update={"fit.loss": "cauchy", "index": {"candidates": 8}})
    assert (conf.fit.loss, conf.fit.max_iter, conf.index.candidates, conf.index.mode) == ("cauchy", 15, 8, "auto")
    assert DEFAULT.fit.loss == "huber"                                    # the original is untouched


def test_replacing_a_dict_field_leaves_the_original_dict_alone():
    """A dict value merged into a dict field (a trial's cameras) used to be written into the original's dict."""
    from mitori.session_config import Trial

    trial = Trial(name="t", cameras={"cam01": "a.mp4"})
    copy = trial.model_copy(update={"cameras": {"cam01": {"path": "/abs/a.mp4"}}})
    assert copy.cameras["cam01"].path == "/abs/a.mp4"
    assert trial.cameras["cam01"].path == "a.mp4" and type(trial.cameras["cam01"]).__name__ == "CameraInput"


def test_cli_flags_validate(tmp_path, capsys):
    from mitori.cli import main

    assert main(["teach", "add", str(tmp_path / "t.h5"), str(tmp_path / "m.trc"), "--dedup-mm", "nan"]) == 2
    assert "--dedup-mm must be >= 0" in capsys.readouterr().err
    assert main(["match", str(tmp_path / "t.h5"), str(tmp_path / "a.json"), "-o", str(tmp_path / "r.json"),
                 "--set", "match.fit.loss=l2"]) == 2
    assert "match.fit.loss: Input should be" in capsys.readouterr().err
