"""A small JSON-over-HTTP server for local tools: the studio's and the viewer study's common base.

Why one base: both servers are the standard library's ``ThreadingHTTPServer`` with the same
guards, and a guard fixed in one must hold in the other:

- bound to a loopback address, a server answers only requests whose ``Host`` is a loopback name
  (or one given in ``allow_hosts``, for a reverse proxy), so a web page elsewhere cannot reach it
  through DNS rebinding;
- request bodies must be ``application/json`` (a cross-site form cannot send that) and at most
  ``max_body`` bytes;
- every failure is answered — 4xx with ``{"error": message, "status": code}`` for the request,
  500 naming only the exception's type for a bug — and the next request is served as usual;
  http.server's own errors (an unknown method, a malformed request line) are JSON too;
- no CORS: ``OPTIONS`` says which methods exist and lets no other origin in.

A subclass of :class:`JsonHandler` answers :meth:`~JsonHandler.get` and :meth:`~JsonHandler.post`
(raising :class:`ApiError` for a bad request); a :class:`LoopbackServer` holds what the handler
serves.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import sys
import threading
import traceback
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import urlsplit

from gaitopt.inputs import one_line

LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}
#: The longest error message sent (a message may quote the request).
MAX_MESSAGE = 500


class ApiError(Exception):
    """A request the server refuses: ``status`` (4xx) and a one-line ``message``."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine's loopback."""
    if host in LOOPBACK_NAMES or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class LoopbackServer(ThreadingHTTPServer):
    """A threading HTTP server with a ``url`` once bound, to be run on a thread or in the
    foreground; ``allow_hosts`` are public names answered behind a reverse proxy."""

    daemon_threads = True

    def __init__(self, host: str, port: int, handler: type[JsonHandler], allow_hosts=()) -> None:
        self.host = host
        self.allow_hosts = {h.lower() for h in allow_hosts}
        self.quiet = False
        super().__init__((host, port), handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{port}/"

    def start(self) -> threading.Thread:
        """Serve on a daemon thread (tests, notebooks); stop with :meth:`close`."""
        thread = threading.Thread(
            target=self.serve_forever, args=(0.05,), name=type(self).__name__, daemon=True
        )  # a short poll interval: close() returns at once
        thread.start()
        return thread

    def release(self) -> None:
        """Let go of what the server holds besides its socket (files, worker threads);
        subclasses extend it."""

    def close(self) -> None:
        """Stop serving on its thread (see :meth:`start`), then release everything."""
        self.shutdown()
        self.server_close()
        self.release()

    def serve_until_interrupted(self) -> None:
        """Serve in the foreground until Ctrl-C, then release everything (a command's server)."""
        try:
            self.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            self.server_close()
            self.release()


class JsonHandler(BaseHTTPRequestHandler):
    """Request plumbing shared by the servers (see the module docstring)."""

    server: LoopbackServer
    #: The prefix of this server's log lines.
    log_name = "server"
    #: The largest request body accepted, in bytes.
    max_body = 1 << 20
    #: What a request to another Host is told (who answers only on loopback names).
    who = "this server"

    # --- routes: what a subclass answers -------------------------------------------------------
    def get(self, path: str) -> None:
        raise ApiError(404, f"no such page or endpoint: {path}")

    def post(self, path: str) -> None:
        raise ApiError(404, f"no such endpoint: {path}")

    # --- answering -----------------------------------------------------------------------------
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        if not self.server.quiet:
            sys.stderr.write(f"{self.log_name}: {self.address_string()} {format % args}\n")

    def send_body(
        self,
        status: int,
        body: bytes,
        content_type: str,
        headers: dict[str, str] | None = None,
        cache: bool = False,
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "private, max-age=3600" if cache else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def send_json(self, status: int, value: Any, headers: dict[str, str] | None = None) -> None:
        body = json.dumps(value, allow_nan=False).encode()
        self.send_body(status, body, "application/json", headers)

    def send_api_error(self, status: int, message: str) -> None:
        """One printable line, at most :data:`MAX_MESSAGE` characters."""
        message = one_line(message)
        if len(message) > MAX_MESSAGE:
            message = message[: MAX_MESSAGE - 3] + "..."
        self.send_json(status, {"error": message, "status": status})

    def read_json(self) -> Any:
        """The request's JSON body (415, 413 or 400 if it is not one)."""
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise ApiError(415, f"send the request body as application/json (got {ctype!r})")
        try:
            length = int(self.headers.get("Content-Length") or 0)
        except ValueError:
            raise ApiError(400, "bad Content-Length header") from None
        if length > self.max_body:
            raise ApiError(413, f"request body of {length} bytes; at most {self.max_body} accepted")
        raw = self.rfile.read(length) if length > 0 else b""
        if not raw.strip():
            raise ApiError(400, "empty request body; expected a JSON object")
        try:
            return json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ApiError(400, f"request body is not valid JSON: {exc}") from None

    def check_host(self) -> None:
        if not is_loopback(self.server.host):
            return
        host = self.headers.get("Host", "")
        name = (urlsplit(f"//{host}").hostname or "").lower()
        if not (is_loopback(name) or name in self.server.allow_hosts):
            raise ApiError(403, f"{self.who} answers only on loopback names, not Host {host!r}")

    def _handle(self, method: str) -> None:
        try:
            self.check_host()
            path = urlsplit(self.path).path
            if method == "POST":
                self.post(path)
            else:
                self.get(path)
        except ApiError as exc:
            self.send_api_error(exc.status, exc.message)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the page went away mid-answer
        except Exception as exc:  # a bug: say so (without echoing the request), keep serving
            traceback.print_exc()
            with contextlib.suppress(OSError):
                self.send_api_error(500, f"internal error: {type(exc).__name__}")

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._handle("GET")

    def do_HEAD(self) -> None:  # noqa: N802
        self._handle("HEAD")

    def do_POST(self) -> None:  # noqa: N802
        self._handle("POST")

    def do_PUT(self) -> None:  # noqa: N802
        self.send_api_error(405, f"{self.command} is not supported; use GET or POST")

    do_DELETE = do_PATCH = do_PUT  # noqa: N815

    def do_OPTIONS(self) -> None:  # noqa: N802
        """No CORS: the methods, and nothing that lets another origin in."""
        self.send_response(204)
        self.send_header("Allow", "GET, HEAD, POST")
        self.send_header("Content-Length", "0")
        self.end_headers()

    def send_error(self, code: int, message: str | None = None, explain: str | None = None):
        """http.server's own errors (unknown method, malformed request line, huge headers) as
        JSON errors instead of an HTML page."""
        self.close_connection = True
        try:
            phrase = HTTPStatus(code).phrase
        except ValueError:
            phrase = "error"
        with contextlib.suppress(OSError):
            self.send_api_error(code, message or phrase)
