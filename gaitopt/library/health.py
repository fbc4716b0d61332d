"""Damaged gait libraries: diagnosis and salvage (``gaitopt library check|repair``).

Why apart from the store: these read a file that may not open as a library at all (a truncated
file, foreign tables, random bytes), so they work on a read-only SQLite connection of their own and
never trust what the file says about itself; :class:`~gaitopt.library.store.Library` only opens
sound files.
"""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

from gaitopt.library.store import (
    SQLITE_HEADER,
    Library,
    LibraryError,
    _read_row,
    _readable_ids,
    check_connection,
)


def check_file(path: str | os.PathLike, deep: bool = True) -> list[str]:
    """The problems of a library file, opened read-only; a file too damaged to open is one
    problem, not an exception (only a missing path raises)."""
    path = Path(path)
    if not path.is_file():
        raise LibraryError(f"no gait library at {path}")
    try:
        conn = _read_only(path)
    except sqlite3.Error as exc:
        return [f"cannot open {path}: {exc}"]
    try:
        with open(path, "rb") as fh:
            if fh.read(len(SQLITE_HEADER)) != SQLITE_HEADER:
                return [f"{path} is not an SQLite database (bad header)"]
        return check_connection(conn, path, deep)
    finally:
        conn.close()


def repair(path: str | os.PathLike, out: str | os.PathLike) -> tuple[int, list[str]]:
    """Copy every readable gait of the (damaged) library ``path`` into a new library ``out``;
    returns (gaits copied, problems of the gaits left behind). ``path`` is never written."""
    path, out = Path(path), Path(out)
    if out.exists():
        raise LibraryError(f"{out} exists; repair writes a new file, give another name")
    if not path.is_file():
        raise LibraryError(f"no gait library at {path}")
    try:
        conn = _read_only(path)
    except sqlite3.Error as exc:
        raise LibraryError(f"cannot open {path} at all ({exc}); nothing to salvage") from None
    copied, problems = 0, []
    try:
        ids, problems = _readable_ids(conn)
        with Library(out, create=True) as target:
            have = {row[1] for row in target._connection().execute("PRAGMA table_info(gaits)")}
            for gait_id in ids:
                try:
                    row = _read_row(conn, gait_id)
                except Exception as exc:
                    problems.append(f"gait {gait_id}: {exc}")
                    continue
                row = {k: v for k, v in row.items() if k in have and k != "id"}
                with target._transaction() as tconn:
                    tconn.execute(
                        f"INSERT OR IGNORE INTO gaits ({', '.join(row)}) "
                        f"VALUES ({', '.join('?' * len(row))})",
                        tuple(row.values()),
                    )
                copied += 1
    finally:
        conn.close()
    return copied, problems


def _read_only(path: Path) -> sqlite3.Connection:
    return sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
