"""The studio's state and operations, with no HTTP in it: solvers, solve jobs, gaits, the library.

Why a separate layer: every request the page makes is one method here taking and returning plain
JSON-able values, raising :class:`ApiError` (an HTTP status and a message naming the problem) for a
request that cannot be served. The HTTP handler only routes; tests can call these methods directly.

Solving: one :class:`~gaitopt.solving.solver.GaitSolver` per (robot, scheme), built on first use and kept.
A request is validated at once (``solver.spec`` raises ``GaitError`` before any work) and then runs
as a :class:`Job` on a worker thread, so a long solve never blocks a request; the page polls the
job. Each solver has a lock (one solve at a time per solver, and its warm start is its own last
successful gait). IPOPT's bundled MUMPS is not safe to run in two threads at once, so every IPOPT
call additionally holds one process-wide lock; solves of different solvers queue behind each other.

A warm start that fails (IPOPT started from a neighbour and did not converge) is retried once from
the default guess; the job says which start gave the result (``"warm"``, ``"cold"`` or
``"warm, then cold"``). An infeasible request is not an error: it is a gait with success = False.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import sqlite3
import tempfile
import threading
import time
import traceback
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitopt import inputs
from gaitopt.loopback import ApiError
from gaitopt.model.robot import Robot, load_robot, shipped_robots
from gaitopt.problem.costs import BUILTIN_COSTS
from gaitopt.problem.formulation import DEFAULT_INTERVALS
from gaitopt.problem.transcription import SCHEMES
from gaitopt.results.gait import Gait
from gaitopt.results.gait import jsonable as gait_jsonable
from gaitopt.results.gait_robot import gait_robot

#: The step-length slider of the study's parameters tab (metres).
STEP_LENGTH_SLIDER = {"min": 0.10, "max": 0.90, "step": 0.01, "value": 0.50}
#: How many gaits, rendered animations and finished jobs the server keeps (oldest dropped first).
MAX_GAITS, MAX_ANIMATIONS, MAX_JOBS = 200, 12, 500
#: Longest a ``"wait"`` solve request may block (seconds).
MAX_WAIT = 120.0
SOLVE_FIELDS = ("robot", "scheme", "step_length", "cost", "torque_limit", "friction", "wait")
#: Library columns whose ranges the library tab offers as filters, before the metrics.
LIBRARY_RANGE_FIELDS = ("step_length", "objective", "iterations")

#: IPOPT with its sequential MUMPS must not run twice at once in one process.
_IPOPT_LOCK = threading.Lock()


# --- JSON ------------------------------------------------------------------------------------
def jsonable(value: Any) -> Any:
    """Plain JSON values for the browser: numpy to lists/scalars, NaN and ±inf to None."""
    return gait_jsonable(value, nonfinite=lambda _: None)


def _choices(values) -> str:
    return ", ".join(str(v) for v in values)


def _number(body: dict, name: str, *, required: bool, positive: bool = False) -> float | None:
    """A JSON number checked by :mod:`gaitopt.inputs` (text is not a number here)."""
    value = body.get(name)
    if value is None:
        if required:
            raise ApiError(400, f"missing field {name!r} (a number)")
        return None
    if isinstance(value, str):
        raise ApiError(400, f"{name} must be a number, got {_short(value)}")
    try:
        return (inputs.positive if positive else inputs.number)(value, name)
    except inputs.InputError as exc:
        raise ApiError(400, _short_message(str(exc))) from None


def _short(value: Any, limit: int = 80) -> str:
    """A request value quoted for a message, cut short (a request may be a megabyte)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short_message(message: str, limit: int = 300) -> str:
    return message if len(message) <= limit else message[: limit - 3] + "..."


def _string(body: dict, name: str, default: str | None = None) -> str:
    value = body.get(name, default)
    if not isinstance(value, str) or not value:
        raise ApiError(400, f"{name} must be a non-empty string, got {_short(value)}")
    return value


# --- records ---------------------------------------------------------------------------------
@dataclass
class SolverSlot:
    """One GaitSolver and what the studio remembers about it."""

    robot: Robot
    scheme: str
    solver: Any  # gaitopt.solving.solver.GaitSolver (imported lazily: CasADi is heavy)
    lock: threading.Lock = field(default_factory=threading.Lock)
    #: The last successful gait of this solver: the next solve's warm start.
    last: Gait | None = None


@dataclass
class Job:
    """One solve request on its way through the worker threads."""

    id: str
    robot: str
    scheme: str
    request: dict[str, Any]
    state: str = "queued"  # queued, running, done, error
    created: float = field(default_factory=time.time)
    started: float | None = None
    finished: float | None = None
    start: str | None = None  # which initial guess gave the result
    gait_id: str | None = None
    summary: dict[str, Any] | None = None
    error: str | None = None
    done: threading.Event = field(default_factory=threading.Event, repr=False)

    def to_json(self) -> dict[str, Any]:
        now = time.time()
        return jsonable(
            {
                "id": self.id,
                "state": self.state,
                "robot": self.robot,
                "scheme": self.scheme,
                "request": self.request,
                "created": self.created,
                "started": self.started,
                "finished": self.finished,
                "elapsed": (self.finished or now) - self.created,
                "start": self.start,
                "gait_id": self.gait_id,
                "summary": self.summary,
                "error": self.error,
            }
        )


@dataclass
class StoredGait:
    """A gait the page can show: from a solve or a library."""

    id: str
    gait: Gait
    robot: Robot
    source: dict[str, Any]
    payload: dict[str, Any] | None = None


# --- the studio ------------------------------------------------------------------------------
class Studio:
    """Everything the studio's API does (see the module docstring)."""

    def __init__(
        self,
        library: str | Path | None = None,
        workers: int = 2,
        library_dirs: list[str | Path] | None = None,
    ) -> None:
        self.library = str(Path(library).resolve()) if library else None
        #: The only directories library requests may read (their subdirectories included): those
        #: given, the ``library`` file's own, or else the working directory.
        roots = [Path(d).resolve() for d in library_dirs or ()]
        if self.library:
            roots.append(Path(self.library).parent)
        self.library_dirs = roots or [Path.cwd().resolve()]
        self._lock = threading.Lock()
        self._render_lock = threading.Lock()
        self._robots: dict[str, Robot] = {}
        self._reach: dict[str, float] = {}
        self._slots: dict[tuple[str, str], SolverSlot] = {}
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._gaits: OrderedDict[str, StoredGait] = OrderedDict()
        self._library_ids: dict[tuple[str, int], str] = {}
        self._animations: OrderedDict[str, bytes] = OrderedDict()
        self._ids = itertools.count(1)
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix="studio-solve")

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)

    # --- robots and options ------------------------------------------------------------------
    def robot(self, name: str) -> Robot:
        names = shipped_robots()
        if name not in names:
            raise ApiError(400, f"unknown robot {name!r}; choose one of {_choices(names)}")
        with self._lock:
            if name not in self._robots:
                self._robots[name] = load_robot(name)
            return self._robots[name]

    def reach(self, name: str) -> float:
        """The longest step the robot can take: twice its leg length (as the solver checks)."""
        if name not in self._reach:
            from gaitopt.model.robot import leg_length

            self._reach[name] = 2.0 * leg_length(self.robot(name))
        return self._reach[name]

    def options(self) -> dict[str, Any]:
        """What the parameters tab offers, and whether the library tab can work."""
        robots = []
        for name in shipped_robots():
            robot = self.robot(name)
            bounds = robot.description.bounds
            robots.append(
                {
                    "name": name,
                    "summary": robot.description.summary,
                    "reach": self.reach(name),
                    "torque_limit": float(robot.torque_limits.max()),
                    "friction": bounds.friction,
                    "actuated": list(robot.description.actuated),
                }
            )
        return jsonable(
            {
                "robots": robots,
                "costs": list(BUILTIN_COSTS),
                "schemes": list(SCHEMES),
                "default_intervals": DEFAULT_INTERVALS,
                "step_length": STEP_LENGTH_SLIDER,
                "defaults": {"robot": "compass", "cost": "effort", "scheme": "lgr"},
                "library": self.library,
                "library_available": _library_module() is not None,
            }
        )

    # --- solving -----------------------------------------------------------------------------
    def _slot(self, robot_name: str, scheme: str) -> SolverSlot:
        if scheme not in SCHEMES:
            raise ApiError(400, f"unknown scheme {scheme!r}; choose one of {_choices(SCHEMES)}")
        robot = self.robot(robot_name)
        key = (robot_name, scheme)
        with self._lock:
            if key not in self._slots:
                from gaitopt.problem.formulation import GaitProblem
                from gaitopt.solving.solver import GaitSolver

                self._slots[key] = SolverSlot(robot, scheme, GaitSolver(GaitProblem(robot, scheme)))
            return self._slots[key]

    def submit(self, body: Any) -> Job:
        """Validate a solve request and queue it; the :class:`Job` (finished if ``wait``)."""
        if not isinstance(body, dict):
            raise ApiError(400, f"a solve request is a JSON object, got {type(body).__name__}")
        unknown = sorted(set(body) - set(SOLVE_FIELDS))
        if unknown:
            raise ApiError(
                400,
                f"unknown field(s) {_short_message(_choices(unknown), 120)}; a solve takes "
                f"{_choices(SOLVE_FIELDS)}",
            )
        robot = _string(body, "robot", "compass")
        scheme = _string(body, "scheme", "lgr")
        cost = _string(body, "cost", "effort")
        step_length = _number(body, "step_length", required=True)
        torque_limit = _number(body, "torque_limit", required=False, positive=True)
        friction = _number(body, "friction", required=False, positive=True)
        wait = body.get("wait", False)
        if wait is True:
            wait = MAX_WAIT
        if wait is not False and (
            isinstance(wait, bool) or not isinstance(wait, int | float) or not wait >= 0
        ):
            raise ApiError(400, f"wait must be true, false or seconds >= 0, got {_short(wait)}")
        slot = self._slot(robot, scheme)
        try:
            spec = slot.solver.spec(step_length, cost, friction=friction, torque_limit=torque_limit)
        except ValueError as exc:  # GaitError, InputError
            raise ApiError(400, _short_message(str(exc))) from None
        request = {
            "robot": robot,
            "scheme": scheme,
            "step_length": step_length,
            "cost": cost,
            "torque_limit": spec.torque_limit,
            "friction": spec.friction,
        }
        job = Job(f"j{next(self._ids)}", robot, scheme, request)
        with self._lock:
            self._jobs[job.id] = job
            while len(self._jobs) > MAX_JOBS:
                self._jobs.popitem(last=False)
        self._executor.submit(self._run, job, slot, spec)
        if wait:
            job.done.wait(float(min(wait, MAX_WAIT)))
        return job

    def _run(self, job: Job, slot: SolverSlot, spec) -> None:
        try:
            with slot.lock:
                guess = slot.last
                with _IPOPT_LOCK:
                    job.started = time.time()
                    job.state = "running"
                    # the plain problem first, then refinement, as GaitSolver.solve does
                    gait = slot.solver.solve_spec(spec, guess=guess, coarse=True)
                    start = "cold" if guess is None else "warm"
                    if guess is not None and not gait.success:
                        gait = slot.solver.solve_spec(spec, coarse=True)
                        start = "warm, then cold"
                if gait.success:
                    slot.last = gait  # the next solve warm-starts from this mesh's gait
                    with _IPOPT_LOCK:
                        gait = slot.solver.refine(gait)  # verified to the default tolerance
            stored = self._store(gait, slot.robot, {"kind": "solve", "job": job.id, "start": start})
            job.start, job.gait_id, job.summary = start, stored.id, jsonable(gait.summary())
            job.state = "done"
        except Exception as exc:  # a bug or a solver crash: report it, keep serving
            traceback.print_exc()
            job.error, job.state = f"{type(exc).__name__}: {exc}", "error"
        finally:
            job.finished = time.time()
            job.done.set()

    def job(self, job_id: str) -> Job:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise ApiError(404, f"no solve job {job_id!r} (finished jobs are kept a while only)")
        return job

    # --- gaits -------------------------------------------------------------------------------
    def _store(self, gait: Gait, robot: Robot, source: dict[str, Any]) -> StoredGait:
        stored = StoredGait(f"g{next(self._ids)}", gait, robot, source)
        with self._lock:
            self._gaits[stored.id] = stored
            while len(self._gaits) > MAX_GAITS:
                old, _ = self._gaits.popitem(last=False)
                self._animations.pop(old, None)
        return stored

    def stored(self, gait_id: str) -> StoredGait:
        with self._lock:
            stored = self._gaits.get(gait_id)
        if stored is None:
            raise ApiError(404, f"no gait {gait_id!r} in this studio session")
        return stored

    def gait(self, gait_id: str) -> dict[str, Any]:
        """A gait as the page draws it: summary, spec, metrics and trajectories."""
        stored = self.stored(gait_id)
        if stored.payload is None:
            stored.payload = gait_payload(stored)
        return stored.payload

    def animation_html(self, gait_id: str) -> bytes:
        """The gait's self-contained meshcat animation (``viz.export_html``), made on first ask."""
        stored = self.stored(gait_id)
        with self._render_lock:
            if gait_id not in self._animations:
                from viz.animation import export_html

                with tempfile.TemporaryDirectory(prefix="gaitopt-studio-") as tmp:
                    # meshcat prints its temporary server's URL: not the studio's business.
                    with contextlib.redirect_stdout(io.StringIO()):
                        path = export_html(stored.gait, stored.robot, Path(tmp) / "walk.html")
                    html = path.read_bytes()
                with self._lock:
                    self._animations[gait_id] = html
                    while len(self._animations) > MAX_ANIMATIONS:
                        self._animations.popitem(last=False)
            return self._animations[gait_id]

    def plots_png(self, gait_id: str) -> bytes:
        """``viz.result_plots`` of the gait as PNG bytes."""
        stored = self.stored(gait_id)
        from viz.plots import result_plots

        with self._render_lock:
            fig = result_plots(stored.gait, stored.robot)
            out = io.BytesIO()
            fig.savefig(out, format="png")
        return out.getvalue()

    # --- the gait library --------------------------------------------------------------------
    def _open_library(self, body: Any):
        module = _library_module()
        if module is None:
            raise ApiError(
                501, "the gait library (gaitopt.library.store) is not available in this gaitopt yet"
            )
        if not isinstance(body, dict):
            raise ApiError(400, f"a library request is a JSON object, got {type(body).__name__}")
        path = body.get("path") or self.library
        if not path or not isinstance(path, str):
            raise ApiError(400, "no library file: give 'path' (or start the studio with --library)")
        path = self._allowed(path)
        if not Path(path).is_file():
            raise ApiError(404, f"no gait library file at {path}")
        try:
            # One connection per request: sqlite3 connections belong to their thread.
            return path, module.Library(path)
        except (module.LibraryError, OSError, sqlite3.Error) as exc:
            raise ApiError(400, _short_message(" ".join(str(exc).split()))) from None

    def _allowed(self, path: str) -> str:
        """``path`` resolved, if it lies in a library directory; else 403 — the same answer for
        a file that exists and one that does not, so no request learns what is outside."""
        if "\x00" in path or len(path) > 4096:
            raise ApiError(400, "path must be a file path (no NUL characters, < 4096 characters)")
        target = Path(path).expanduser()
        if not target.is_absolute():
            target = self.library_dirs[0] / target
        try:
            resolved = target.resolve()
        except (OSError, RuntimeError):
            resolved = None
        if resolved is None or not any(resolved.is_relative_to(d) for d in self.library_dirs):
            dirs = ", ".join(str(d) for d in self.library_dirs)
            raise ApiError(
                403,
                f"library files must be inside the studio's library directories ({dirs}); "
                "restart it with --library-dir DIR to allow another",
            )
        return str(resolved)

    def library_open(self, body: Any) -> dict[str, Any]:
        """A library's size and, per filterable field, the range its gaits span."""
        path, library = self._open_library(body)
        module = _library_module()
        with library:
            entries = library.query()
        fields = {}
        for name in (*LIBRARY_RANGE_FIELDS, *module.METRICS):
            values = [_entry_value(e, name) for e in entries]
            finite = [v for v in values if v is not None and math.isfinite(v)]
            fields[name] = {"min": min(finite), "max": max(finite)} if finite else None
        with self._lock:
            self.library = path
        return jsonable(
            {
                "path": path,
                "count": len(entries),
                "successful": sum(e.success for e in entries),
                "verified": sum(bool(e.summary.get("verified")) for e in entries),
                "robots": sorted({e.spec.robot for e in entries}),
                "costs": sorted({e.spec.cost_name for e in entries}),
                "schemes": sorted({e.spec.scheme for e in entries}),
                "fields": fields,
                "metrics": list(module.METRICS),
            }
        )

    def library_query(self, body: Any) -> dict[str, Any]:
        """Entries matching ``filters`` (``{name: [lo, hi]}`` ranges, null = open end, or a
        value), plus ``robot``, ``cost``, ``scheme``, ``success`` and ``verified`` shortcuts."""
        path, library = self._open_library(body)
        with library:
            return self._query(path, library, body)

    def _query(self, path: str, library, body: dict) -> dict[str, Any]:
        filters: dict[str, Any] = {}
        raw = body.get("filters") or {}
        if not isinstance(raw, dict):
            raise ApiError(400, f"filters must be an object {{name: [lo, hi]}}, got {_short(raw)}")
        for name, value in raw.items():
            if isinstance(value, list):
                if len(value) != 2 or not all(
                    v is None or (isinstance(v, int | float) and not isinstance(v, bool))
                    for v in value
                ):
                    raise ApiError(
                        400,
                        f"filter {name}: a range is [lo, hi] (numbers or null), got {_short(value)}",
                    )
                if value != [None, None]:
                    filters[name] = tuple(value)
            else:
                filters[name] = value
        for name in ("robot", "cost", "scheme", "success", "verified"):
            if body.get(name) not in (None, ""):
                filters[name] = body[name]
        order_by = body.get("order_by", "id")
        limit = body.get("limit", 500)
        if not isinstance(limit, int) or isinstance(limit, bool) or limit < 1:
            raise ApiError(400, f"limit must be a positive integer, got {_short(limit)}")
        if not isinstance(order_by, str):
            raise ApiError(400, f"order_by must be a field name, got {_short(order_by)}")
        try:
            entries = library.query(order_by=order_by, **filters)
        except (ValueError, OverflowError, TypeError, sqlite3.Error) as exc:
            raise ApiError(400, _short_message(str(exc))) from None
        return jsonable(
            {
                "path": path,
                "matched": len(entries),
                "entries": [_entry_json(e) for e in entries[:limit]],
                "truncated": len(entries) > limit,
            }
        )

    def library_stylemap(self, body: Any) -> dict[str, Any]:
        """The library's style map (:func:`gaitopt.styles.stylemap.style_map`): its verified
        gaits in the plane of their descriptors' first two principal components, with scores."""
        from gaitopt.styles.stylemap import style_map

        path, library = self._open_library(body)
        with library:
            try:
                return jsonable({"path": path, **style_map(library)})
            except ValueError as exc:  # no verified gaits, or a robot without the frames
                raise ApiError(400, str(exc)) from None

    def library_gait(self, body: Any) -> dict[str, Any]:
        """Load one library gait into the session (to animate, plot, compare); its payload."""
        path, library = self._open_library(body)
        with library:
            gait_id = body.get("id")
            if isinstance(gait_id, bool) or not isinstance(gait_id, int):
                raise ApiError(
                    400, f"id must be a library gait id (an integer), got {_short(gait_id)}"
                )
            if not 1 <= gait_id < 2**63:  # SQLite's integers
                raise ApiError(404, f"no gait with id {_short(gait_id)} in {path}")
            key = (path, gait_id)
            with self._lock:
                known = self._library_ids.get(key)
            if known is not None and known in self._gaits:
                return self.gait(known)
            try:
                entry = library.get(gait_id)
                gait = entry.gait()
            except KeyError:
                raise ApiError(404, f"no gait with id {gait_id} in {path}") from None
            except ValueError as exc:  # LibraryError: unreadable trajectories
                raise ApiError(400, str(exc)) from None
        try:
            robot = gait_robot(gait, where=f"gait {gait_id} of {path}")
        except ValueError as exc:  # RobotError: no usable copy of a robot that is not shipped
            raise ApiError(400, _short_message(str(exc))) from None
        source = {"kind": "library", "path": path, "library_id": gait_id, "metrics": entry.metrics}
        stored = self._store(gait, robot, source)
        with self._lock:
            self._library_ids[key] = stored.id
        return self.gait(stored.id)


def _library_module():
    """``gaitopt.library.store`` if this gaitopt has it (it is being written), else None."""
    try:
        import gaitopt.library.store as module
    except ImportError:
        return None
    return module if hasattr(module, "Library") else None


def _entry_value(entry, name: str) -> float | None:
    if name in entry.metrics:
        return entry.metrics[name]
    value = {
        "step_length": entry.spec.step_length,
        "objective": entry.summary.get("cost"),
        "iterations": entry.summary.get("iterations"),
    }.get(name)
    return None if value is None else float(value)


def _entry_json(entry) -> dict[str, Any]:
    s = entry.summary
    return {
        "id": entry.id,
        "branch": entry.branch,
        "robot": entry.spec.robot,
        "scheme": entry.spec.scheme,
        "step_length": entry.spec.step_length,
        "cost_name": entry.spec.cost_name,
        "success": entry.success,
        "status": s.get("status"),
        "objective": s.get("cost"),
        "iterations": s.get("iterations"),
        "verified": s.get("verified"),
        "tolerance": s.get("tolerance"),
        "max_state_error": s.get("max_state_error"),
        "metrics": entry.metrics,
    }


# --- a gait for the page ---------------------------------------------------------------------
AXIS_NAMES = "xyz"


def gait_payload(stored: StoredGait) -> dict[str, Any]:
    """Everything the page needs to show a gait; plain JSON."""
    from viz._common import is_base

    gait, robot = stored.gait, stored.robot
    names = list(gait.coordinate_names) or list(robot.coordinate_names)
    joints = [i for i, n in enumerate(names) if not is_base(robot, n)]
    base = [i for i, n in enumerate(names) if is_base(robot, n)]
    shift = gait.q.shape[1] - gait.v.shape[1]  # a quaternion base has one q more than v
    metrics = stored.source.get("metrics")
    if metrics is None:
        try:
            from gaitopt.results.metrics import gait_metrics

            metrics = gait_metrics(gait, robot)
        except Exception:  # a failed solve may be too broken to measure
            metrics = None
    axes = robot.contact_axes
    return jsonable(
        {
            "id": stored.id,
            "source": {k: v for k, v in stored.source.items() if k != "metrics"},
            "summary": gait.summary(),
            "spec": gait.spec.to_dict(),
            "verification": gait.verification,
            "metrics": metrics,
            "robot": {
                "name": robot.name,
                "actuated": list(robot.description.actuated[: gait.u.shape[1]]),
                "coordinates": names,
                "joints": joints,
                "base": base,
                "q_shift": shift,
                "contact_axes": [AXIS_NAMES[a] for a in axes],
            },
            "limits": {"torque": gait.spec.torque_limit, "friction": gait.spec.friction},
            "trajectories": {
                "times": gait.times,
                "q": gait.q,
                "v": gait.v,
                "u": gait.u,
                "lam": gait.lam,
                "v_plus": gait.v_plus,
                "impulse": gait.impulse,
            },
            "urls": {
                "animation": f"/api/gaits/{stored.id}/animation.html",
                "plots_png": f"/api/gaits/{stored.id}/plots.png",
            },
        }
    )
