"""The studio's HTTP server: stdlib ``ThreadingHTTPServer``, the static page and a small JSON API.

Endpoints (JSON unless said otherwise; errors are ``{"error": message}`` with a 4xx status):

=======  ==================================  ====================================================
GET      /                                   the page (``static/index.html``)
GET      /static/<file>                      the page's JS and CSS
GET      /api/options                        robots (with reach and limits), costs, schemes, slider
POST     /api/solve                          ``{robot, step_length, cost, scheme[, torque_limit,
                                             friction, wait]}`` → 202 and the job (200 and the
                                             finished job with ``wait``: true or seconds)
GET      /api/jobs/<id>                      a job: state queued/running/done/error, gait_id
GET      /api/gaits/<id>                     a gait: summary, spec, metrics, trajectories
GET      /api/gaits/<id>/animation.html      its self-contained meshcat animation (HTML)
GET      /api/gaits/<id>/plots.png           its ``viz.result_plots`` figure (PNG)
POST     /api/library/open                   ``{path}`` → size and ranges of a library file
POST     /api/library/query                  ``{path, filters: {name: [lo, hi]}, robot, cost,
                                             scheme, success, order_by, limit}`` → entries
POST     /api/library/gait                   ``{path, id}`` → that gait, loaded into the session
POST     /api/library/stylemap               ``{path}`` → its verified gaits' style map: points
                                             (x, y, best label, scores), explained variance
=======  ==================================  ====================================================

Why these guards on a local tool: the server binds 127.0.0.1 by default, and on a loopback address
it answers only requests whose ``Host`` is a loopback name (a web page elsewhere cannot reach it
through DNS rebinding); POSTs must be ``application/json``, which a cross-site form cannot send.
Library paths must lie inside the
studio's library directories (403 otherwise, the same for a file that exists and one that does
not), and no answer quotes a file's contents. ``OPTIONS`` answers 204 with ``Allow`` (no CORS);
http.server's own errors (an unknown method, a malformed request) are JSON too. No request can stop
the server: every failure is answered (4xx for the request, 500 with the
message for a bug) and the next request is served as usual.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import re
import sys
import threading
import traceback
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from .app import ApiError, Studio

STATIC = Path(__file__).resolve().parent / "static"
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
}
MAX_BODY = 1 << 20
_GAIT_URL = re.compile(r"^/api/gaits/([A-Za-z0-9_-]+)(/animation\.html|/plots\.png)?$")
_JOB_URL = re.compile(r"^/api/jobs/([A-Za-z0-9_-]+)$")
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class StudioServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer holding one :class:`Studio`; ``url`` once bound."""

    daemon_threads = True

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        library: str | None = None,
        library_dirs: list[str | Path] | None = None,
    ):
        self.studio = Studio(library, library_dirs=library_dirs)
        self.host = host
        self.quiet = False
        super().__init__((host, port), StudioHandler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{port}/"

    def start(self) -> threading.Thread:
        """Serve on a daemon thread (for tests and embedding); stop with :meth:`close`."""
        thread = threading.Thread(target=self.serve_forever, name="studio-http", daemon=True)
        thread.start()
        return thread

    def close(self) -> None:
        self.shutdown()
        self.server_close()
        self.studio.close()


class StudioHandler(BaseHTTPRequestHandler):
    server: StudioServer
    server_version = "gaitopt-studio/0.1"

    # --- plumbing ----------------------------------------------------------------------------
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        if not self.server.quiet:
            sys.stderr.write(f"studio: {self.address_string()} {format % args}\n")

    def _send(self, status: int, body: bytes, content_type: str, cache: bool = False) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "private, max-age=3600" if cache else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, value: Any) -> None:
        body = json.dumps(value, allow_nan=False).encode()
        self._send(status, body, "application/json")

    def _error(self, status: int, message: str) -> None:
        """One printable line, at most ~500 characters: a message may quote the request."""
        from gaitopt.inputs import one_line

        message = one_line(message)
        if len(message) > 500:
            message = message[:497] + "..."
        self._json(status, {"error": message, "status": status})

    def _body(self) -> Any:
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise ApiError(415, f"send the request body as application/json (got {ctype!r})")
        try:
            length = int(self.headers.get("Content-Length") or 0)
        except ValueError:
            raise ApiError(400, "bad Content-Length header") from None
        if length > MAX_BODY:
            raise ApiError(413, f"request body of {length} bytes; at most {MAX_BODY} accepted")
        raw = self.rfile.read(length) if length > 0 else b""
        if not raw.strip():
            raise ApiError(400, "empty request body; expected a JSON object")
        try:
            return json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ApiError(400, f"request body is not valid JSON: {exc}") from None

    def _check_host(self) -> None:
        if not is_loopback(self.server.host):
            return
        host = self.headers.get("Host", "")
        name = urlsplit(f"//{host}").hostname or ""
        if not is_loopback(name):
            raise ApiError(403, f"the studio answers only on loopback names, not Host {host!r}")

    def _handle(self, method: str) -> None:
        try:
            self._check_host()
            path = urlsplit(self.path).path
            if method in ("GET", "HEAD"):
                self._get(path)
            else:
                self._post(path)
        except ApiError as exc:
            self._error(exc.status, exc.message)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the page went away mid-answer
        except Exception as exc:  # a bug: say so (without echoing the request), keep serving
            traceback.print_exc()
            with contextlib.suppress(OSError):
                self._error(500, f"internal error: {type(exc).__name__}")

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._handle("GET")

    def do_HEAD(self) -> None:  # noqa: N802
        self._handle("HEAD")

    def do_POST(self) -> None:  # noqa: N802
        self._handle("POST")

    def do_PUT(self) -> None:  # noqa: N802
        self._error(405, f"{self.command} is not supported; use GET or POST")

    def do_OPTIONS(self) -> None:  # noqa: N802
        """No CORS: the methods, and nothing that lets another origin in."""
        self.send_response(204)
        self.send_header("Allow", "GET, HEAD, POST")
        self.send_header("Content-Length", "0")
        self.end_headers()

    def send_error(self, code: int, message: str | None = None, explain: str | None = None):
        """http.server's own errors (unknown method, malformed request line, huge headers) as the
        API's JSON errors instead of an HTML page."""
        self.close_connection = True
        try:
            phrase = HTTPStatus(code).phrase
        except ValueError:
            phrase = "error"
        with contextlib.suppress(OSError):
            self._error(code, message or phrase)

    do_DELETE = do_PATCH = do_PUT  # noqa: N815

    # --- routes ------------------------------------------------------------------------------
    def _get(self, path: str) -> None:
        studio = self.server.studio
        if path in ("/", "/index.html"):
            return self._static("index.html")
        if path.startswith("/static/"):
            return self._static(path.removeprefix("/static/"))
        if path == "/api/options":
            return self._json(200, studio.options())
        if m := _JOB_URL.match(path):
            return self._json(200, studio.job(m.group(1)).to_json())
        if m := _GAIT_URL.match(path):
            gait_id, view = m.groups()
            if view == "/animation.html":
                return self._send(200, studio.animation_html(gait_id), CONTENT_TYPES[".html"], True)
            if view == "/plots.png":
                return self._send(200, studio.plots_png(gait_id), "image/png", True)
            return self._json(200, studio.gait(gait_id))
        if path in POST_ROUTES:
            raise ApiError(405, f"{path} takes POST with a JSON body")
        raise ApiError(404, f"no such page or endpoint: {path}")

    def _post(self, path: str) -> None:
        if path not in POST_ROUTES:
            if path == "/api/options" or _JOB_URL.match(path) or _GAIT_URL.match(path):
                raise ApiError(405, f"{path} takes GET")
            raise ApiError(404, f"no such endpoint: {path}")
        body = self._body()
        studio = self.server.studio
        if path == "/api/solve":
            job = studio.submit(body)
            return self._json(200 if job.done.is_set() else 202, job.to_json())
        handler = {
            "/api/library/open": studio.library_open,
            "/api/library/query": studio.library_query,
            "/api/library/gait": studio.library_gait,
            "/api/library/stylemap": studio.library_stylemap,
        }[path]
        return self._json(200, handler(body))

    def _static(self, name: str) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_-]+\.[a-z]+", name):
            raise ApiError(404, f"no static file {name!r}")
        path = STATIC / name
        if not path.is_file() or path.suffix not in CONTENT_TYPES:
            raise ApiError(404, f"no static file {name!r}")
        self._send(200, path.read_bytes(), CONTENT_TYPES[path.suffix])


POST_ROUTES = (
    "/api/solve",
    "/api/library/open",
    "/api/library/query",
    "/api/library/gait",
    "/api/library/stylemap",
)


def make_server(
    host: str = "127.0.0.1",
    port: int = 0,
    library: str | None = None,
    library_dirs: list[str | Path] | None = None,
) -> StudioServer:
    """A bound (not yet serving) studio server; port 0 picks a free port (see ``.url``)."""
    return StudioServer(host, port, library, library_dirs)
