"""The HTTP side of the page: the standard library's ``ThreadingHTTPServer`` with a small fixed route table.

Every request must carry the launch's token (``?token=`` or the ``X-Mitori-Token`` header), compared in constant
time; without it the answer is 403 and nothing else happens. No part of a request path reaches the file system:
static files are read from the package once at start into a table keyed by URL, and frames are addressed by
number only. Request bodies must be JSON with a ``Content-Length`` of at most :data:`MAX_BODY_BYTES`.

Routes::

    GET  /                      the page (index.html)
    GET  /static/<name>         the page's own files (from the table)
    GET  /api/state             clip, annotation document, joints, mode, results (view mode)
    GET  /api/frame/<n>.jpg     frame n as JPEG (cached)
    POST /api/detect/<n>        the detector's proposals for frame n (--detect); body: where to look (optional)
    PUT  /api/annotations       the whole annotation document; validated, then written atomically
    POST /api/match             match the saved annotations against the teaching set (--teaching)
"""

from __future__ import annotations

import hmac
import json
import logging
import re
import socket
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from base.errors import InputError
from mitori.web.app import WebApp
from mitori.web.store import ConflictError

log = logging.getLogger(__name__)

#: Largest request body accepted: an annotation document of thousands of frames is well under 1 MiB.
MAX_BODY_BYTES = 2 << 20
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".png": "image/png", ".svg": "image/svg+xml"}
_FRAME = re.compile(r"/api/frame/(\d{1,9})\.jpg")
_DETECT = re.compile(r"/api/detect/(\d{1,9})")


def static_table() -> dict[str, tuple[bytes, str]]:
    """``URL path -> (bytes, content type)`` of every file in ``mitori/web/static`` (read once)."""
    table = {}
    for item in resources.files("mitori.web").joinpath("static").iterdir():
        suffix = "." + item.name.rsplit(".", 1)[-1]
        if item.is_file() and suffix in _TYPES:
            table[f"/static/{item.name}"] = (item.read_bytes(), _TYPES[suffix])
    return table


class _Reply(Exception):
    """An HTTP error answer: status and a one-line message for the page."""

    def __init__(self, status: HTTPStatus, message: str):
        super().__init__(message)
        self.status = status


class Handler(BaseHTTPRequestHandler):
    """One request; ``self.server`` is an :class:`AppServer`."""

    server_version = "mitori"
    protocol_version = "HTTP/1.1"     # keep-alive: frames and API calls reuse one connection

    def do_GET(self):
        self._dispatch("GET")

    def do_PUT(self):
        self._dispatch("PUT")

    def do_POST(self):
        self._dispatch("POST")

    def log_message(self, format, *args):  # noqa: A002 - BaseHTTPRequestHandler's signature
        log.debug("%s %s", self.address_string(), format % args)

    def _dispatch(self, method: str) -> None:
        url = urlsplit(self.path)
        try:
            self._check_token(url.query)
            status, body, ctype = self._route(method, url.path)
        except _Reply as reply:
            status, ctype = reply.status, "application/json"
            body = json.dumps({"error": str(reply)}).encode()
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "private, max-age=3600" if ctype == "image/jpeg" else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _check_token(self, query: str) -> None:
        given = self.headers.get("X-Mitori-Token") or (parse_qs(query).get("token") or [""])[0]
        if not hmac.compare_digest(given.encode(), self.server.app.token.encode()):
            self.close_connection = True
            raise _Reply(HTTPStatus.FORBIDDEN, "missing or wrong token: open the URL mitori printed")

    def _route(self, method: str, path: str):
        app, static = self.server.app, self.server.static
        if method == "GET" and path in ("/", "/index.html"):
            page = static["/static/index.html"][0].replace(b"__TOKEN__", app.token.encode())
            return HTTPStatus.OK, page, _TYPES[".html"]
        if method == "GET" and path in static:
            body, ctype = static[path]
            return HTTPStatus.OK, body, ctype
        if method == "GET" and path == "/api/state":
            return _json(app.state())
        if method == "GET" and (m := _FRAME.fullmatch(path)):
            return HTTPStatus.OK, _call(app.frame_jpeg, int(m.group(1)), missing=HTTPStatus.NOT_FOUND), "image/jpeg"
        if method == "POST" and (m := _DETECT.fullmatch(path)):
            body = self._json_body(allow_empty=True)     # read first: the connection is reused
            return _json(_call(app.proposals, _call(app.check_frame, int(m.group(1)), missing=HTTPStatus.NOT_FOUND),
                               body))
        if method == "PUT" and path == "/api/annotations":
            return _json(_call(app.save, self._json_body()))
        if method == "POST" and path == "/api/match":
            self._json_body(allow_empty=True)
            return _json(_call(app.match))
        if path in static or path in ("/", "/api/state", "/api/annotations", "/api/match") or _FRAME.fullmatch(path) \
                or _DETECT.fullmatch(path):
            raise _Reply(HTTPStatus.METHOD_NOT_ALLOWED, f"{method} is not allowed on {path}")
        raise _Reply(HTTPStatus.NOT_FOUND, "no such page or file")

    def _json_body(self, allow_empty: bool = False):
        """The request's JSON body, size-limited; None when empty and ``allow_empty``."""
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            self.close_connection = True
            raise _Reply(HTTPStatus.LENGTH_REQUIRED, "a request body needs a Content-Length")
        if int(length) > MAX_BODY_BYTES:
            self.close_connection = True   # the body is not read: the connection cannot be reused
            raise _Reply(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                         f"request body of {int(length)} bytes is over the {MAX_BODY_BYTES} byte limit")
        data = self.rfile.read(int(length))
        if not data and allow_empty:
            return None
        if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
            raise _Reply(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "request body must be application/json")
        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise _Reply(HTTPStatus.BAD_REQUEST, f"request body is not valid JSON ({exc})") from None


def _json(value):
    return HTTPStatus.OK, json.dumps(value, allow_nan=False).encode(), "application/json"


def _call(fn, *args, missing: HTTPStatus = HTTPStatus.UNPROCESSABLE_ENTITY):
    """``fn(*args)`` with the app's refusals turned into answers: conflict 409, bad input ``missing`` or 422,
    not allowed in this mode 403."""
    try:
        return fn(*args)
    except ConflictError as exc:
        raise _Reply(HTTPStatus.CONFLICT, str(exc)) from None
    except InputError as exc:
        raise _Reply(missing, str(exc)) from None
    except PermissionError as exc:
        raise _Reply(HTTPStatus.FORBIDDEN, str(exc)) from None


class AppServer(ThreadingHTTPServer):
    """A threaded HTTP server for one :class:`WebApp`."""

    daemon_threads = True

    def __init__(self, app: WebApp, host: str = "127.0.0.1", port: int = 0):
        self.app, self.static = app, static_table()
        self.address_family = socket.AF_INET6 if ":" in host else socket.AF_INET
        super().__init__((host, port), Handler)

    @property
    def url(self) -> str:
        """The page's address with the token, e.g. ``http://127.0.0.1:8765/?token=...``."""
        host, port = self.server_address[:2]
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{port}/?token={self.app.token}"

    def handle_error(self, request, client_address):
        exc = sys.exc_info()[1]
        if isinstance(exc, (BrokenPipeError, ConnectionResetError)):
            # the browser dropped a request it no longer wants (a frame stepped past): nothing failed here
            log.debug("request from %s: the browser closed the connection (%s)", client_address, exc)
            return
        log.error("request from %s failed", client_address, exc_info=True)


def start(app: WebApp, host: str = "127.0.0.1", port: int = 0) -> AppServer:
    """Serve ``app`` on a background thread; ``server.url`` is the page, ``server.shutdown()`` stops it (within
    0.02 s: the loop's poll interval, 0.5 s by default, is what a shutdown waits for)."""
    server = AppServer(app, host, port)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02}, name="mitori-web",
                     daemon=True).start()
    return server
