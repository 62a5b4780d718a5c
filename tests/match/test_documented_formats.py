"""The formats' documents run: every ``python`` block of docs/annotations.md and docs/match_results.md is executed
(``entry``: the first frame of the results document's JSON example), and the examples are what the code writes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"


def blocks(name: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", (DOCS / name).read_text(), flags=re.S)


def results_example() -> dict:
    return json.loads(blocks("match_results.md", "json")[0])


@pytest.mark.parametrize("name", ["annotations.md", "match_results.md"])
def test_every_python_block_runs(name):
    code = blocks(name, "python")
    assert code, f"{name} has no worked example"
    for block in code:
        exec(compile(block, f"docs/{name}", "exec"), {"entry": results_example()["frames"][0]})


def test_the_annotation_example_is_a_valid_file(tmp_path):
    from match.annotations import load_annotations

    path = tmp_path / "clicks.json"
    path.write_text(blocks("annotations.md", "json")[0])
    notes = load_annotations(path)
    assert (notes.fps, notes.focal_px, notes.frames[0].clip, notes.frames[0].clicks.focal_px) == (
        59.94, 3000.0, "pitch3", 3000.0)
    assert notes.frames[0].clicks.confidence.tolist() == [1.0, 1.0, 0.5, 1.0]


def test_the_results_example_names_every_key_the_code_writes():
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_matcher import broadcast_view, make_library, synthetic_motion

    from match.config import DEFAULT
    from match.matcher import match_clicks
    from match.run import results_document

    motion = synthetic_motion()
    library = make_library(motion)
    _, clicks = broadcast_view(motion[30], seed=2)
    result = match_clicks(library, clicks, DEFAULT)
    doc = results_document(DEFAULT, [result], Path("set.h5"), Path("clicks.json"), library)
    example = results_example()
    assert set(doc) == set(example) and set(doc["frames"][0]) == set(example["frames"][0])
    written, shown = doc["frames"][0], example["frames"][0]
    # the documented numbers are this match's, rounded to 6 digits
    assert sum(written["camera"]["R"], []) == pytest.approx(sum(shown["camera"]["R"], []), abs=1e-6)
    assert written["joints2d"]["left_knee"] == pytest.approx(shown["joints2d"]["left_knee"], abs=1e-5)
    assert written["ambiguity"] == pytest.approx(shown["ambiguity"], abs=1e-5)
    assert set(doc["rows"]) == set(example["rows"]) and len(doc["rows"]["frame_index"]) == len(library)
    documented = set(re.findall(r"^\| `([a-z_0-9]+)`", (DOCS / "match_results.md").read_text(), flags=re.M))
    documented |= {k for line in re.findall(r"^\| (`.*?`(?:, `.*?`)*) \|", (DOCS / "match_results.md").read_text(),
                                            flags=re.M) for k in re.findall(r"`([a-z_0-9]+)`", line)}
    assert set(written) <= documented, sorted(set(written) - documented)


def test_match_help_links_the_documents(capsys):
    from mitori.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["match", "--help"])
    assert stop.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "docs/annotations.md" in text and "docs/match_results.md" in text
    assert all((DOCS / n).is_file() for n in ("annotations.md", "match_results.md"))
