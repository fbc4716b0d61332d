"""``gaitopt study serve``: the study's pages and a small JSON API that stores every answer.

Endpoints (JSON; errors are ``{"error": message, "status": code}`` with a 4xx status):

=====  =====================  ===============================================================
GET    / and DIR/www/<file>   the pages, vendored jsPsych, each gait's animation and videos
GET    /api/config            the study config without the attention checks' answers
POST   /api/participants      ``{participant?, external?}`` → a new participant (random id,
                              gait order and label order) or, for a known id (body, else
                              cookie), their progress; ``external``: the link's other
                              parameters (crowd ids, Mechanical Turk's assignmentId)
POST   /api/answers           ``{participant, kind, item, value}`` → stored; 409 if answered
POST   /api/complete          ``{participant}`` → ``{completion_code}`` once all is answered
=====  =====================  ===============================================================

``kind`` is ``consent`` (item ``consent``, value true or false; when the study has a consent page,
nothing else is taken before a true one, and nothing at all after a false one), ``quiz`` (item:
attempt number, value: ``{quiz1: option, ...}``), ``rating`` (item: gait key; value by the study's
design: ``rating`` ``{rating: 1..7, explanation}``, ``all-labels`` ``{ratings: {label: 1..7 for
every label}, explanation}``, ``forced-choice`` ``{choice: label, explanation}``), ``check`` (item:
check id, value: an option) or ``demographic`` (item: question id, value: text). Every answer is
one SQLite transaction
(see :mod:`gaitopt.study.responses`); after each rating, check or completion ``DIR/responses.csv``
and ``DIR/participants.csv`` (crowd ids, completion codes, validity) are rewritten. Only files under ``DIR/www`` are served (the config with its check answers and the
responses are not), resolved and checked so that no path, encoded or symlinked, leaves it.

The guards every request passes (loopback ``Host`` names or those given with ``allow_hosts`` for a
reverse proxy, JSON bodies, errors as JSON) are :mod:`gaitopt.loopback`'s, shared with the studio.
"""

from __future__ import annotations

import re
import secrets
import threading
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from gaitopt.loopback import ApiError, JsonHandler, LoopbackServer

from .config import CONSENT, StudyError, client_config, design, load_config, study_labels
from .create import RESPONSES_NAME
from .responses import (
    DuplicateAnswer,
    ResponseStore,
    consented,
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
_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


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
        self.design = design(self.config)
        consent = self.config.get("consent") or {}
        self.default_consent = consent.get("text") == CONSENT["text"]
        self.labels = study_labels(self.config)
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
            order = self._order(self.keys, "randomize")
            labels = [] if self.design == "rating" else self._order(self.labels, "randomize_labels")
            code = secrets.token_hex(4).upper()
            self.store.add_participant(pid, order, code, external, labels)
            state = self.store.participant(pid)
        return self._progress(state)

    def _order(self, items: list[str], option: str) -> list[str]:
        """``items`` shuffled for a new participant (unless the config turns ``option`` off)."""
        out = list(items)
        if self.config.get(option, True):
            secrets.SystemRandom().shuffle(out)
        return out

    def _progress(self, state: dict[str, Any]) -> dict[str, Any]:
        answers = state["answers"]
        out = {
            "participant": state["id"],
            "order": state["order"],
            "label_order": state["label_order"] or list(self.labels),
            "consent": consented(answers),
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
            "consent": self._consent,
            "quiz": self._quiz,
            "rating": self._rating,
            "check": self._check,
            "demographic": self._demographic,
        }.get(kind)
        if check is None:
            raise ApiError(
                400, f'"kind" must be consent, quiz, rating, check or demographic, not {kind!r}'
            )
        if kind != "consent":
            self._need_consent(state)
        correct = check(state, item, value)
        try:
            self.store.add_answer(state["id"], kind, item, value, correct)
        except DuplicateAnswer as exc:
            raise ApiError(409, str(exc)) from None
        if kind in ("rating", "check"):
            self.write_csv()
        return {"stored": True, "kind": kind, "item": item, "correct": correct}

    def _need_consent(self, state: dict) -> None:
        """With a consent page, answers count only from someone who agreed to take part."""
        if not self.config.get("consent"):
            return
        agreed = consented(state["answers"])
        if agreed is None:
            raise ApiError(409, "answer the consent page first")
        if not agreed:
            raise ApiError(409, "this participant declined to take part; answers are closed")

    def _consent(self, state: dict, item: str, value: Any) -> None:
        if not self.config.get("consent"):
            raise ApiError(400, "this study has no consent page")
        if item != "consent" or not isinstance(value, bool):
            raise ApiError(400, 'a consent answer is item "consent" with value true or false')
        return None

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
        shape = {
            "rating": ("rating", '{"rating": 1..7, "explanation": text}'),
            "all-labels": ("ratings", '{"ratings": {label: 1..7, ...}, "explanation": text}'),
            "forced-choice": ("choice", '{"choice": label, "explanation": text}'),
        }[self.design]
        if not isinstance(value, dict) or set(value) != {shape[0], "explanation"}:
            raise ApiError(400, f"an answer to a gait's page in this study is {shape[1]}")
        answer = value[shape[0]]
        if self.design == "rating":
            _check_rating("rating", answer)
        elif self.design == "all-labels":
            if not isinstance(answer, dict) or set(answer) != set(self.labels):
                raise ApiError(400, f'"ratings" must rate every label: {", ".join(self.labels)}')
            for name, rating in answer.items():
                _check_rating(f"ratings.{name}", rating)
        elif answer not in self.labels:
            raise ApiError(400, f'"choice" must be one of {", ".join(self.labels)}')
        text = value["explanation"]
        if not isinstance(text, str) or not text.strip():
            raise ApiError(400, '"explanation" is required: say in words why you answered so')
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
        if self.config.get("consent") and not consented(answers):
            missing.insert(0, "consent")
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


def _check_rating(name: str, rating: Any) -> None:
    if isinstance(rating, bool) or not isinstance(rating, int) or not 1 <= rating <= 7:
        raise ApiError(400, f'"{name}" must be a whole number 1..7, got {rating!r}')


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


class StudyServer(LoopbackServer):
    """A loopback server holding one :class:`Study`; ``url`` once bound."""

    def __init__(
        self,
        study_dir: str | Path,
        host: str = "127.0.0.1",
        port: int = 0,
        allow_hosts: tuple[str, ...] = (),
    ):
        self.study = Study(study_dir)
        super().__init__(host, port, StudyHandler, allow_hosts)

    def release(self) -> None:
        self.study.close()


class StudyHandler(JsonHandler):
    server: StudyServer
    server_version = "gaitopt-study/0.1"
    log_name = "study"
    max_body = MAX_BODY

    def get(self, path: str) -> None:
        if path == "/favicon.ico":  # browsers ask for it; the study has none
            self.send_body(204, b"", "image/x-icon")
        elif path == "/api/config":
            self.send_json(200, client_config(self.server.study.config))
        elif path.startswith("/api/"):
            raise ApiError(404 if path not in POSTS else 405, f"no GET endpoint {path}")
        else:
            file = self.server.study.file(path)
            self.send_body(200, file.read_bytes(), CONTENT_TYPES[file.suffix])

    def post(self, path: str) -> None:
        if path not in POSTS:
            raise ApiError(404, f"no POST endpoint {path}")
        body = self.read_json()
        if not isinstance(body, dict):
            raise ApiError(400, "the request body must be a JSON object")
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
            return self.send_json(200, state, {"Set-Cookie": cookie})
        if path == "/api/answers":
            return self.send_json(200, study.answer(body))
        return self.send_json(200, study.complete(body))


POSTS = ("/api/participants", "/api/answers", "/api/complete")


def make_server(
    study_dir: str | Path, host: str = "127.0.0.1", port: int = 0, allow_hosts=()
) -> StudyServer:
    """A bound (not yet serving) study server; port 0 picks a free port (see ``.url``)."""
    return StudyServer(study_dir, host, port, tuple(allow_hosts))
