"""Reading a library file that may be damaged or read-only: opening it, listing its gaits with
bounded work, and decoding each row with a reason when it cannot be read.

Why apart from the store: the store's readers (queries, sweeps, the studio) and the health check
(``gaitopt library check|repair``) must agree on what a readable row is, and neither may trust
what a damaged file says about itself. A file can claim a sequence of 10^12 gaits or hold a table
whose pages are random bytes, so ids are found by seeking through the table's b-tree (a few dozen
probes per damaged stretch), never by counting up to a number the file holds, and every scan has
a time budget.
"""

from __future__ import annotations

import json
import sqlite3
import tempfile
import time
from pathlib import Path
from typing import Any

from gaitopt.results.gait import Gait, GaitSpec

#: SQLite's ids (the table's rowid) are signed 64-bit integers.
MIN_ID, MAX_ID = -(2**63), 2**63 - 1
#: Seconds a scan of a damaged table's ids may take before it reports where it stopped.
SCAN_SECONDS = 20.0


class RowError(ValueError):
    """A stored gait that cannot be read; the message says which part and why."""


# --- opening -----------------------------------------------------------------------------------
def connect_read_only(path: Path, timeout: float = 5.0) -> sqlite3.Connection:
    """A connection that can never write ``path``.

    Why the fallback: a library is in WAL mode, and SQLite reads a WAL file through a
    shared-memory index (``FILE-shm``) it must be able to create. In a directory or on a mount this
    process cannot write, that fails with "unable to open database file"; nobody can be writing
    such a file, so it is then read as immutable."""
    uri = Path(path).resolve().as_uri()
    conn = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=timeout, isolation_level=None)
    try:
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return conn
    except sqlite3.DatabaseError as exc:
        if "unable to open" not in str(exc):
            return conn  # damage: the caller finds and reports it
        conn.close()
    return sqlite3.connect(
        f"{uri}?mode=ro&immutable=1", uri=True, timeout=timeout, isolation_level=None
    )


# --- one row -----------------------------------------------------------------------------------
def gait_to_bytes(gait: Gait) -> bytes:
    """The exact bytes :meth:`Gait.save` writes (one file format for files and libraries)."""
    with tempfile.TemporaryDirectory(prefix="gaitopt-") as tmp:
        return gait.save(Path(tmp) / "gait.npz").read_bytes()


def gait_from_bytes(blob: bytes) -> Gait:
    """A gait from :func:`gait_to_bytes` output, checked as :meth:`Gait.load` checks files."""
    with tempfile.TemporaryDirectory(prefix="gaitopt-") as tmp:
        path = Path(tmp) / "gait.npz"
        path.write_bytes(blob)
        return Gait.load(path)


def decode_entry(spec: Any, summary: Any) -> tuple[GaitSpec, dict[str, Any]]:
    """A row's spec and summary, or :class:`RowError` saying which is unreadable."""
    try:
        decoded = GaitSpec.from_dict(json.loads(spec))
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise RowError(f"its spec is not a readable gait spec ({_short(exc)})") from None
    try:
        values = json.loads(summary)
    except (TypeError, ValueError) as exc:
        raise RowError(f"its summary is not JSON ({_short(exc)})") from None
    if not isinstance(values, dict):
        raise RowError("its summary is not a JSON object")
    return decoded, values


def read_row(conn: sqlite3.Connection, gait_id: int) -> dict[str, Any]:
    """One gait's row with every part checked (spec, summary, trajectories as a gait file);
    :class:`RowError` naming the part otherwise."""
    try:
        cursor = conn.execute("SELECT * FROM gaits WHERE id = ?", (gait_id,))
        names = [d[0] for d in cursor.description]
        values = cursor.fetchone()
    except sqlite3.DatabaseError as exc:
        raise RowError(f"unreadable row ({exc})") from None
    if values is None:
        raise RowError("row vanished")
    row = dict(zip(names, values, strict=True))
    decode_entry(row.get("spec"), row.get("summary"))
    try:
        gait_from_bytes(bytes(row["trajectories"]))
    except (TypeError, ValueError, KeyError) as exc:
        raise RowError(f"its trajectories are not a gait file ({_short(exc)})") from None
    return row


def _short(exc: Exception, limit: int = 120) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --- listing ids -------------------------------------------------------------------------------
def scan_ids(
    conn: sqlite3.Connection, seconds: float = SCAN_SECONDS
) -> tuple[list[int], list[str]]:
    """The ids of the gaits table that can be listed, and one problem per damaged stretch.

    The table is read in id order; where a page cannot be read, the next readable id is found by
    seeking at growing distances past the damage (then bisecting back), so the work is a few dozen
    seeks per damaged stretch, whatever range of ids the file claims."""
    deadline = time.monotonic() + seconds
    ids: list[int] = []
    problems: list[str] = []
    low = MIN_ID
    while True:
        try:
            cursor = conn.execute(
                "SELECT id FROM gaits NOT INDEXED WHERE id >= ? ORDER BY id", (low,)
            )
            for (gait_id,) in cursor:
                ids.append(int(gait_id))
                low = int(gait_id) + 1
                if time.monotonic() > deadline:
                    problems.append(f"stopped listing the gaits after id {gait_id} (time budget)")
                    return ids, problems
            return ids, problems
        except sqlite3.DatabaseError as exc:
            after = _next_readable(conn, low, deadline)
            problems.append(_stretch(low, after, f"unreadable pages ({exc})"))
            if after is None:
                if time.monotonic() >= deadline:
                    problems.append("stopped looking for readable gaits (time budget)")
                return ids, problems
            low = after


def _stretch(low: int, after: int | None, why: str) -> str:
    """The ids from ``low`` up to ``after`` (exclusive; None: the end) in words."""
    if low == MIN_ID:
        return f"the gaits table: {why}" if after is None else f"gaits below id {after}: {why}"
    if after is None:
        return f"gaits after id {low - 1}: {why}"
    return f"gaits {low}-{after - 1}: {why}" if after - 1 > low else f"gait {low}: {why}"


def _next_readable(conn: sqlite3.Connection, low: int, deadline: float) -> int | None:
    """The smallest id > ``low`` from which the table reads again (None: nothing readable
    after ``low``)."""

    def probe(at: int) -> int | None | bool:
        """The first id >= at, None if there is none, False if that part is unreadable."""
        try:
            row = conn.execute(
                "SELECT id FROM gaits NOT INDEXED WHERE id >= ? ORDER BY id LIMIT 1", (at,)
            ).fetchone()
        except sqlite3.DatabaseError:
            return False
        return None if row is None else int(row[0])

    bad, gap = low, 1
    while low + gap <= MAX_ID and time.monotonic() < deadline:
        found = probe(low + gap)
        if found is not False:
            good = low + gap
            while good - bad > 1 and time.monotonic() < deadline:  # back towards the damage
                middle = (bad + good) // 2
                if (earlier := probe(middle)) is False:
                    bad = middle
                else:
                    good, found = middle, earlier
            return found
        bad, gap = low + gap, gap * 2
    return None


# --- checking ----------------------------------------------------------------------------------
#: SQLite integrity-check messages listed in full (one damaged page gives many alike).
INTEGRITY_LINES = 3
#: Messages asked of SQLite's integrity check (it stops there).
INTEGRITY_MAX = 100


def check_connection(conn: sqlite3.Connection, deep: bool = True) -> list[str]:
    """The problems of the library behind ``conn``: SQLite's integrity check (in brief), then
    (``deep``) every gait read back as a reader would, damaged stretches and rows grouped."""
    problems = integrity(conn)
    if deep:
        ids, listing = scan_ids(conn)
        problems += listing + row_problems(conn, ids)
    return problems


def integrity(conn: sqlite3.Connection) -> list[str]:
    """SQLite's integrity check, its first few messages and how many more there are."""
    try:
        rows = [str(r[0]) for r in conn.execute(f"PRAGMA integrity_check({INTEGRITY_MAX})")]
    except sqlite3.DatabaseError as exc:
        return [f"SQLite's integrity check cannot run: {exc}"]
    if rows == ["ok"]:
        return []
    out = [f"integrity: {r}" for r in rows[:INTEGRITY_LINES]]
    if len(rows) > INTEGRITY_LINES:
        more = len(rows) - INTEGRITY_LINES
        plus = " or more" if len(rows) >= INTEGRITY_MAX else ""
        out.append(f"integrity: {more}{plus} further messages of SQLite's integrity check")
    return out


def row_problems(conn: sqlite3.Connection, ids: list[int]) -> list[str]:
    """Each listed gait read back (:func:`read_row`); neighbours with one reason are one line."""
    failures = []
    for gait_id in ids:
        try:
            read_row(conn, gait_id)
        except RowError as exc:
            failures.append((gait_id, str(exc)))
    return group_ids(failures, ids)


def group_ids(failures: list[tuple[int, str]], ids: list[int]) -> list[str]:
    """``gait 3: why`` lines, runs of neighbouring ids (in ``ids``) with one reason merged into
    ``gaits 3-9: why``."""
    position = {gait_id: k for k, gait_id in enumerate(ids)}
    runs: list[list] = []  # [first, last, why]
    for gait_id, why in failures:
        last = runs[-1] if runs else None
        if last and last[2] == why and position.get(gait_id) == position.get(last[1], -2) + 1:
            last[1] = gait_id
        else:
            runs.append([gait_id, gait_id, why])
    return [f"gait {a}: {why}" if a == b else f"gaits {a}-{b}: {why}" for a, b, why in runs]
