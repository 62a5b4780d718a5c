"""The page's HTTP server: token on every request, no path escapes, size-limited and validated bodies; a refused
request writes nothing."""

from __future__ import annotations

import http.client
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from fake_pose import Fixed

from base.errors import InputError
from base.joints import LIMB_JOINTS
from match.annotations import load_annotations
from match.config import MatchConfig
from mitori.web.app import WebApp, load_library
from mitori.web.frames import open_clip
from mitori.web.proposals import Proposer
from mitori.web.server import MAX_BODY_BYTES, start
from mitori.web.store import AnnotationStore

#: Noise-free clicks of a teaching frame select that frame exactly without smoothing; the default 3-tap mean
#: moves frame 88 to 87 (the mean of a frame's neighbours is lowest one frame early where the swing accelerates).
EXACT = MatchConfig(smoothing="none")


@pytest.fixture(scope="module")
def opened(scene):
    """The scene's clip and teaching library, opened once for the module (both are read-only to the app)."""
    return open_clip(scene[0] / "frames"), load_library(scene[2])


@pytest.fixture
def served(scene, opened, tmp_path):
    """A running annotate app on the scene's frames, writing ``tmp_path/notes.json``; yields (server, path)."""
    clip, library = opened
    out = tmp_path / "notes.json"
    store = AnnotationStore(out, clip.size_wh, clip.frame_count, 60.0, clip.image_path)
    server = start(WebApp("annotate", clip=clip, store=store, teaching=scene[2], library=library,
                          match_config=EXACT))
    yield server, out
    server.shutdown()
    server.server_close()


def request(server, method, path, body=None, token=True, headers=None):
    """``(status, parsed JSON or bytes)`` of one request; ``token`` adds the right header."""
    conn = http.client.HTTPConnection(*server.server_address[:2], timeout=10)
    hdrs = dict(headers or {})
    if token:
        hdrs["X-Mitori-Token"] = server.app.token
    if body is not None and not isinstance(body, bytes):
        body = json.dumps(body).encode()
        hdrs.setdefault("Content-Type", "application/json")
    conn.request(method, path, body=body, headers=hdrs)
    reply = conn.getresponse()
    data = reply.read()
    conn.close()
    is_json = reply.getheader("Content-Type", "").startswith("application/json")
    return reply.status, json.loads(data) if is_json else data


def announce(server, length):
    """Status of a PUT that announces a body of ``length`` bytes (None: no Content-Length) and sends none."""
    conn = http.client.HTTPConnection(*server.server_address[:2], timeout=10)
    conn.putrequest("PUT", "/api/annotations")
    conn.putheader("X-Mitori-Token", server.app.token)
    conn.putheader("Content-Type", "application/json")
    if length is not None:
        conn.putheader("Content-Length", str(length))
    conn.endheaders()
    status = conn.getresponse().status
    conn.close()
    return status


def document(clip, frames=((0, "a"),)):
    """A valid annotation document: all 12 true joints of the given (image index, clip id) frames."""
    return {"image_size": [1920, 1080], "fps": 60.0, "frames": [
        {"frame": k, "clip": c, "points": {j: clip.pixel(k, j).tolist() for j in LIMB_JOINTS}} for k, c in frames]}


@pytest.mark.parametrize("method,path", [("GET", "/"), ("GET", "/api/state"), ("GET", "/static/app.js"),
                                         ("GET", "/api/frame/0.jpg"), ("PUT", "/api/annotations"),
                                         ("POST", "/api/match")])
@pytest.mark.parametrize("token", ["none", "wrong", "query-wrong"])
def test_every_route_needs_the_token(served, scene, method, path, token):
    server, out = served
    headers = {"X-Mitori-Token": "not-it"} if token == "wrong" else {}
    path = path + "?token=not-it" if token == "query-wrong" else path
    body = document(scene[1]) if method != "GET" else None
    status, reply = request(server, method, path, body, token=False, headers=headers)
    assert status == 403 and "token" in reply["error"]
    assert not out.exists()


def test_the_token_in_the_url_opens_the_page(served):
    server, _ = served
    status, page = request(server, "GET", "/?" + server.url.split("?")[1], token=False)
    assert status == 200 and server.app.token.encode() in page and b"/static/app.js" in page


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/..%2fserver.py", "/static/%2e%2e/server.py",
                                  "/api/frame/../../etc/passwd", "//etc/passwd", "/static/", "/../mitori/cli.py",
                                  "/api/frame/-1.jpg", "/api/frame/0.jpg/../../x", "/static/__init__.py",
                                  "/api/frame/00000000000001.jpg"])
def test_no_path_reaches_the_file_system(served, path):
    status, reply = request(served[0], "GET", path)
    assert status == 404 and reply["error"]


def test_frames_are_served_as_cached_jpegs_of_the_original_size(served, scene):
    server, _ = served
    status, data = request(server, "GET", "/api/frame/1.jpg")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert status == 200 and image.shape == (1080, 1920, 3)
    # JPEG at quality 90 of a noisy field: mean absolute error 1.5 grey levels measured; bound 4
    assert np.abs(image.astype(float) - scene[1].images[1]).mean() < 4
    assert server.app.clip.jpeg(1) is server.app.clip.jpeg(1)          # encoded once
    assert request(server, "GET", "/api/frame/3.jpg")[0] == 404          # 3 frames: 0..2


def test_a_valid_document_is_written_atomically_and_reads_back(served, scene):
    server, out = served
    doc = document(scene[1], ((0, "a"), (2, "a")))
    status, reply = request(server, "PUT", "/api/annotations", doc)
    assert status == 200 and reply["saved"] and reply["frames"] == 2
    notes = load_annotations(out)
    assert [f.clicks.frame for f in notes.frames] == [0, 2] and notes.fps == 60.0
    np.testing.assert_array_equal(notes.frames[1].clicks.xy,
                                  [scene[1].pixel(2, j) for j in notes.frames[1].clicks.joint_names])
    assert (out.parent / notes.frames[0].image).resolve() == (scene[0] / "frames" / "frame_000.png").resolve()
    assert [p.name for p in out.parent.iterdir()] == ["notes.json"]      # no temporary file left behind


def _bad_documents(clip):
    good = document(clip)
    point = lambda v: {**good, "frames": [{**good["frames"][0], "points": {"left_knee": v}}]}  # noqa: E731
    return {
        "unknown joint": {**good, "frames": [{"frame": 0, "points": {"left_knee_cap": [1, 2]}}]},
        "outside the image": point([1920.0, 10.0]),
        "NaN": point([math.nan, 10.0]),
        "wrong shape": point([1.0, 2.0, 3.0, 4.0]),
        "string": point(["1", 2]),
        "no points": {**good, "frames": [{"frame": 0, "points": {}}]},
        "frame past the clip": {**good, "frames": [{**good["frames"][0], "frame": 3}]},
        "negative frame": {**good, "frames": [{**good["frames"][0], "frame": -1}]},
        "annotated twice": {**good, "frames": good["frames"] * 2},
        "other image size": {**good, "image_size": [1280, 720]},
        "fps zero": {**good, "fps": 0},
        "unknown key": {**good, "extra": 1},
        "not an object": [good],
    }


BAD_CASES = ("unknown joint", "outside the image", "NaN", "wrong shape", "string", "no points",
             "frame past the clip", "negative frame", "annotated twice", "other image size", "fps zero",
             "unknown key", "not an object")


@pytest.mark.parametrize("case", BAD_CASES)
def test_malformed_annotations_are_refused_and_nothing_is_written(served, scene, case):
    server, out = served
    body = json.dumps(_bad_documents(scene[1])[case], allow_nan=True).encode()
    status, reply = request(server, "PUT", "/api/annotations", body, headers={"Content-Type": "application/json"})
    assert status == 422, reply
    assert reply["error"] and not out.exists()


def test_bodies_are_size_limited_typed_and_parsed(served, scene):
    server, out = served
    assert announce(server, MAX_BODY_BYTES + 1) == 413           # refused on its Content-Length, before reading
    assert announce(server, None) == 411
    truncated = json.dumps(document(scene[1])).encode()[:-7]
    assert request(server, "PUT", "/api/annotations", truncated, headers={"Content-Type": "application/json"})[0] == 400
    assert request(server, "PUT", "/api/annotations", json.dumps(document(scene[1])).encode(),
                   headers={"Content-Type": "text/plain"})[0] == 415
    json_type = {"Content-Type": "application/json"}
    assert request(server, "PUT", "/api/annotations", b"\xff\xfe", headers=json_type)[0] == 400
    assert request(server, "DELETE", "/api/annotations")[0] == 501       # only GET, PUT and POST exist
    assert request(server, "GET", "/api/annotations")[0] == 405
    assert not out.exists()


def test_an_empty_document_keeps_the_last_saved_state(served, scene):
    server, out = served
    assert request(server, "PUT", "/api/annotations", document(scene[1]))[0] == 200
    before = out.read_bytes()
    status, reply = request(server, "PUT", "/api/annotations", {**document(scene[1]), "frames": []})
    assert status == 200 and not reply["saved"] and out.read_bytes() == before


def test_a_file_changed_by_someone_else_is_not_written_over(served, scene):
    server, out = served
    assert request(server, "PUT", "/api/annotations", document(scene[1]))[0] == 200
    out.write_text(out.read_text().replace('"fps": 60.0', '"fps": 59.94'))    # another program edits it
    edited = out.read_bytes()
    status, reply = request(server, "PUT", "/api/annotations", document(scene[1], ((1, "a"),)))
    assert status == 409 and "changed on disk" in reply["error"] and out.read_bytes() == edited


def test_a_file_created_by_someone_else_after_launch_is_not_written_over(served, scene):
    server, out = served
    out.write_text("{}")
    assert request(server, "PUT", "/api/annotations", document(scene[1]))[0] == 409
    assert out.read_text() == "{}"


def test_resume_loads_an_existing_file_and_refuses_an_invalid_one(scene, tmp_path):
    root, clip, _ = scene
    frames = open_clip(root / "frames")
    out = tmp_path / "notes.json"
    out.write_text(json.dumps(document(clip, ((1, "c"),))))
    store = AnnotationStore(out, frames.size_wh, frames.frame_count, 30.0)
    past_end = document(clip)
    past_end["frames"][0]["frame"] = 5
    assert store.resumed and store.document()["frames"][0]["frame"] == 1 and store.fps == 60.0
    for text, message in (("{", "not a valid JSON"), (json.dumps(past_end), "outside the clip"),
                          (json.dumps({**document(clip), "image_size": [640, 480]}), "640x480")):
        out.write_text(text)
        with pytest.raises(InputError, match=message):
            AnnotationStore(out, frames.size_wh, frames.frame_count, 30.0)
        assert out.read_text() == text


def test_match_returns_the_frame_each_image_shows(served, scene):
    server, _ = served
    assert request(server, "PUT", "/api/annotations", document(scene[1], ((0, "a"), (1, "a"), (2, "a"))))[0] == 200
    status, reply = request(server, "POST", "/api/match")
    assert status == 200
    assert [(f["motion"], f["teaching_frame"]) for f in reply["frames"]] == [("swing", 80), ("swing", 84),
                                                                              ("swing", 88)]
    assert reply["rows"]["motions"] == ["swing", "squat"] and len(reply["rows"]["frame_index"]) == len(
        reply["frames"][0]["scores"])


def test_match_without_clicks_or_teaching_is_refused(served, scene, tmp_path):
    server, _ = served
    status, reply = request(server, "POST", "/api/match")
    assert status == 422 and "no frame has clicked joints" in reply["error"]
    frames = open_clip(scene[0] / "frames")
    store = AnnotationStore(tmp_path / "x.json", frames.size_wh, frames.frame_count, 30.0)
    plain = start(WebApp("annotate", clip=frames, store=store))
    try:
        assert request(plain, "POST", "/api/match")[0] == 403
        assert request(plain, "POST", "/api/detect/0")[0] == 403
    finally:
        plain.shutdown()
        plain.server_close()


def test_view_mode_is_read_only(scene, tmp_path):
    view = start(WebApp("view", clip=open_clip(scene[0] / "frames"), result={"frames": []}))
    try:
        status, reply = request(view, "PUT", "/api/annotations", document(scene[1]))
        assert status == 403 and "read-only" in reply["error"]
        assert request(view, "GET", "/api/state")[1]["mode"] == "view"
    finally:
        view.shutdown()
        view.server_close()
    assert not list(Path(tmp_path).iterdir())


def test_detect_route_looks_where_the_page_says(scene, opened, tmp_path):
    """The detector (a fixed backend here; test_web_proposals.py runs BlazePose) is asked about the whole frame, or
    the region the page shows; its pixels come back in the frame's pixels; bad requests are refused."""
    clip = opened[0]
    backend = Fixed(LIMB_JOINTS, [[10.0 + k, 20.0] for k in range(12)])
    server = start(WebApp("annotate", clip=clip, proposer=Proposer(backend=backend),
                          store=AnnotationStore(tmp_path / "n.json", clip.size_wh, clip.frame_count, 60.0)))
    try:
        status, reply = request(server, "POST", "/api/detect/0")
        assert status == 200 and reply["joints"]["left_shoulder"] == [10.0, 20.0, 0.9]
        assert backend.shapes == [(1080, 1920)] and reply["region"] == [0, 0, 1920, 1080]
        status, reply = request(server, "POST", "/api/detect/1", {"view": [500.2, 300, 900, 600.5], "near": {}})
        assert backend.shapes[-1] == (301, 400) and reply["region"] == [500.2, 300, 900, 600.5]
        assert reply["joints"]["left_shoulder"] == [510.0, 320.0, 0.9]         # + the region's corner (500, 300)
        assert request(server, "POST", "/api/detect/3")[0] == 404                # outside the clip
        assert request(server, "GET", "/api/detect/0")[0] == 405
        calls = len(backend.shapes)
        for bad in ({"near": {"nose": [1, 2]}}, {"near": {"left_knee": [1, math.nan]}}, {"view": [5, 5, 1, 9]},
                    {"view": [0, 0, 10]}, {"look": "here"}, ["near"], {"near": {"left_knee": [True, 2]}}):
            status, reply = request(server, "POST", "/api/detect/0", bad)
            assert status == 422 and "detect request" in reply["error"], bad
        assert len(backend.shapes) == calls                                    # refused before detecting
    finally:
        server.shutdown()
        server.server_close()


def test_a_browser_that_drops_a_request_is_not_an_error(served, caplog):
    """Stepping quickly past frames, the browser resets connections it no longer wants: the server logs no error
    (it printed a traceback per dropped request) and keeps serving."""
    server, _ = served
    for exc in (BrokenPipeError(32, "Broken pipe"), ConnectionResetError(104, "Connection reset by peer")):
        try:
            raise exc
        except OSError:
            server.handle_error(None, ("127.0.0.1", 1))
    assert not [r for r in caplog.records if r.levelname == "ERROR"]
    try:
        raise ValueError("a real failure")
    except ValueError:
        server.handle_error(None, ("127.0.0.1", 1))
    assert [r.levelname for r in caplog.records] == ["ERROR"]
    assert request(server, "GET", "/api/frame/0.jpg")[0] == 200
