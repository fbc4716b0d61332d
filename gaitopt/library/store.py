"""A gait library: one file holding many gaits, safe to grow from crashing or parallel sweeps.

Why SQLite: a sweep over a grid of specs runs for hours, is killed, restarted, and is often run as
several processes at once. A library file is an SQLite database (stdlib ``sqlite3``) in WAL mode with
``synchronous=FULL``: every :meth:`Library.add` is one transaction, so a process killed at any moment
(even ``kill -9``, or a power cut) leaves every committed gait in place and the file consistent, and
concurrent writers simply wait for each other (busy timeout) while readers never block.

Layout: table ``gaitopt_library`` is the marker (``format`` = ``gaitopt.library.store``, ``version``);
table ``gaits`` has one row per gait with

- ``point`` — which grid point it is: the canonical JSON of its :class:`GaitSpec` (sorted keys,
  floats as floats, zero-weight cost terms dropped), see :func:`point_key`;
- ``branch`` — which local optimum of that point (several distinct optima of one spec are distinct
  gaits of the same point); ``(point, branch)`` is unique, so re-adding a gait is a no-op;
- the spec's fields as columns (``robot``, ``robot_parameters`` and ``cost_weights`` as JSON,
  ``scheme``, ``intervals``, ``step_length``, ``cost_name``, ...), the results (``success``,
  ``status``, ``objective`` = the solver's cost value, ``iterations``, ...), one column per metric of
  :mod:`gaitopt.results.metrics`, the full spec and summary as JSON, and ``trajectories``: the bytes of the
  gait's own ``.gait.npz`` file (:meth:`Gait.save`), loaded only when asked for.

A turning stride (:mod:`gaitopt.solving.stride`) is stored as its two steps, each an ordinary gait with
the stride's ``turning`` in its spec, column ``stride_step`` "A" or "B" and a link to its partner
in ``verification["stride"]`` (:meth:`Library.add_stride`, :meth:`Library.stride`).

Failed solves are stored too (``success`` = 0), so a resumed sweep does not retry them; filter with
``success=True``. Reading a library imports neither CasADi nor the solver (metrics are computed
when a gait is added, with numeric Pinocchio). Keep the file on a local disk: SQLite's WAL mode
does not work over network file systems. Copy an open library with :meth:`Library.backup`, not by
copying the file (recent commits may still be in its ``-wal`` side file).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitopt.library.reading import (
    MAX_ID,
    MIN_ID,
    RowError,
    check_connection,
    connect_read_only,
    decode_entry,
    gait_from_bytes,
    gait_to_bytes,
)
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.results.metrics import METRICS

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from gaitopt.model.robot import Robot
    from gaitopt.results.stride import Stride

FORMAT = "gaitopt.library.store"
VERSION = 1
SQLITE_HEADER = b"SQLite format 3\x00"
#: Seconds a writer waits for another process's transaction before giving up.
BUSY_TIMEOUT = 60.0

KEY_COLUMNS = {"id": "INTEGER", "point": "TEXT", "branch": "INTEGER"}
SPEC_COLUMNS = {
    "robot": "TEXT",
    "robot_parameters": "TEXT",
    "scheme": "TEXT",
    "intervals": "INTEGER",
    "degree": "INTEGER",
    "step_length": "REAL",
    "cost_name": "TEXT",
    "cost_weights": "TEXT",
    "friction": "REAL",
    "torque_limit": "REAL",
    "step_time_min": "REAL",
    "step_time_max": "REAL",
    "impact_validity": "INTEGER",
    "swing_clearance": "INTEGER",
    # every gait made before turning walked straight: an old library's rows read as 0
    "turning": "REAL DEFAULT 0.0",
    # filled from each row's stored spec when a library from before this column opens
    "step_width": "REAL DEFAULT 0.0",
}
#: Columns added after libraries were made, backfilled from the stored spec (JSON) on opening.
_FROM_SPEC = ("step_width",)
RESULT_COLUMNS = {
    "success": "INTEGER",
    "status": "TEXT",
    "objective": "REAL",
    "iterations": "INTEGER",
    "solve_seconds": "REAL",
    "max_state_error": "REAL",
    "periodicity_error": "REAL",
    "max_violation": "REAL",
    "impact_valid": "INTEGER",
    "verified": "INTEGER",
    "tolerance": "REAL",
    "added": "REAL",
    # "A" / "B" for the two steps of a turning stride (Library.add_stride), else NULL
    "stride_step": "TEXT",
}
METRIC_COLUMNS = {name: "REAL" for name in METRICS}
#: The columns every library has that a query may filter or sort on (JSON and blob columns
#: excepted); a library also has a REAL column per derived value its writers stored (see
#: :class:`Library`'s ``derive``).
SCALAR_COLUMNS = {
    **KEY_COLUMNS,
    **SPEC_COLUMNS,
    **RESULT_COLUMNS,
    **METRIC_COLUMNS,
}
#: Columns that are not derived values.
_FIXED_COLUMNS = {*SCALAR_COLUMNS, "spec", "summary", "trajectories"}
#: Friendlier filter names: ``cost="effort"`` means the cost's name, not its value.
ALIASES = {"cost": "cost_name"}
_JSON_COLUMNS = ("robot_parameters", "cost_weights")
_BOOL_COLUMNS = ("success", "impact_validity", "swing_clearance", "impact_valid", "verified")
_ENTRY_COLUMNS = ("id", "point", "branch", "spec", "summary", *METRICS)
#: A function a writer gives :class:`Library` to store more numbers per gait: (gait, robot) ->
#: {column: value}, e.g. :func:`gaitopt.styles.descriptors.gait_descriptors`.
Derive = Callable[[Gait, "Robot"], dict[str, float]]


class LibraryError(ValueError):
    """A file that is not a usable gait library, or a request it cannot answer; the message says
    which file and what is wrong."""


class DamagedGaitWarning(UserWarning):
    """A stored gait a reader skipped because its row cannot be read (the message names the file
    and the id; ``gaitopt library check`` lists every such row)."""


# --- keys and serialisation ------------------------------------------------------------------
def point_key(spec: GaitSpec | str) -> str:
    """The grid point of ``spec``: canonical JSON, equal for specs that pose the same problem."""
    if isinstance(spec, str):
        return spec
    d = spec.to_dict()
    d["cost"] = {k: w for k, w in _float_dict(d["cost"]).items() if w}
    d["robot_parameters"] = _float_dict(d["robot_parameters"])
    for name in ("step_length", "friction", "torque_limit"):
        d[name] = float(d[name])
    d["step_time"] = [float(x) for x in d["step_time"]]
    return _canonical_json(d)


def _float_dict(d: dict[str, Any]) -> dict[str, float]:
    """Numbers as floats, so that ``{"leg_mass": 5}`` and ``{"leg_mass": 5.0}`` are one key."""
    return {str(k): float(v) for k, v in d.items()}


def _canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_plain)


def _plain(value: Any) -> Any:
    """numpy values as JSON values (for summaries and verification reports)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


# --- records ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class LibraryEntry:
    """One stored gait without its trajectories: spec, summary and metrics; :meth:`gait` loads it."""

    id: int
    point: str
    branch: int
    spec: GaitSpec
    summary: dict[str, Any]
    metrics: dict[str, float]
    _library: Library = field(repr=False, compare=False)
    #: The derived values its writer stored (NaN where it stored none): the style descriptors
    #: of :mod:`gaitopt.styles.descriptors` when a sweep wrote the library.
    descriptors: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.summary.get("success"))

    @property
    def verified(self) -> bool:
        """Whether the stored gait met its tolerance (False for a library written before
        verification, whose gaits were never checked)."""
        return bool(self.summary.get("verified"))

    @property
    def cost(self) -> float:
        """The solver's objective value."""
        return float(self.summary.get("cost", math.nan))

    def gait(self) -> Gait:
        """The full gait (trajectories included), read from the library now."""
        return self._library.load_gait(self.id)

    def stride(self) -> Stride:
        """The turning stride this gait is a step of (see :meth:`Library.stride`)."""
        return self._library.stride(self.id)


# --- the library -----------------------------------------------------------------------------
class Library:
    """A gait library file (see the module docstring). Use as a context manager, or :meth:`close`.

    ``create=False`` (the default) opens an existing library and fails on a missing file, so a
    mistyped path is an error rather than a new, empty library.

    ``readonly``: open the file so that it is never written (queries, views, the studio).
    By default a library is opened read-only exactly when this process cannot write its file or
    its directory (a read-only directory or mount, another user's file); writes then fail at
    once saying "read-only". Why: a WAL library needs a writable directory for its side files,
    so a read-write open of such a file would fail although it can be read.

    ``derive``: a function of (gait, robot) whose numbers are stored with each gait added, one
    REAL column each (created on first use), and read back as :attr:`LibraryEntry.descriptors`.
    Why the writer gives it: what is derived (style descriptors) belongs to layers above the
    store, which stores and queries and knows no solver or style; sweeps pass
    :func:`gaitopt.styles.descriptors.gait_descriptors`. It never fails an add (readers
    recompute what is missing from the trajectories).

    A row that cannot be read (a spec or summary that is not JSON) never stops a reader:
    :meth:`query` skips it, records it in :attr:`damaged` ({id: reason}) and warns once with a
    :class:`DamagedGaitWarning` naming the file and the id.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        create: bool = False,
        timeout: float = BUSY_TIMEOUT,
        derive: Derive | None = None,
        readonly: bool | None = None,
    ):
        self.path = Path(path)
        self.derive = derive
        self._robots: dict[str, Robot] = {}
        self._derived: tuple[str, ...] = ()
        #: The rows readers skipped so far, {id: why it cannot be read}.
        self.damaged: dict[int, str] = {}
        _check_file(self.path, create)
        self.readonly = _cannot_write(self.path) if readonly is None else bool(readonly)
        if self.readonly and not self.path.exists():
            raise LibraryError(f"no gait library at {self.path} (a read-only open creates none)")
        try:
            self._conn: sqlite3.Connection | None = (
                connect_read_only(self.path, timeout)
                if self.readonly
                else sqlite3.connect(str(self.path), timeout=timeout, isolation_level=None)
            )
        except sqlite3.Error as exc:
            raise LibraryError(f"cannot open gait library {self.path}: {exc}") from exc
        try:
            self._prepare_waiting(create, timeout)
        except BaseException:
            self.close()
            raise

    def _prepare_waiting(self, create: bool, timeout: float) -> None:
        """:meth:`_prepare`, retried while another process holds the file (switching a new file
        to WAL fails with "database is locked" at once instead of waiting for the busy timeout)."""
        deadline = time.monotonic() + timeout
        delay = 0.01
        while True:
            try:
                return self._prepare(create)
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) or time.monotonic() + delay > deadline:
                    raise LibraryError(f"cannot open gait library {self.path}: {exc}") from exc
            except sqlite3.DatabaseError as exc:  # damaged: `gaitopt library check|repair`
                raise LibraryError(
                    f"gait library {self.path} is damaged ({exc}); see `gaitopt library check`"
                ) from None
            time.sleep(delay)
            delay = min(2 * delay, 0.5)

    # --- opening -----------------------------------------------------------------------------
    def _prepare(self, create: bool) -> None:
        """Check the marker (or make a new library), then switch on WAL and full sync (a
        read-only library is only checked)."""
        tables = self._tables()
        if "gaitopt_library" not in tables:
            if tables:
                raise LibraryError(
                    f"{self.path} is an SQLite database but not a gait library: it has no "
                    f"gaitopt_library marker table (its tables: {', '.join(sorted(tables))})"
                )
            if not create or self.readonly:
                raise LibraryError(
                    f"{self.path} is an empty SQLite database, not a gait library "
                    "(open it with create=True to make it one)"
                )
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._create_schema()
        self._check_marker()
        if self.readonly:
            self._view_missing_columns()
            return
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")  # a commit survives even a power cut
        self._add_missing_columns()

    def _tables(self) -> set[str]:
        try:
            rows = self._conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
            return {name for (name,) in rows}
        except sqlite3.DatabaseError as exc:
            raise LibraryError(f"{self.path} is not a readable SQLite database ({exc})") from exc

    def _create_schema(self) -> None:
        columns = {**SPEC_COLUMNS, **RESULT_COLUMNS, **METRIC_COLUMNS}
        declared = ",\n  ".join(f"{name} {kind}" for name, kind in columns.items())
        with self._transaction() as conn:
            conn.execute(
                "CREATE TABLE IF NOT EXISTS gaitopt_library (key TEXT PRIMARY KEY, value TEXT)"
            )
            conn.execute(
                "CREATE TABLE IF NOT EXISTS gaits (\n  id INTEGER PRIMARY KEY AUTOINCREMENT,\n"
                "  point TEXT NOT NULL,\n  branch INTEGER NOT NULL DEFAULT 0,\n"
                f"  {declared},\n  spec TEXT NOT NULL,\n  summary TEXT NOT NULL,\n"
                "  trajectories BLOB NOT NULL,\n  UNIQUE (point, branch)\n)"
            )
            conn.execute(
                "CREATE INDEX IF NOT EXISTS gaits_sweep ON gaits (robot, cost_name, step_length)"
            )
            marker = {"format": FORMAT, "version": str(VERSION), "created": str(time.time())}
            conn.executemany(
                "INSERT OR IGNORE INTO gaitopt_library (key, value) VALUES (?, ?)", marker.items()
            )

    def _check_marker(self) -> None:
        try:
            marker = dict(self._conn.execute("SELECT key, value FROM gaitopt_library"))
        except sqlite3.DatabaseError as exc:
            raise LibraryError(f"{self.path}: unreadable gaitopt_library marker ({exc})") from exc
        if marker.get("format") != FORMAT:
            raise LibraryError(
                f"{self.path}: marker says format {marker.get('format')!r}, expected {FORMAT!r}"
            )
        try:
            version = int(marker.get("version", ""))
        except ValueError:
            raise LibraryError(
                f"{self.path}: bad library version {marker.get('version')!r}"
            ) from None
        if version > VERSION:
            raise LibraryError(
                f"{self.path} is a version {version} gait library, written by a newer gaitopt; "
                f"this one reads up to version {VERSION}"
            )
        if "gaits" not in self._tables():
            raise LibraryError(f"{self.path}: gait library without its gaits table")

    def _columns(self) -> list[tuple[str, str]]:
        """The gaits table's (column, declared type)."""
        return [(row[1], row[2]) for row in self._connection().execute("PRAGMA table_info(gaits)")]

    def _read_derived(self) -> None:
        """The derived columns this file has: every REAL column that is not a fixed one."""
        self._derived = tuple(
            n for n, kind in self._columns() if n not in _FIXED_COLUMNS and kind.upper() == "REAL"
        )

    def _add_missing_columns(self) -> None:
        """Metrics added to gaitopt after a library was made become new (empty) columns."""
        have = {name for name, _ in self._columns()}
        missing = [name for name in SCALAR_COLUMNS if name not in have]
        if missing:
            with self._transaction() as conn:
                for name in missing:
                    conn.execute(f"ALTER TABLE gaits ADD COLUMN {name} {SCALAR_COLUMNS[name]}")
                    if name in _FROM_SPEC:  # what each row's spec says, not the default
                        conn.execute(f"UPDATE gaits SET {name} = {_from_spec(name, name)}")
        self._read_derived()

    def _view_missing_columns(self) -> None:
        """A read-only library from before some columns existed: a temporary view of its table
        adds them (as :meth:`_add_missing_columns` would, without writing the file)."""
        have = {name for name, _ in self._columns()}
        missing = [name for name in SCALAR_COLUMNS if name not in have]
        if missing:
            extra = ", ".join(f"{_missing_value(name)} AS {name}" for name in missing)
            self._connection().execute(
                f"CREATE TEMP VIEW gaits AS SELECT *, {extra} FROM main.gaits"
            )
        self._read_derived()

    def _add_derived_columns(self, conn: sqlite3.Connection, names: list[str]) -> None:
        """New derived columns, inside the caller's write transaction (another process may have
        added them meanwhile, so the table is read again first)."""
        self._read_derived()
        for name in dict.fromkeys(names):  # once each, in order
            if name in self._derived:
                continue
            if not name.isidentifier() or name in _FIXED_COLUMNS:
                raise LibraryError(f"derived value {name!r} cannot be a library column")
            conn.execute(f"ALTER TABLE gaits ADD COLUMN {name} REAL")
        self._read_derived()

    # --- plumbing ----------------------------------------------------------------------------
    def _connection(self) -> sqlite3.Connection:
        if self._conn is None:
            raise LibraryError(f"gait library {self.path} is closed")
        return self._conn

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction; BEGIN IMMEDIATE takes the write lock up front (waiting for other
        writers), so two processes never deadlock upgrading a read to a write."""
        conn = self._connection()
        if self.readonly:
            raise LibraryError(
                f"gait library {self.path} is read-only here (opened read-only, or its file or "
                "directory cannot be written); nothing can be stored in it"
            )
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Library:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._conn is None else f"{len(self)} gaits"
        return f"Library({str(self.path)!r}, {state})"

    # --- writing -----------------------------------------------------------------------------
    def add(
        self,
        gait: Gait,
        robot: Robot | None = None,
        branch: int = 0,
        *,
        replace: bool = False,
        point: GaitSpec | str | None = None,
    ) -> int:
        """Store ``gait`` as branch ``branch`` of its point, in its own transaction; its id.

        Re-adding a (point, branch) already stored changes nothing and returns the stored id, unless
        ``replace`` (then the old row is deleted and the new one gets a new id). ``robot`` is only
        needed for the metrics; by default it is loaded from the spec (and cached). ``point`` files
        the gait under another grid point than its own spec's, e.g. a gait whose mesh a sweep
        refined stays at the point it was asked for.
        """
        key = point_key(gait.spec if point is None else point)
        if not replace and (existing := self._id_of(key, branch)) is not None:
            return existing
        row = self._row(gait, robot, key, int(branch))
        names = ", ".join(row)
        marks = ", ".join("?" * len(row))
        with self._transaction() as conn:
            self._add_derived_columns(conn, [k for k in row if k not in _FIXED_COLUMNS])
            if replace:
                conn.execute("DELETE FROM gaits WHERE point = ? AND branch = ?", (key, branch))
            conn.execute(
                f"INSERT OR IGNORE INTO gaits ({names}) VALUES ({marks})", tuple(row.values())
            )
            return self._id_of(key, branch)

    def add_stride(
        self,
        stride: Stride,
        robot: Robot | None = None,
        branch: int = 0,
        *,
        replace: bool = False,
        point: GaitSpec | str | None = None,
    ) -> tuple[int, int]:
        """Store both steps of a turning stride (:class:`gaitopt.results.stride.Stride`) in one
        transaction, as branch ``branch``; their ids (A, B).

        Step A is filed under the stride's point (``point``, by default its spec's key: the
        spec carries the turning), step B under :func:`stride_partner_point` of it, so a point
        counts a stride once. Each step's ``verification["stride"]`` records its label, its
        partner's (point, branch) and the stride's own verification (link errors, heading
        change, verified: both steps and their links); :meth:`stride` reads the stride back."""
        key_a = point_key(stride.steps[0].spec if point is None else point)
        keys = (key_a, stride_partner_point(key_a))
        ids = [self._id_of(k, branch) for k in keys]
        if not replace and None not in ids:
            return ids[0], ids[1]
        steps = linked_steps(stride, keys, int(branch))
        rows = [self._row(g, robot, k, int(branch)) for g, k in zip(steps, keys, strict=True)]
        with self._transaction() as conn:
            self._add_derived_columns(conn, [k for r in rows for k in r if k not in _FIXED_COLUMNS])
            for key, row in zip(keys, rows, strict=True):
                if replace:
                    conn.execute("DELETE FROM gaits WHERE point = ? AND branch = ?", (key, branch))
                conn.execute(
                    f"INSERT OR IGNORE INTO gaits ({', '.join(row)}) "
                    f"VALUES ({', '.join('?' * len(row))})",
                    tuple(row.values()),
                )
            return self._id_of(keys[0], branch), self._id_of(keys[1], branch)

    def _id_of(self, key: str, branch: int) -> int | None:
        found = self._rows(
            "SELECT id FROM gaits WHERE point = ? AND branch = ?", (key, int(branch))
        )
        return int(found[0][0]) if found else None

    def _rows(self, sql: str, params: tuple | list = ()) -> list[tuple]:
        """Every row of one read; a damaged file is a :class:`LibraryError` that names it (a bare
        "database disk image is malformed" names nothing)."""
        try:
            return self._connection().execute(sql, params).fetchall()
        except sqlite3.DatabaseError as exc:
            raise LibraryError(
                f"gait library {self.path} cannot be read ({exc}); see `gaitopt library check`"
            ) from None

    def _row(self, gait: Gait, robot: Robot | None, key: str, branch: int) -> dict[str, Any]:
        spec, summary = gait.spec, gait.summary()
        return {
            "point": key,
            "branch": branch,
            "robot": spec.robot,
            "robot_parameters": _canonical_json(_float_dict(spec.robot_parameters)),
            "scheme": spec.scheme,
            "intervals": int(spec.intervals),
            "degree": int(spec.degree),
            "step_length": float(spec.step_length),
            "cost_name": spec.cost_name,
            "cost_weights": _canonical_json(_float_dict(spec.cost)),
            "friction": float(spec.friction),
            "torque_limit": float(spec.torque_limit),
            "step_time_min": float(spec.step_time[0]),
            "step_time_max": float(spec.step_time[1]),
            "impact_validity": int(spec.impact_validity),
            "swing_clearance": int(spec.swing_clearance),
            "turning": float(spec.turning),
            "step_width": float(spec.step_width),
            "stride_step": (gait.verification.get("stride") or {}).get("step"),
            "success": int(bool(gait.success)),
            "status": gait.status,
            "objective": float(gait.cost),
            "iterations": int(gait.iterations),
            "solve_seconds": float(gait.solve_seconds),
            **{k: _sql_scalar(summary.get(k)) for k in _SUMMARY_RESULTS},
            "added": time.time(),
            **self._metrics(gait, robot),
            **self._derive(gait, robot),
            "spec": _canonical_json(spec.to_dict()),
            "summary": _canonical_json(summary),
            "trajectories": sqlite3.Binary(gait_to_bytes(gait)),
        }

    def _metrics(self, gait: Gait, robot: Robot | None) -> dict[str, float | None]:
        """The gait's metrics; a failed solve too broken to measure gets empty ones."""
        from gaitopt.results.metrics import gait_metrics

        if robot is not None and robot.name != gait.spec.robot:
            raise LibraryError(f"gait of robot {gait.spec.robot!r} given robot {robot.name!r}")
        try:
            return gait_metrics(gait, robot or self._robot(gait))
        except Exception:
            if gait.success:
                raise
            return {name: None for name in METRICS}

    def _derive(self, gait: Gait, robot: Robot | None) -> dict[str, float | None]:
        """The writer's derived values for the gait (``derive``); empty where they cannot be
        computed (a broken failed solve, a robot they do not fit). Unlike metrics this never
        fails an add: readers recompute what is missing, and a sweep must not lose work."""
        if self.derive is None:
            return {}
        try:
            values = self.derive(gait, robot or self._robot(gait))
            return {str(k): _sql_scalar(v) for k, v in values.items()}
        except Exception:
            return {}

    def _robot(self, gait: Gait) -> Robot:
        """The gait's own robot (its copy, or a shipped one by name for older gaits)."""
        from gaitopt.results.gait_robot import gait_robot

        record = gait.robot_record or {}
        spec = gait.spec
        key = _canonical_json([spec.robot, spec.robot_parameters, record.get("urdf_sha256")])
        if key not in self._robots:
            self._robots[key] = gait_robot(gait)
        return self._robots[key]

    # --- reading -----------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._rows("SELECT COUNT(*) FROM gaits")[0][0])

    def has(self, spec: GaitSpec | str, branch: int = 0) -> bool:
        """Whether branch ``branch`` of this spec's point is stored (solved or failed)."""
        return self._id_of(point_key(spec), branch) is not None

    def points_done(self) -> set[str]:
        """The point keys (see :func:`point_key`) with at least one stored gait."""
        return {point for (point,) in self._rows("SELECT DISTINCT point FROM gaits")}

    def query(
        self, *, order_by: str = "id", limit: int | None = None, **filters: Any
    ) -> list[LibraryEntry]:
        """Entries matching every filter: ``name=(lo, hi)`` an inclusive range (None: open end),
        ``name=[a, b]`` one of these, ``name=None`` missing, anything else equality; e.g.
        ``query(cost="effort", step_length=(0.3, 0.6), success=True, robot="compass")``.
        ``order_by`` is a column, ``"-column"`` for descending."""
        where, params = self._where(filters)
        columns = (*_ENTRY_COLUMNS, *self._derived)
        sql = f"SELECT {', '.join(columns)} FROM gaits{where} ORDER BY {self._order(order_by)}"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        rows = self._rows(sql, params)
        return [entry for row in rows if (entry := self._readable(row, columns)) is not None]

    def _readable(self, row: tuple, columns: tuple[str, ...]) -> LibraryEntry | None:
        """The entry of ``row``, or None for a damaged row (recorded in :attr:`damaged`, warned
        once per row)."""
        try:
            return self._entry(row, columns)
        except RowError as exc:
            gait_id = int(row[0])
            if gait_id not in self.damaged:
                self.damaged[gait_id] = str(exc)
                warnings.warn(
                    f"{self.path}: skipped gait {gait_id}: {exc}", DamagedGaitWarning, stacklevel=3
                )
            return None

    def get(self, id: int) -> LibraryEntry:
        """The entry with this id (``KeyError`` if there is none)."""
        found = self.query(id=_gait_id(id, self.path))
        if not found:
            raise KeyError(f"no gait with id {id} in {self.path}")
        return found[0]

    def lowest(
        self, point: GaitSpec | str, successful: bool = True, verified: bool = True
    ) -> LibraryEntry | None:
        """The branch of ``point`` with the lowest objective, among its verified branches by
        default (``verified=False``: among every successful one; ``successful=False`` too: any).

        Why verified by default: an unverified optimum is often a coarse mesh's artifact, far
        below the true optimum."""
        filters: dict[str, Any] = {"point": point_key(point)}
        if successful:
            filters["success"] = True
        if successful and verified:
            filters["verified"] = True
        found = self.query(order_by="objective", limit=1, **filters)
        return found[0] if found else None

    def load_gait(self, id: int) -> Gait:
        """The full gait stored under ``id``."""
        found = self._rows(
            "SELECT trajectories FROM gaits WHERE id = ?", (_gait_id(id, self.path),)
        )
        if not found:
            raise KeyError(f"no gait with id {id} in {self.path}")
        try:
            return gait_from_bytes(bytes(found[0][0]))
        except (TypeError, ValueError) as exc:
            raise LibraryError(
                f"{self.path}: gait {id} has unreadable trajectories ({exc})"
            ) from exc

    def stride(self, id: int) -> Stride:
        """The turning stride whose step A or B is stored under ``id`` (see :meth:`add_stride`):
        both steps loaded, ``turning`` from their spec, its ``verification`` and
        ``heading_change`` (measured on the stored trajectories) as when it was solved. Needs
        the solver's modules (CasADi); ``LibraryError`` if the gait is not a stride's step or its
        partner is missing."""
        from gaitopt.results.stride import Stride

        gait = self.load_gait(id)
        link = gait.verification.get("stride") or {}
        partner = link.get("partner") or {}
        other_id = self._id_of(str(partner.get("point")), int(partner.get("branch", 0)))
        if other_id is None:
            what = "its partner step is missing" if link else "it is not a step of a stride"
            raise LibraryError(f"{self.path}: gait {id} has no stride: {what}")
        other = self.load_gait(other_id)
        a, b = (gait, other) if link.get("step") == "A" else (other, gait)
        return Stride.of_steps(a, b, {k: v for k, v in link.items() if k not in _STRIDE_LINK})

    def _entry(self, row: tuple, columns: tuple[str, ...]) -> LibraryEntry:
        values = dict(zip(columns, row, strict=True))
        spec, summary = decode_entry(values["spec"], values["summary"])
        try:
            return LibraryEntry(
                id=int(values["id"]),
                point=str(values["point"]),
                branch=int(values["branch"]),
                spec=spec,
                summary=summary,
                metrics={k: _real(values[k]) for k in METRICS},
                _library=self,
                descriptors={k: _real(values[k]) for k in self._derived},
            )
        except (TypeError, ValueError) as exc:  # a column of the wrong type
            raise RowError(f"a column holds a value of the wrong type ({exc})") from None

    def _where(self, filters: dict[str, Any]) -> tuple[str, list[Any]]:
        return _where(filters, self._derived)

    def _order(self, order_by: str) -> str:
        return _order(order_by, self._derived)

    # --- tables and files --------------------------------------------------------------------
    def to_dataframe(self, **filters: Any) -> pandas.DataFrame:
        """One row per matching gait, every scalar column (no trajectories); needs pandas."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Library.to_dataframe needs pandas: pip install pandas") from exc
        where, params = self._where(filters)
        columns = [*SCALAR_COLUMNS, *self._derived]
        sql = f"SELECT {', '.join(columns)} FROM gaits{where} ORDER BY id"
        frame = pd.DataFrame(self._rows(sql, params), columns=columns)
        for name in _BOOL_COLUMNS:
            frame[name] = frame[name].astype("boolean")
        return frame

    def export(self, path: str | os.PathLike, **filters: Any) -> Path:
        """Write the matching gaits' table to ``.parquet`` (needs pyarrow) or ``.csv``."""
        path = Path(path)
        writers = {".csv": "to_csv", ".parquet": "to_parquet"}
        if path.suffix not in writers:
            raise LibraryError(f"cannot export to {path}: use a .csv or .parquet file name")
        frame = self.to_dataframe(**filters)
        tmp = path.with_name(path.name + ".tmp")
        getattr(frame, writers[path.suffix])(tmp, index=False)
        os.replace(tmp, path)
        return path

    def backup(self, path: str | os.PathLike) -> Path:
        """A consistent copy of the library (including commits still in its WAL file)."""
        path = Path(path)
        target = sqlite3.connect(str(path))
        try:
            self._connection().backup(target)
        finally:
            target.close()
        return path

    def check(self, deep: bool = True) -> list[str]:
        """The problems found in the file (never raises for damage); an empty list means sound.

        SQLite's full integrity check, then (``deep``) every gait's spec, summary and
        trajectories read back as :meth:`load_gait` would. :func:`repair` salvages what is
        readable into a new file."""
        return check_connection(self._connection(), deep)

    def check_writable(self) -> None:
        """Raise :class:`LibraryError` now if a gait could not be stored (read-only file or
        directory, a full disk): a sweep calls it before solving, so no solve is lost."""
        if self.readonly:
            raise LibraryError(
                f"gait library {self.path} is read-only (its file or directory cannot be "
                "written); make it writable or choose another file"
            )
        try:
            with self._transaction() as conn:
                conn.execute(
                    "INSERT OR REPLACE INTO gaitopt_library (key, value) VALUES (?, ?)",
                    ("last_written", str(time.time())),
                )
        except sqlite3.Error as exc:
            raise LibraryError(
                f"gait library {self.path} is not writable ({exc}); fix its permissions or "
                "choose another file"
            ) from None
        free = shutil.disk_usage(self.path.resolve().parent).free
        if free < MIN_FREE_BYTES:
            raise LibraryError(
                f"gait library {self.path}: only {free / 1e6:.1f} MB free on its disk; "
                f"a sweep needs at least {MIN_FREE_BYTES / 1e6:.0f} MB"
            )


_SUMMARY_RESULTS = (
    "max_state_error",
    "periodicity_error",
    "max_violation",
    "impact_valid",
    "verified",
    "tolerance",
)
#: What ``verification["stride"]`` of a stored stride's step says about the step, not the stride.
_STRIDE_LINK = ("step", "partner", "turning", "success")


def stride_partner_point(point: GaitSpec | str) -> str:
    """The point key step B of a stride is filed under: step A's key marked ``"stride_step":
    "B"`` (still canonical JSON), so that A's point holds the stride once and B never collides
    with a gait of its own spec."""
    return _canonical_json({**json.loads(point_key(point)), "stride_step": "B"})


def point_flag(summary: dict[str, Any], kind: str) -> bool:
    """``success`` or ``verified`` of a stored gait's point, from its summary: for a stride's
    step the stride's (both steps and their links), for any other gait its own."""
    stride = summary.get("stride")
    return bool(stride.get(kind) if stride else summary.get(kind))


def linked_steps(stride: Stride, keys: tuple[str, str], branch: int) -> list[Gait]:
    """Copies of ``stride``'s steps whose ``verification["stride"]`` links each to the other
    (their labels, the partner's point and branch) and holds the stride's own results."""
    from dataclasses import replace

    shared = {
        **stride.verification,
        "turning": float(stride.turning),
        "success": bool(stride.success),
        "heading_change": float(stride.heading_change),
        "verified": stride.verified,
    }
    out = []
    for i, (step, label) in enumerate(zip(stride.steps, "AB", strict=True)):
        link = {"step": label, "partner": {"point": keys[1 - i], "branch": branch}, **shared}
        out.append(replace(step, verification={**step.verification, "stride": link}))
    return out


#: Free disk space a library write needs before a sweep starts.
MIN_FREE_BYTES = 20_000_000


def _gait_id(value: Any, path: Path) -> int:
    """A gait id as SQLite stores it; ``KeyError`` for one no library can hold (e.g. 10**23)."""
    gait_id = int(value)
    if not MIN_ID <= gait_id <= MAX_ID:
        raise KeyError(f"no gait with id {gait_id} in {path}")
    return gait_id


def _real(value: Any) -> float:
    return math.nan if value is None else float(value)


def _cannot_write(path: Path) -> bool:
    """Whether this process cannot write an existing library file or the directory beside it
    (where SQLite keeps the WAL side files); ``os.access`` also sees read-only mounts."""
    if not path.exists():
        return False
    return not (os.access(path, os.W_OK) and os.access(path.resolve().parent, os.W_OK))


def _from_spec(name: str, default: str) -> str:
    """SQL for a spec field of each row, ``default`` where the spec lacks it or is not JSON (a
    damaged row must not stop the others)."""
    return (
        f"COALESCE(CASE WHEN json_valid(spec) THEN json_extract(spec, '$.{name}') END, {default})"
    )


def _missing_value(name: str) -> str:
    """SQL for a column a library from before it lacks: its spec's value or its default."""
    declared = SCALAR_COLUMNS[name].split()
    default = declared[declared.index("DEFAULT") + 1] if "DEFAULT" in declared else "NULL"
    return _from_spec(name, default) if name in _FROM_SPEC else default


def _check_file(path: Path, create: bool) -> None:
    """Fail early, naming the file, on a missing path or a file that is not SQLite at all."""
    if path.is_dir():
        raise LibraryError(f"{path} is a directory, not a gait library file")
    if not path.exists():
        if not create:
            raise LibraryError(f"no gait library at {path} (pass create=True to make one)")
        if not path.parent.is_dir():
            raise LibraryError(f"cannot open gait library {path}: no directory {path.parent}")
        if not os.access(path.parent, os.W_OK):
            raise LibraryError(
                f"cannot create gait library {path}: its directory is read-only; choose another"
            )
        return
    with open(path, "rb") as fh:
        head = fh.read(len(SQLITE_HEADER))
    if head and head != SQLITE_HEADER:  # never echo the file's bytes: they may be secret
        raise LibraryError(f"{path} is not a gait library: not an SQLite database")


def _sql_scalar(value: Any) -> Any:
    """A Python/numpy scalar as an SQLite value (bools as 0/1, dicts as canonical JSON)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, dict):
        return _canonical_json(_float_dict(value))
    if isinstance(value, GaitSpec):
        return point_key(value)
    if isinstance(value, int) and not MIN_ID <= value <= MAX_ID:  # beyond SQLite's integers
        return math.copysign(math.inf, value)
    return value


def _column(name: str, derived: tuple[str, ...] = ()) -> str:
    column = ALIASES.get(name, name)
    if column not in SCALAR_COLUMNS and column not in _JSON_COLUMNS and column not in derived:
        valid = sorted({*SCALAR_COLUMNS, *ALIASES, *derived})
        raise LibraryError(f"unknown library field {name!r}; valid fields: {', '.join(valid)}")
    return column


def _order(order_by: str, derived: tuple[str, ...] = ()) -> str:
    descending = order_by.startswith("-")
    column = _column(order_by.lstrip("-"), derived)
    return f"{column} {'DESC' if descending else 'ASC'}, id ASC"


def _where(filters: dict[str, Any], derived: tuple[str, ...] = ()) -> tuple[str, list[Any]]:
    """SQL WHERE clause and parameters for :meth:`Library.query`'s filters."""
    clauses: list[str] = []
    params: list[Any] = []
    for name, value in filters.items():
        column = _column(name, derived)
        if isinstance(value, tuple):
            if len(value) != 2:
                raise LibraryError(f"filter {name}: a range is a (lo, hi) tuple, got {value!r}")
            for bound, op in zip(value, (">=", "<="), strict=True):
                if bound is not None:
                    clauses.append(f"{column} {op} ?")
                    params.append(_sql_scalar(bound))
        elif isinstance(value, list | set | frozenset):
            values = [_sql_scalar(v) for v in value]
            clauses.append(f"{column} IN ({', '.join('?' * len(values))})" if values else "0")
            params.extend(values)
        elif value is None:
            clauses.append(f"{column} IS NULL")
        else:
            clauses.append(f"{column} = ?")
            params.append(_sql_scalar(value))
    return (" WHERE " + " AND ".join(clauses) if clauses else ""), params
