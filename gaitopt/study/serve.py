"""``gaitopt study serve``: the study's pages and a small JSON API that stores every answer.

Endpoints (JSON; errors are ``{"error": message, "status": code}`` with a 4xx status):

=====  =====================  ===============================================================
GET    / and DIR/www/<file>   the pages, vendored jsPsych, each gait's animation and videos
GET    /api/config            the study config without the attention checks' answers
POST   /api/participants      ``{participant?, external?}`` → a new participant (random id
                              and gait order) or, for a known id (body, else cookie), their
                              progress; ``external``: the link's other parameters (crowd ids)
POST   /api/answers           ``{participant, kind, item, value}`` → stored; 409 if answered
POST   /api/complete          ``{participant}`` → ``{completion_code}`` once all is answered
=====  =====================  ===============================================================

``kind`` is ``quiz`` (item: attempt number, value: ``{quiz1: option, ...}``), ``rating`` (item:
gait key, value: ``{rating: 1..7, explanation: text}``), ``check`` (item: check id, value: an
option) or ``demographic`` (item: question id, value: text). Every answer is one SQLite transaction
(see :mod:`gaitopt.study.responses`); after each rating, check or completion ``DIR/responses.csv``
and ``DIR/participants.csv`` (crowd ids, completion codes, validity) are rewritten. Only files under ``DIR/www`` are served (the config with its check answers and the
responses are not), resolved and checked so that no path, encoded or symlinked, leaves it.

Why the Host check: bound to a loopback address, the server answers only loopback ``Host`` names
(or those given with ``allow_hosts``, for a reverse proxy), so a web page elsewhere cannot reach it
through DNS rebinding. No request can stop the server: every failure is answered and the next
request served.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import re
import secrets
import sys
import threading
import traceback
from http.cookies import SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from .config import StudyError, client_config, load_config
from .create import RESPONSES_NAME
from .responses import (
    DuplicateAnswer,
    ResponseStore,
    quiz_passed,
    store_ratings,
    write_csv,
    write_participants_csv,
)

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".gif": "image/gif",
    ".mp4": "video/mp4",
}
#: The largest request body accepted (an explanation is a few sentences).
MAX_BODY = 64 * 1024
MAX_TEXT = 5000
COOKIE = "gaitopt_study"
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}
_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class ApiError(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class Study:
    """One study directory's state: config, answer store, and the rules an answer must meet."""

    def __init__(self, study_dir: str | Path):
        self.dir = Path(study_dir).resolve()
        self.config = load_config(self.dir)
        self.www = (self.dir / "www").resolve()
        if not (self.www / "index.html").is_file():
            raise StudyError(f"{self.dir} has no pages (www/index.html); make it with study create")
        self.store = ResponseStore(self.dir / RESPONSES_NAME)
        self.keys = [g["key"] for g in self.config["gaits"]]
        self.checks = {c["id"]: c for c in self.config.get("attention_checks") or []}
        self.demographics = {d["id"]: d for d in self.config.get("demographics") or []}
        self._csv_lock = threading.Lock()

    def close(self) -> None:
        self.write_csv()
        self.store.close()

    def write_csv(self) -> Path:
        """Rewrite ``responses.csv`` (the interchange CSV) and ``participants.csv``."""
        with self._csv_lock:
            rows, _ = store_ratings(self.store, self.config)
            write_participants_csv(self.store, self.config, self.dir / "participants.csv")
            return write_csv(rows, self.dir / "responses.csv")

    # --- participants ------------------------------------------------------------------------
    def participant(self, pid: str | None, external: Any = None) -> dict[str, Any]:
        """Resume ``pid`` if it is known, else start a new participant (with ``external``: the
        crowd platform's ids from the study link, e.g. ``{"PROLIFIC_PID": ...}``)."""
        external = _external(external)
        state = self.store.participant(pid) if pid and _ID.match(pid) else None
        if state is None:
            pid = secrets.token_hex(8)
            order = list(self.keys)
            if self.config.get("randomize", True):
                secrets.SystemRandom().shuffle(order)
            code = secrets.token_hex(4).upper()
            self.store.add_participant(pid, order, code, external)
            state = self.store.participant(pid)
        return self._progress(state)

    def _progress(self, state: dict[str, Any]) -> dict[str, Any]:
        answers = state["answers"]
        out = {
            "participant": state["id"],
            "order": state["order"],
            "quiz_passed": quiz_passed(answers),
            "quiz_attempts": len(answers["quiz"]),
            "answered": {kind: sorted(items) for kind, items in answers.items()},
            "completed": state["completed"] is not None,
        }
        if out["completed"]:
            out["completion_code"] = state["completion_code"]
        return out

    def _state(self, body: dict) -> dict[str, Any]:
        pid = body.get("participant")
        state = self.store.participant(pid) if isinstance(pid, str) and _ID.match(pid) else None
        if state is None:
            raise ApiError(404, f"unknown participant {pid!r}; start at the study's first page")
        return state

    # --- answers -----------------------------------------------------------------------------
    def answer(self, body: dict) -> dict[str, Any]:
        state = self._state(body)
        if state["completed"] is not None:
            raise ApiError(409, "this participant has finished the study; answers are closed")
        kind, item, value = body.get("kind"), body.get("item"), body.get("value")
        if not isinstance(item, str) or not item:
            raise ApiError(400, '"item" must be a non-empty string')
        check = {
            "quiz": self._quiz,
            "rating": self._rating,
            "check": self._check,
            "demographic": self._demographic,
        }.get(kind)
        if check is None:
            raise ApiError(400, f'"kind" must be quiz, rating, check or demographic, not {kind!r}')
        correct = check(state, item, value)
        try:
            self.store.add_answer(state["id"], kind, item, value, correct)
        except DuplicateAnswer as exc:
            raise ApiError(409, str(exc)) from None
        if kind in ("rating", "check"):
            self.write_csv()
        return {"stored": True, "kind": kind, "item": item, "correct": correct}

    def _quiz(self, state: dict, item: str, value: Any) -> bool:
        if quiz_passed(state["answers"]):
            raise ApiError(409, "the quiz is already passed")
        quiz = self.config.get("quiz") or []
        names = [f"quiz{i}" for i in range(1, len(quiz) + 1)]
        if not isinstance(value, dict) or set(value) != set(names):
            raise ApiError(400, f"a quiz answer is {{{', '.join(names)}}} with one option each")
        return all(value[n] == q["answer"] for n, q in zip(names, quiz, strict=True))

    def _rating(self, state: dict, item: str, value: Any) -> None:
        if item not in self.keys:
            raise ApiError(
                400, f"no gait {item!r} in this study (its gaits: {', '.join(self.keys)})"
            )
        if self.config.get("quiz") and not quiz_passed(state["answers"]):
            raise ApiError(409, "pass the quiz before rating")
        if not isinstance(value, dict) or set(value) != {"rating", "explanation"}:
            raise ApiError(400, 'a rating is {"rating": 1..7, "explanation": text}')
        rating, text = value["rating"], value["explanation"]
        if isinstance(rating, bool) or not isinstance(rating, int) or not 1 <= rating <= 7:
            raise ApiError(400, f'"rating" must be a whole number 1..7, got {rating!r}')
        if not isinstance(text, str) or not text.strip():
            raise ApiError(400, '"explanation" is required: say in words why you chose the rating')
        if len(text) > MAX_TEXT:
            raise ApiError(413, f'"explanation" of {len(text)} characters; at most {MAX_TEXT}')
        return None

    def _check(self, state: dict, item: str, value: Any) -> bool:
        check = self.checks.get(item)
        if check is None:
            raise ApiError(400, f"no attention check {item!r}")
        if value not in check["options"]:
            raise ApiError(400, f"{item}: answer with one of {', '.join(check['options'])}")
        return value == check["answer"]

    def _demographic(self, state: dict, item: str, value: Any) -> None:
        question = self.demographics.get(item)
        if question is None:
            raise ApiError(400, f"no demographic question {item!r}")
        if not isinstance(value, str) or len(value) > 500:
            raise ApiError(400, f"{item}: the answer must be text of at most 500 characters")
        if value and question.get("options") and value not in question["options"]:
            raise ApiError(400, f"{item}: answer with one of {', '.join(question['options'])}")
        return None

    def complete(self, body: dict) -> dict[str, Any]:
        state = self._state(body)
        answers = state["answers"]
        missing = [k for k in self.keys if k not in answers["rating"]]
        missing += [c for c in self.checks if c not in answers["check"]]
        if self.config.get("quiz") and not quiz_passed(answers):
            missing.insert(0, "quiz")
        if missing:
            raise ApiError(409, f"not finished: still to answer {', '.join(missing)}")
        self.store.complete(state["id"])
        self.write_csv()
        return {"completion_code": state["completion_code"]}

    # --- files -------------------------------------------------------------------------------
    def file(self, url_path: str) -> Path:
        """The file under ``www`` that a URL path names; 404 for anything else."""
        rel = unquote(url_path).lstrip("/") or "index.html"
        parts = rel.split("/")
        if "\x00" in rel or "\\" in rel or any(p in ("", ".", "..") or p[0] == "." for p in parts):
            raise ApiError(404, f"no such file: {url_path}")
        path = (self.www / rel).resolve()
        if not path.is_relative_to(self.www) or not path.is_file():
            raise ApiError(404, f"no such file: {url_path}")
        if path.suffix not in CONTENT_TYPES:
            raise ApiError(404, f"no such file: {url_path}")
        return path


def _external(value: Any) -> dict[str, str]:
    """The link's extra parameters as given, within bounds (a few short strings)."""
    if value is None:
        return {}
    ok = isinstance(value, dict) and len(value) <= 10
    ok = ok and all(
        isinstance(k, str) and isinstance(v, str) and len(k) <= 64 and len(v) <= 200
        for k, v in value.items()
    )
    if not ok:
        raise ApiError(400, '"external" must map at most 10 names to short strings')
    return dict(value)


class StudyServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer holding one :class:`Study`; ``url`` once bound."""

    daemon_threads = True

    def __init__(
        self,
        study_dir: str | Path,
        host: str = "127.0.0.1",
        port: int = 0,
        allow_hosts: tuple[str, ...] = (),
    ):
        self.study = Study(study_dir)
        self.host = host
        self.allow_hosts = {h.lower() for h in allow_hosts}
        self.quiet = False
        super().__init__((host, port), StudyHandler)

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
            target=self.serve_forever, args=(0.05,), name="study-http", daemon=True
        )  # a short poll interval: close() returns at once
        thread.start()
        return thread

    def close(self) -> None:
        self.shutdown()
        self.server_close()
        self.study.close()


class StudyHandler(BaseHTTPRequestHandler):
    server: StudyServer
    server_version = "gaitopt-study/0.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        if not self.server.quiet:
            sys.stderr.write(f"study: {self.address_string()} {format % args}\n")

    def _send(self, status: int, body: bytes, ctype: str, headers: dict | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, value: Any, headers: dict | None = None) -> None:
        self._send(status, json.dumps(value).encode(), "application/json", headers)

    def _body(self) -> dict:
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
        try:
            body = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ApiError(400, f"request body is not valid JSON: {exc}") from None
        if not isinstance(body, dict):
            raise ApiError(400, "the request body must be a JSON object")
        return body

    def _check_host(self) -> None:
        if not is_loopback(self.server.host):
            return
        host = self.headers.get("Host", "")
        name = (urlsplit(f"//{host}").hostname or "").lower()
        if not (is_loopback(name) or name in self.server.allow_hosts):
            raise ApiError(403, f"this server answers only on loopback names, not Host {host!r}")

    def _handle(self, method: str) -> None:
        try:
            self._check_host()
            path = urlsplit(self.path).path
            if method == "POST":
                self._post(path)
            elif path == "/favicon.ico":  # browsers ask for it; the study has none
                self._send(204, b"", "image/x-icon")
            elif path == "/api/config":
                self._json(200, client_config(self.server.study.config))
            elif path.startswith("/api/"):
                raise ApiError(404 if path not in POSTS else 405, f"no GET endpoint {path}")
            else:
                file = self.server.study.file(path)
                self._send(200, file.read_bytes(), CONTENT_TYPES[file.suffix])
        except ApiError as exc:
            self._json(exc.status, {"error": exc.message, "status": exc.status})
        except (BrokenPipeError, ConnectionResetError):
            pass
        except Exception as exc:  # a bug: say so, keep serving
            traceback.print_exc()
            with contextlib.suppress(OSError):
                self._json(500, {"error": f"internal error: {type(exc).__name__}: {exc}"})

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._handle("GET")

    def do_HEAD(self) -> None:  # noqa: N802
        self._handle("HEAD")

    def do_POST(self) -> None:  # noqa: N802
        self._handle("POST")

    def do_PUT(self) -> None:  # noqa: N802
        self._json(405, {"error": f"{self.command} is not supported; use GET or POST"})

    do_DELETE = do_PATCH = do_PUT  # noqa: N815

    def _post(self, path: str) -> None:
        if path not in POSTS:
            raise ApiError(404, f"no POST endpoint {path}")
        body = self._body()
        study = self.server.study
        if path == "/api/participants":
            pid = body.get("participant")
            if pid is None:
                cookie = SimpleCookie(self.headers.get("Cookie", ""))
                pid = cookie[COOKIE].value if COOKIE in cookie else None
            if pid is not None and not isinstance(pid, str):
                raise ApiError(400, '"participant" must be a string id')
            state = study.participant(pid, body.get("external"))
            cookie = f"{COOKIE}={state['participant']}; Path=/; Max-Age=2592000; SameSite=Lax"
            return self._json(200, state, {"Set-Cookie": cookie})
        if path == "/api/answers":
            return self._json(200, study.answer(body))
        return self._json(200, study.complete(body))


POSTS = ("/api/participants", "/api/answers", "/api/complete")


def make_server(
    study_dir: str | Path, host: str = "127.0.0.1", port: int = 0, allow_hosts=()
) -> StudyServer:
    """A bound (not yet serving) study server; port 0 picks a free port (see ``.url``)."""
    return StudyServer(study_dir, host, port, tuple(allow_hosts))
