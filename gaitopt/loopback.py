"""A small JSON-over-HTTP server for local tools: the studio's and the viewer study's common base.

Why one base: both servers are the standard library's ``ThreadingHTTPServer`` with the same
guards, and a guard fixed in one must hold in the other:

- bound to a loopback address, a server answers only requests whose ``Host`` is a loopback name
  (or one given in ``allow_hosts``, for a reverse proxy), so a web page elsewhere cannot reach it
  through DNS rebinding;
- request bodies must be ``application/json`` (a cross-site form cannot send that), at most
  ``max_body`` bytes, nested at most :data:`MAX_DEPTH` deep, with numbers of at most
  :data:`MAX_NUMBER` characters (Python's parser recurses per level and refuses integers of
  over 4300 digits with a plain ``ValueError``: both were 500s);
- every failure is answered — 4xx with ``{"error": message, "status": code}`` for the request,
  500 naming only the exception's type for a bug — and the next request is served as usual;
  http.server's own errors (an unknown method, a malformed request line) are JSON too;
- bursts are accepted (a listen backlog of :data:`BACKLOG`, a thread per connection) and a
  client that stops sending is dropped after :data:`READ_TIMEOUT` seconds (408 if it stopped
  inside its body), so one slow client never holds a connection for ever;
- no CORS: ``OPTIONS`` says which methods exist and lets no other origin in.

A subclass of :class:`JsonHandler` answers :meth:`~JsonHandler.get` and :meth:`~JsonHandler.post`
(raising :class:`ApiError` for a bad request); a :class:`LoopbackServer` holds what the handler
serves.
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
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from gaitopt.inputs import one_line

LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}
#: The longest error message sent (a message may quote the request).
MAX_MESSAGE = 500
#: The deepest nesting of arrays and objects a request body may have.
MAX_DEPTH = 64
#: The most characters one number of a request body may have (no physical value needs more).
MAX_NUMBER = 100
#: Connections the kernel queues while every thread is busy (http.server's default is 5).
BACKLOG = 256
#: Seconds a connection may be silent (before its request line, inside its body) before it is
#: closed.
READ_TIMEOUT = 30.0


class ApiError(Exception):
    """A request the server refuses: ``status`` (4xx) and a one-line ``message``."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def parse_json(raw: bytes) -> Any:
    """A request body as JSON, or :class:`ApiError` 400 saying why not (malformed, nested deeper
    than :data:`MAX_DEPTH`, a number longer than :data:`MAX_NUMBER` characters)."""
    depth = json_depth(raw)
    if depth > MAX_DEPTH:
        raise ApiError(400, f"request body is nested {depth} levels deep; at most {MAX_DEPTH}")
    try:
        return json.loads(raw, parse_int=_bounded(int), parse_float=_bounded(float))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ApiError(400, f"request body is not valid JSON: {exc}") from None


_STRINGS = re.compile(rb'"(?:[^"\\]|\\.)*"')


def json_depth(raw: bytes) -> int:
    """The deepest nesting of brackets in ``raw`` outside its strings (an upper bound for
    malformed text), in linear time and without recursion."""
    levels = np.frombuffer(_STRINGS.sub(b'""', raw), dtype=np.uint8)
    step = np.isin(levels, (ord("["), ord("{"))).astype(np.int64)
    step -= np.isin(levels, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))


def _bounded(kind: type) -> Any:
    def parse(text: str) -> Any:
        if len(text) > MAX_NUMBER:
            raise ApiError(400, f"a number of {len(text)} characters; at most {MAX_NUMBER}")
        return kind(text)

    return parse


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
    request_queue_size = BACKLOG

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
    #: Seconds of silence after which a connection is closed (http.server reads it as a socket
    #: timeout).
    timeout = READ_TIMEOUT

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
        self._body_read = True
        try:
            raw = self.rfile.read(length) if length > 0 else b""
        except TimeoutError:
            self.close_connection = True
            raise ApiError(
                408, f"the request body did not arrive within {self.timeout:g} s"
            ) from None
        if len(raw) < length:
            self.close_connection = True
            raise ApiError(400, f"the request body ended after {len(raw)} of {length} bytes")
        if not raw.strip():
            raise ApiError(400, "empty request body; expected a JSON object")
        return parse_json(raw)

    def check_host(self) -> None:
        if not is_loopback(self.server.host):
            return
        host = self.headers.get("Host", "")
        name = (urlsplit(f"//{host}").hostname or "").lower()
        if not (is_loopback(name) or name in self.server.allow_hosts):
            raise ApiError(403, f"{self.who} answers only on loopback names, not Host {host!r}")

    def _handle(self, method: str) -> None:
        self._body_read = False
        try:
            self.check_host()
            path = urlsplit(self.path).path
            if method == "POST":
                self.post(path)
            else:
                self.get(path)
        except ApiError as exc:
            if method == "POST" and not self._body_read:  # its unread body is no next request
                self.close_connection = True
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
