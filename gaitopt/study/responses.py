"""Study answers: the SQLite store ``serve`` writes, the interchange CSV, and the hosted-survey importer.

Why SQLite, like the gait library: a study runs for days with people arriving at any time. Each
answer is one transaction in WAL mode with ``synchronous=FULL``, written when it is given, so a
crash or restart of the server loses nothing and a participant can resume where they stopped.
Answers are kept exactly as given (``value`` is the submitted JSON); validity is derived from
them, never stored in their place.

Validity (one rule for the served study and for imports): a participant's ratings are valid (1)
when they passed the quiz, answered every attention check correctly and rated every gait; otherwise
every rating of theirs is invalid (0), with the reasons listed by :func:`validity`.

The interchange CSV has one row per rating: ``participant,gait,label,rating,explanation,valid``.
It is what ``serve`` writes out (``DIR/responses.csv``), what the importer makes of a hosted
survey's export, and what ``analyze`` reads. Every CSV gaitopt writes goes through
:func:`spreadsheet_cell`: a participant's text that begins like a formula (``=HYPERLINK(...)``)
must not run when a researcher opens the file in a spreadsheet.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sqlite3
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitopt.inputs import is_number_text

from .config import StudyError

COLUMNS = ("participant", "gait", "label", "rating", "explanation", "valid")
KINDS = ("quiz", "rating", "check", "demographic")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    gait_order TEXT NOT NULL,
    completion_code TEXT NOT NULL,
    completed REAL,
    external TEXT NOT NULL DEFAULT '{}'
);
CREATE TABLE IF NOT EXISTS answers (
    seq INTEGER PRIMARY KEY,
    participant TEXT NOT NULL REFERENCES participants(id),
    kind TEXT NOT NULL,
    item TEXT NOT NULL,
    value TEXT NOT NULL,
    correct INTEGER,
    created REAL NOT NULL,
    UNIQUE (participant, kind, item)
);
"""


#: What makes a spreadsheet read a cell as a formula (OWASP's list: some programs drop a leading
#: tab or carriage return before they look).
FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_cell(value: Any) -> str:
    """``value`` as a CSV cell a spreadsheet shows as text: a text that begins like a formula
    (or with the apostrophe this adds) gets a leading apostrophe, which spreadsheets read as
    "text" and do not show; numbers (``-0.5``) are left as they are. Reversed by
    :func:`from_spreadsheet_cell`, so reading a file back gives exactly what was written."""
    text = str(value)
    if text.startswith((*FORMULA_PREFIXES, "'")) and not is_number_text(text):
        return "'" + text
    return text


def from_spreadsheet_cell(text: str) -> str:
    """The text :func:`spreadsheet_cell` was given (any other cell as it is)."""
    if text.startswith("'") and text[1:].startswith((*FORMULA_PREFIXES, "'")):
        return text[1:]
    return text


def spreadsheet_row(cells: Iterable[Any]) -> list[str]:
    """A CSV row of :func:`spreadsheet_cell` cells (for ``csv.writer(...).writerow``)."""
    return [spreadsheet_cell(c) for c in cells]


class DuplicateAnswer(StudyError):
    """This participant already answered this item (answers are never overwritten)."""


@dataclass(frozen=True)
class Rating:
    """One row of the interchange CSV."""

    participant: str
    gait: str
    label: str
    rating: int
    explanation: str
    valid: bool

    def as_row(self) -> list[str]:
        return [
            self.participant,
            self.gait,
            self.label,
            str(self.rating),
            self.explanation,
            str(int(self.valid)),
        ]


# --- the store -------------------------------------------------------------------------------
class ResponseStore:
    """The answers of one study (``DIR/responses.sqlite``); safe to share between threads."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._lock = threading.Lock()
        self._conn = sqlite3.connect(str(self.path), check_same_thread=False, isolation_level=None)
        try:
            self._prepare()
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise StudyError(f"{self.path} is not a study's answer store: {exc}") from None

    def _prepare(self) -> None:
        tables = {r[0] for r in self._conn.execute("SELECT name FROM sqlite_master")}
        if tables and not {"participants", "answers"} <= tables:
            raise sqlite3.DatabaseError(f"it has tables {', '.join(sorted(tables))}")
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.executescript(_SCHEMA)
        columns = {r[1] for r in self._conn.execute("PRAGMA table_info(participants)")}
        if "external" not in columns:  # stores from before crowd ids were kept
            self._conn.execute(
                "ALTER TABLE participants ADD COLUMN external TEXT NOT NULL DEFAULT '{}'"
            )

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> ResponseStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_participant(
        self, pid: str, order: list[str], code: str, external: dict[str, str] | None = None
    ) -> None:
        """A new participant; ``external``: the crowd platform's ids from the study link."""
        with self._lock:
            self._conn.execute(
                "INSERT INTO participants (id, created, gait_order, completion_code, external) "
                "VALUES (?, ?, ?, ?, ?)",
                (pid, time.time(), json.dumps(order), code, json.dumps(external or {})),
            )

    def participant(self, pid: str) -> dict[str, Any] | None:
        """``{id, order, completion_code, completed, external, answers: {kind: {item: answer}}}``
        or None."""
        with self._lock:
            row = self._conn.execute(
                "SELECT id, gait_order, completion_code, completed, external FROM participants "
                "WHERE id = ?",
                (pid,),
            ).fetchone()
            if row is None:
                return None
            answers = self._conn.execute(
                "SELECT kind, item, value, correct FROM answers WHERE participant = ? ORDER BY seq",
                (pid,),
            ).fetchall()
        grouped: dict[str, dict[str, Any]] = {kind: {} for kind in KINDS}
        for kind, item, value, correct in answers:
            grouped.setdefault(kind, {})[item] = {
                "value": json.loads(value),
                "correct": None if correct is None else bool(correct),
            }
        return {
            "id": row[0],
            "order": json.loads(row[1]),
            "completion_code": row[2],
            "completed": row[3],
            "external": json.loads(row[4]),
            "answers": grouped,
        }

    def add_answer(
        self, pid: str, kind: str, item: str, value: Any, correct: bool | None = None
    ) -> None:
        """Store one answer; :class:`DuplicateAnswer` if this item was answered before."""
        try:
            with self._lock:
                self._conn.execute(
                    "INSERT INTO answers (participant, kind, item, value, correct, created) "
                    "VALUES (?, ?, ?, ?, ?, ?)",
                    (pid, kind, item, json.dumps(value), correct, time.time()),
                )
        except sqlite3.IntegrityError:
            raise DuplicateAnswer(f"{kind} {item!r} was already answered") from None

    def complete(self, pid: str) -> None:
        with self._lock:
            self._conn.execute(
                "UPDATE participants SET completed = ? WHERE id = ? AND completed IS NULL",
                (time.time(), pid),
            )

    def participants(self) -> list[dict[str, Any]]:
        with self._lock:
            ids = [r[0] for r in self._conn.execute("SELECT id FROM participants ORDER BY created")]
        return [p for p in (self.participant(i) for i in ids) if p is not None]


# --- validity --------------------------------------------------------------------------------
def quiz_passed(answers: dict[str, Any]) -> bool:
    return any(a["correct"] for a in answers.get("quiz", {}).values())


def validity(participant: dict[str, Any], config: dict[str, Any]) -> list[str]:
    """Why this participant's ratings are invalid (an empty list: valid)."""
    answers = participant["answers"]
    reasons = []
    if config.get("quiz") and not quiz_passed(answers):
        reasons.append("did not pass the quiz")
    for check in config.get("attention_checks") or []:
        given = answers.get("check", {}).get(check["id"])
        if given is None:
            reasons.append(f"did not answer attention check {check['id']}")
        elif given["value"] != check["answer"]:
            reasons.append(f"failed attention check {check['id']}")
    rated = len(answers.get("rating", {}))
    if rated < len(config["gaits"]):
        reasons.append(f"did not finish ({rated} of {len(config['gaits'])} gaits rated)")
    return reasons


def store_ratings(
    store: ResponseStore, config: dict[str, Any]
) -> tuple[list[Rating], dict[str, list[str]]]:
    """Every stored rating as an interchange row, and each participant's exclusion reasons."""
    label_of = {g["key"]: g["label"] for g in config["gaits"]}
    gait_of = {g["key"]: str(g["id"]) for g in config["gaits"]}
    rows, reasons = [], {}
    for p in store.participants():
        why = validity(p, config)
        reasons[p["id"]] = why
        for key, answer in p["answers"].get("rating", {}).items():
            v = answer["value"]
            rows.append(
                Rating(p["id"], gait_of[key], label_of[key], v["rating"], v["explanation"], not why)
            )
    return rows, reasons


def write_participants_csv(
    store: ResponseStore, config: dict[str, Any], path: str | os.PathLike
) -> Path:
    """One row per participant: ids from the crowd platform, completion code and validity — what
    a researcher needs to approve or pay crowd workers."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["participant", "external", "completion_code", "completed", "valid", "reasons"])
    for p in store.participants():
        why = validity(p, config)
        done = (
            ""
            if p["completed"] is None
            else time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(p["completed"]))
        )
        external = json.dumps(p["external"]) if p["external"] else ""
        writer.writerow(
            spreadsheet_row(
                [p["id"], external, p["completion_code"], done, int(not why), "; ".join(why)]
            )
        )
    return _write_atomic(buf.getvalue(), Path(path))


def _write_atomic(text: str, path: Path) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


# --- the interchange CSV ---------------------------------------------------------------------
def write_csv(rows: Iterable[Rating], path: str | os.PathLike) -> Path:
    """Write the interchange CSV atomically (a reader never sees half a file)."""
    path = Path(path)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow(spreadsheet_row(row.as_row()))
    return _write_atomic(buf.getvalue(), path)


def parse_rating(text: Any, where: str) -> int:
    """A rating 1..7 from a CSV cell; the error names the row and field."""
    try:
        value = float(str(text).strip())
    except ValueError:
        raise StudyError(f"{where}: rating {text!r} is not a number 1..7") from None
    if value != int(value) or not 1 <= value <= 7:
        raise StudyError(f"{where}: rating {text!r} is outside 1..7 (whole numbers only)")
    return int(value)


def read_csv(path: str | os.PathLike) -> list[Rating]:
    """Read and check an interchange CSV; errors name the row (1 = header) and the field."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no responses file at {path}")
    try:
        return _read_csv(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise StudyError(f"{path} is not a readable CSV file (UTF-8): {exc}") from None


def _read_csv(path: Path) -> list[Rating]:
    with path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise StudyError(
                f"{path}: missing column(s) {', '.join(missing)}; expected {','.join(COLUMNS)}"
            )
        rows, seen = [], {}
        for n, rec in enumerate(reader, start=2):
            where = f"{path} row {n}"
            for c in ("participant", "gait", "label"):
                if not (rec.get(c) or "").strip():
                    raise StudyError(f"{where}: empty {c}")
            valid = (rec["valid"] or "").strip()
            if valid not in ("0", "1"):
                raise StudyError(f"{where}: valid {rec['valid']!r} must be 1 or 0")
            key = (rec["participant"].strip(), rec["gait"].strip())
            if key in seen:
                raise StudyError(
                    f"{where}: participant {key[0]!r} rated gait {key[1]!r} again "
                    f"(first in row {seen[key]})"
                )
            seen[key] = n
            rows.append(
                Rating(
                    from_spreadsheet_cell(key[0]),
                    from_spreadsheet_cell(key[1]),
                    from_spreadsheet_cell(rec["label"].strip()),
                    parse_rating(rec["rating"], where),
                    from_spreadsheet_cell(rec["explanation"] or ""),
                    valid == "1",
                )
            )
    return rows
