"""Damaged gait libraries: diagnosis and salvage (``gaitopt library check|repair``).

Why apart from the store: these read a file that may not open as a library at all (a truncated
file, foreign tables, random bytes), so they work on a read-only SQLite connection of their own and
never trust what the file says about itself; :class:`~gaitopt.library.store.Library` only opens
sound files. The diagnosis is a few true lines whatever the damage: a file that is not a library
at all is one problem, a truncation is said once with the sizes, SQLite's integrity messages are
cut short, and damaged stretches of the gaits table are listed as ranges found with bounded work
(see :func:`gaitopt.library.reading.scan_ids`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sqlite3
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from gaitopt.library.reading import (
    RowError,
    check_connection,
    connect_read_only,
    group_ids,
    read_row,
    scan_ids,
)
from gaitopt.library.store import FORMAT, SQLITE_HEADER, Library, LibraryError

#: Problem lines listed in full; the rest are counted.
MAX_LISTED = 25
#: SQLite's database header: its size, and where it keeps the page size and the page count.
HEADER_BYTES = 100


@dataclass
class Salvage:
    """What :func:`salvage` kept and lost."""

    copied: list[int] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def check_file(path: str | os.PathLike, deep: bool = True) -> list[str]:
    """The problems of a library file, opened read-only: an empty list for a sound file, a few
    lines otherwise (at most :data:`MAX_LISTED`); a file too damaged to open is one problem, not
    an exception (only a missing path raises)."""
    with _opened(_existing(path)) as (problems, conn):
        if conn is not None:
            problems += check_connection(conn, deep)
    return capped(problems)


def salvage(path: str | os.PathLike, out: str | os.PathLike) -> Salvage:
    """Copy every readable gait of the (damaged) library ``path`` into a new library ``out``.
    ``path`` is never written; ``out`` is made only if there is something to copy."""
    path, out = _existing(path), Path(out)
    if out.exists():
        raise LibraryError(f"{out} exists; repair writes a new file, give another name")
    result = Salvage()
    target = None
    with _opened(path) as (problems, conn):
        result.problems = problems
        try:
            if conn is not None:
                target = _copy_readable(conn, out, result)
        finally:
            if target is not None:
                target.close()
    result.problems = capped(result.problems)
    return result


def _copy_readable(conn: sqlite3.Connection, out: Path, result: Salvage) -> Library | None:
    """Every readable row of ``conn`` into ``out`` (made at the first one); the new library."""
    target = None
    ids, listing = scan_ids(conn)
    result.problems += listing
    failures = []
    for gait_id in ids:
        try:
            row = read_row(conn, gait_id)
        except RowError as exc:
            failures.append((gait_id, str(exc)))
            continue
        target = target or Library(out, create=True)
        _copy(row, target)
        result.copied.append(gait_id)
    result.problems += group_ids(failures, ids)
    return target


def repair(path: str | os.PathLike, out: str | os.PathLike) -> tuple[int, list[str]]:
    """:func:`salvage` as (gaits copied, problems of what was left behind)."""
    result = salvage(path, out)
    return len(result.copied), result.problems


def id_ranges(ids: list[int]) -> str:
    """``[1, 2, 3, 7, 9, 10]`` as ``"1-3, 7, 9-10"``."""
    runs: list[list[int]] = []
    for gait_id in sorted(ids):
        if runs and gait_id == runs[-1][1] + 1:
            runs[-1][1] = gait_id
        else:
            runs.append([gait_id, gait_id])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def capped(problems: list[str], limit: int = MAX_LISTED) -> list[str]:
    """At most ``limit`` lines: the first ones, then how many more there are."""
    if len(problems) <= limit:
        return problems
    return [*problems[: limit - 1], f"... and {len(problems) - limit + 1} more problems"]


# --- the file as it is ---------------------------------------------------------------------------
def _existing(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.is_file():
        raise LibraryError(f"no gait library at {path}")
    return path


@contextmanager
def _opened(path: Path) -> Iterator[tuple[list[str], sqlite3.Connection | None]]:
    """The problems seen before reading any gait, and a read-only connection (None when the file
    is not a gait library at all: then the problems say why, in one line).

    A truncated file is read through a copy whose header counts the pages that are there: SQLite
    refuses a file shorter than its header says, although the gaits in the part that is left
    are often whole."""
    problems, fatal, pages = _header(path)
    if fatal:
        yield problems, None
        return
    with contextlib.ExitStack() as stack:
        source = path
        if pages is not None:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="gaitopt-")))
            source = _with_page_count(path, folder, pages)
        try:
            conn = connect_read_only(source)
        except sqlite3.Error as exc:
            yield [*problems, f"{path}: SQLite cannot open it ({exc})"], None
            return
        stack.callback(conn.close)
        schema = _schema_problem(conn, path)
        yield ([*problems, schema], None) if schema is not None else (problems, conn)


def _with_page_count(path: Path, folder: Path, pages: int) -> Path:
    """A copy of the whole pages of ``path`` (and its WAL file) whose header says ``pages``."""
    copy = folder / "truncated.sqlite"
    with open(path, "rb") as src, open(copy, "wb") as dst:
        shutil.copyfileobj(src, dst)
        dst.truncate(pages * _page_size(path))
        dst.seek(28)
        dst.write(pages.to_bytes(4, "big"))
    wal = path.with_name(path.name + "-wal")
    if wal.is_file():
        shutil.copyfile(wal, copy.with_name(copy.name + "-wal"))
    return copy


def _page_size(path: Path) -> int:
    with open(path, "rb") as fh:
        fh.seek(16)
        size = int.from_bytes(fh.read(2), "big")
    return 65536 if size == 1 else size


def _header(path: Path) -> tuple[list[str], bool, int | None]:
    """What SQLite's 100-byte header says against the file's size: (problems, fatal, the whole
    pages there are if the file is truncated)."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(HEADER_BYTES)
    if size == 0:
        return [f"{path} is empty (0 bytes), not a gait library"], True, None
    if head[: len(SQLITE_HEADER)] != SQLITE_HEADER:  # never echo the bytes: they may be secret
        return [f"{path} is not an SQLite database (bad header)"], True, None
    if len(head) < HEADER_BYTES:
        return [f"{path} is truncated: {size} bytes, less than SQLite's header"], True, None
    page_size = _page_size(path)
    pages = int.from_bytes(head[28:32], "big")
    counted = head[24:28] == head[92:96]  # the page count is valid (SQLite >= 3.7.0 wrote it)
    if counted and pages and size < pages * page_size:
        there = size // page_size
        problem = (
            f"{path} is truncated: its header says {pages} pages of {page_size} bytes "
            f"({pages * page_size} bytes) but the file has {size} bytes; the gaits that were "
            "in the missing part are lost"
        )
        return [problem], there == 0, there
    return [], False, None


def _schema_problem(conn: sqlite3.Connection, path: Path) -> str | None:
    """Why the file is not a gait library (None if it is one, damaged or not)."""
    try:
        tables = {n for (n,) in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    except sqlite3.DatabaseError as exc:
        return (
            f"{path}: SQLite cannot read its schema ({exc}); the first page is damaged, so no "
            "gait can be found in it"
        )
    if "gaitopt_library" not in tables or "gaits" not in tables:
        found = ", ".join(sorted(tables)) or "none"
        return f"{path} is an SQLite database but not a gait library (its tables: {found})"
    try:
        marker = dict(conn.execute("SELECT key, value FROM gaitopt_library"))
    except (sqlite3.DatabaseError, ValueError) as exc:
        return f"{path}: its gaitopt_library marker cannot be read ({exc})"
    if marker.get("format") != FORMAT:
        return f"{path}: its marker says format {str(marker.get('format'))[:40]!r}, not {FORMAT!r}"
    return None


def _copy(row: dict, target: Library) -> None:
    """One row into the new library as it was, its derived values (numbers in columns the new
    file lacks, e.g. style descriptors) as new columns."""
    have = {r[1] for r in target._connection().execute("PRAGMA table_info(gaits)")}
    row = {k: v for k, v in row.items() if k != "id"}
    derived = [
        k
        for k, v in row.items()
        if k not in have and k.isidentifier() and isinstance(v, float | int | type(None))
    ]
    with target._transaction() as conn:
        target._add_derived_columns(conn, derived)
        row = {k: v for k, v in row.items() if k in have or k in target._derived}
        conn.execute(
            f"INSERT OR IGNORE INTO gaits ({', '.join(row)}) VALUES ({', '.join('?' * len(row))})",
            tuple(row.values()),
        )
