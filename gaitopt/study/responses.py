"""Study answers: the SQLite store ``serve`` writes, the interchange CSV, and the hosted-survey importer.

Why SQLite, like the gait library: a study runs for days with people arriving at any time. Each
answer is one transaction in WAL mode with ``synchronous=FULL``, written when it is given, so a
crash or restart of the server loses nothing and a participant can resume where they stopped.
Answers are kept exactly as given (``value`` is the submitted JSON); validity is derived from
them, never stored in their place.

Validity (one rule for the served study and for imports): a participant's ratings are valid (1)
when they consented (if the study asks), passed the quiz, answered every attention check correctly
and answered every gait's page; otherwise every rating of theirs is invalid (0), with the reasons
listed by :func:`validity`.

The interchange CSV has one row per answer:
``participant,gait,label,rating,explanation,valid,design,rated,choice``. ``label`` is always the
gait's own label in the study. A ``rating`` study has one row per gait; ``all-labels`` one per gait
and label, ``rated`` naming the label rated; ``forced-choice`` one per gait, ``choice`` naming the
label chosen and ``rating`` empty. A file with only the first six columns (written before designs)
is a ``rating`` study. It is what ``serve`` writes out (``DIR/responses.csv``), what the importer
makes of a hosted survey's export, and what ``analyze`` reads.
Every CSV gaitopt writes goes through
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitopt.inputs import is_number_text

from .config import DESIGNS, StudyError, design, study_labels
from .consistency import check_rows

COLUMNS = (
    "participant", "gait", "label", "rating", "explanation", "valid", "design", "rated", "choice",
)  # fmt: skip
#: The columns every interchange CSV has (a file from before designs has only these).
REQUIRED = COLUMNS[:6]
KINDS = ("consent", "quiz", "rating", "check", "demographic")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    gait_order TEXT NOT NULL,
    completion_code TEXT NOT NULL,
    completed REAL,
    external TEXT NOT NULL DEFAULT '{}',
    label_order TEXT NOT NULL DEFAULT '[]'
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
    """One row of the interchange CSV: one answer about one gait (see the module docstring).

    ``rated`` is empty in a ``rating`` study (the label rated is the gait's own) and ``choice`` is
    set only in a ``forced-choice`` study, whose ``rating`` is None. ``line`` is the row number it
    was read from (0 when not read from a file), so later checks can name the row.
    """

    participant: str
    gait: str
    label: str
    rating: int | None
    explanation: str
    valid: bool
    design: str = "rating"
    rated: str = ""
    choice: str = ""
    line: int = field(default=0, compare=False, repr=False)

    @property
    def rated_label(self) -> str:
        """The label this rating is of."""
        return self.rated or self.label

    def as_row(self) -> list[str]:
        return [
            self.participant,
            self.gait,
            self.label,
            "" if self.rating is None else str(self.rating),
            self.explanation,
            str(int(self.valid)),
            self.design,
            self.rated,
            self.choice,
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
        # stores from before crowd ids, then label orders, were kept
        for name, default in (("external", "{}"), ("label_order", "[]")):
            if name not in columns:
                self._conn.execute(
                    f"ALTER TABLE participants ADD COLUMN {name} TEXT NOT NULL DEFAULT '{default}'"
                )

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> ResponseStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_participant(
        self,
        pid: str,
        order: list[str],
        code: str,
        external: dict[str, str] | None = None,
        label_order: list[str] | None = None,
    ) -> None:
        """A new participant; ``external``: the crowd platform's ids from the study link;
        ``label_order``: the order their pages list the labels in (all-labels, forced-choice)."""
        with self._lock:
            self._conn.execute(
                "INSERT INTO participants (id, created, gait_order, completion_code, external, "
                "label_order) VALUES (?, ?, ?, ?, ?, ?)",
                (
                    pid,
                    time.time(),
                    json.dumps(order),
                    code,
                    json.dumps(external or {}),
                    json.dumps(label_order or []),
                ),
            )

    def participant(self, pid: str) -> dict[str, Any] | None:
        """``{id, created, order, label_order, completion_code, completed, external, answers:
        {kind: {item: answer}}}`` or None."""
        with self._lock:
            row = self._conn.execute(
                "SELECT id, gait_order, completion_code, completed, external, label_order, "
                "created FROM participants WHERE id = ?",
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
            "label_order": json.loads(row[5]),
            "created": row[6],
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


def consented(answers: dict[str, Any]) -> bool | None:
    """True or False as the participant answered the consent page; None before they did."""
    given = answers.get("consent", {}).get("consent")
    return None if given is None else given["value"] is True


def validity(participant: dict[str, Any], config: dict[str, Any]) -> list[str]:
    """Why this participant's ratings are invalid (an empty list: valid)."""
    answers = participant["answers"]
    if config.get("consent") and not consented(answers):
        return ["did not consent"]  # nothing else was asked of them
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
        verb = "rated" if design(config) == "rating" else "answered"
        reasons.append(f"did not finish ({rated} of {len(config['gaits'])} gaits {verb})")
    return reasons


def page_rows(
    pid: str, gait: dict[str, Any], value: dict[str, Any], valid: bool, config: dict[str, Any]
) -> list[Rating]:
    """The interchange rows of one answer to a gait's page (its shape follows the design)."""
    kind, gid, label = design(config), str(gait["id"]), gait["label"]
    text = value.get("explanation") or ""
    if kind == "all-labels":
        return [
            Rating(pid, gid, label, value["ratings"][name], text, valid, kind, rated=name)
            for name in study_labels(config)
            if name in value["ratings"]
        ]
    if kind == "forced-choice":
        return [Rating(pid, gid, label, None, text, valid, kind, choice=value["choice"])]
    return [Rating(pid, gid, label, value["rating"], text, valid)]


def store_ratings(
    store: ResponseStore, config: dict[str, Any]
) -> tuple[list[Rating], dict[str, list[str]]]:
    """Every stored answer as interchange rows, and each participant's exclusion reasons."""
    gaits = {g["key"]: g for g in config["gaits"]}
    rows, reasons = [], {}
    for p in store.participants():
        why = validity(p, config)
        reasons[p["id"]] = why
        for key, answer in p["answers"].get("rating", {}).items():
            rows += page_rows(p["id"], gaits[key], answer["value"], not why, config)
    return rows, reasons


#: The per-participant table's own columns; each demographic question's ``id`` follows them.
PARTICIPANT_COLUMNS = (
    "participant", "external", "completion_code", "completed", "valid", "reasons", "started",
    "consent", "quiz_attempts", "answered", "gait_order", "label_order",
)  # fmt: skip


def _utc(stamp: float | None) -> str:
    return "" if stamp is None else time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(stamp))


def participant_table(
    store: ResponseStore, config: dict[str, Any]
) -> tuple[list[str], list[list[str]]]:
    """(header, rows): one row per participant who ever opened the study, with their crowd ids,
    completion code, validity and its reasons, consent, presentation order (gait ids and labels
    in the order shown) and demographic answers. Its ``valid`` column is the rule the analysis
    counts by, so the two always agree."""
    ids = {g["key"]: str(g["id"]) for g in config["gaits"]}
    questions = [d["id"] for d in config.get("demographics") or []]
    header = [*PARTICIPANT_COLUMNS, *(q for q in questions if q not in PARTICIPANT_COLUMNS)]
    rows = []
    for p in store.participants():
        why, answers = validity(p, config), p["answers"]
        agreed = consented(answers)
        given = answers.get("demographic", {})
        rows.append(
            [
                p["id"],
                json.dumps(p["external"]) if p["external"] else "",
                p["completion_code"],
                _utc(p["completed"]),
                str(int(not why)),
                "; ".join(why),
                _utc(p["created"]),
                "" if agreed is None else str(int(agreed)),
                str(len(answers.get("quiz", {}))),
                str(len(answers.get("rating", {}))),
                " ".join(ids.get(k, k) for k in p["order"]),
                " ".join(p["label_order"]),
                *(str(given[q]["value"]) if q in given else "" for q in header[12:]),
            ]
        )
    return header, rows


def write_participants_csv(
    store: ResponseStore, config: dict[str, Any], path: str | os.PathLike
) -> Path:
    """One row per participant (:func:`participant_table`): what a researcher needs to approve
    or pay crowd workers, and to describe the sample."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header, rows = participant_table(store, config)
    writer.writerow(header)
    writer.writerows(spreadsheet_row(r) for r in rows)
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


def read_csv(path: str | os.PathLike, config: dict[str, Any] | None = None) -> list[Rating]:
    """Read and check an interchange CSV; errors name the row (1 = header) and the field.

    With ``config`` (its study's), the rows must also be of that study: its design, its gaits and
    their labels (see :func:`gaitopt.study.consistency.check_rows`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no responses file at {path}")
    try:
        rows = _read_csv(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise StudyError(f"{path} is not a readable CSV file (UTF-8): {exc}") from None
    check_rows(rows, config, where=str(path))
    return rows


def _read_csv(path: Path) -> list[Rating]:
    with path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
        if missing:
            raise StudyError(
                f"{path}: missing column(s) {', '.join(missing)}; expected {','.join(COLUMNS)}"
            )
        return [_row(rec, f"{path} row {n}", n) for n, rec in enumerate(reader, start=2)]


def _row(rec: dict[str, str | None], where: str, line: int) -> Rating:
    """One CSV record as a :class:`Rating`, checked on its own (checks across rows follow)."""
    cell = {c: from_spreadsheet_cell((rec.get(c) or "").strip()) for c in COLUMNS}
    for c in ("participant", "gait", "label"):
        if not cell[c]:
            raise StudyError(f"{where}: empty {c}")
    if cell["valid"] not in ("0", "1"):
        raise StudyError(f"{where}: valid {rec['valid']!r} must be 1 or 0")
    kind = cell["design"] or "rating"
    if kind not in DESIGNS:
        raise StudyError(f"{where}: design {kind!r} is not one of {', '.join(DESIGNS)}")
    rated, choice = cell["rated"], cell["choice"]
    if kind == "forced-choice":
        if not choice:
            raise StudyError(f"{where}: empty choice (a forced-choice row names the label chosen)")
        if cell["rating"] or rated:
            raise StudyError(f"{where}: a forced-choice row has a choice, not a rating")
        rating = None
    else:
        if choice:
            raise StudyError(f"{where}: a {kind} row has a rating, not a choice")
        if kind == "all-labels" and not rated:
            raise StudyError(f"{where}: empty rated (an all-labels row names the label rated)")
        if kind == "rating" and rated not in ("", cell["label"]):
            raise StudyError(f"{where}: rated {rated!r} in a rating study must be the gait's label")
        rated = rated if kind == "all-labels" else ""
        rating = parse_rating(rec.get("rating"), where)
    return Rating(
        cell["participant"], cell["gait"], cell["label"], rating,
        from_spreadsheet_cell(rec.get("explanation") or ""),
        cell["valid"] == "1", kind, rated, choice, line,
    )  # fmt: skip
