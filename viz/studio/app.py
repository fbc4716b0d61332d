"""The studio's state and operations, with no HTTP in it: solvers, solve jobs, gaits, the library.

Why a separate layer: every request the page makes is one method here taking and returning plain
JSON-able values, raising :class:`ApiError` (an HTTP status and a message naming the problem) for a
request that cannot be served. The HTTP handler only routes; tests can call these methods directly.

Solving: one :class:`~gaitopt.solving.solver.GaitSolver` per (robot, scheme, styled), built on
first use and kept (a styled solver has the style cost terms, :mod:`gaitopt.styles.synthesis`, for
requests with a ``style`` label). A request is validated at once (``solver.spec`` raises
``GaitError`` before any work) and then runs as a :class:`Job` on a worker thread, so a long solve
never blocks a request; the page polls the job. Each solver has a lock (one solve at a time per
solver). IPOPT's bundled MUMPS is not safe to run in two threads at once, so every IPOPT call
additionally holds one process-wide lock; solves of different solvers queue behind each other.

History-free: every solve starts cold, from the default guess, exactly as ``gaitopt solve`` does,
so the same request gives the same gait whatever was solved before (a warm start from the last
gait, whatever its cost, once gave TL 0.35 effort T 3.0 s and cost 1.865 after a swing-velocity
solve, where the CLI gives T 0.525 s and 1.798). Only if the cold start does not converge is the
request retried once, warm, from the nearest verified gait of the same family (everything of its
spec but the step length and mesh equal: same cost or style recipe, limits and bounds) in the
session; the job says which start gave the result (``"cold"`` or ``"cold, then warm from g12"``).
An infeasible request is not an error: it is a gait with success = False.

Style scores (:func:`gaitopt.styles.ranking.gait_fit`) are part of a verified gait's payload; a
gait can be downloaded (:mod:`viz.studio.downloads`) and added to a library in the library
directories (:meth:`Studio.library_add`, stored with its style descriptors).

While a job runs it records its latest progress (:meth:`Job.hear`, from the solver's events,
:mod:`gaitopt.solving.progress`): the IPOPT iteration of the solve under way and its mesh, the last
refinement round and the worst state error found so far; the page shows them as it polls.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import queue
import sqlite3
import tempfile
import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Sequence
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
SOLVE_FIELDS = (
    "robot",
    "scheme",
    "step_length",
    "cost",
    "style",
    "torque_limit",
    "friction",
    "wait",
)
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


def _number(body: dict, name: str, *, required: bool, limit: str | None = None) -> float | None:
    """A JSON number checked by :mod:`gaitopt.inputs`, inside the range of ``limit`` (a kind
    of :data:`gaitopt.inputs.LIMITS`) if given (text is not a number here)."""
    value = body.get(name)
    if value is None:
        if required:
            raise ApiError(400, f"missing field {name!r} (a number)")
        return None
    if isinstance(value, str):
        raise ApiError(400, f"{name} must be a number, got {_short(value)}")
    try:
        return inputs.number(value, name) if limit is None else inputs.limit(value, name, limit)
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


def _style(body: dict) -> str | None:
    """The request's ``style`` label (None without one); 400 for an unknown label."""
    value = body.get("style")
    if value in (None, ""):
        return None
    if not isinstance(value, str):
        raise ApiError(400, f"style must be a label name, got {_short(value)}")
    from gaitopt.styles.rules import label

    try:
        return label(value).name
    except ValueError as exc:
        raise ApiError(400, _short_message(str(exc))) from None


def _recipes() -> list[str]:
    """The labels a style solve can ask for (those with a cost recipe)."""
    from gaitopt.styles.synthesis import RECIPES

    return list(RECIPES)


def _style_cost(style: str) -> dict[str, float]:
    """The cost mix ``gaitopt solve --style`` solves with."""
    from gaitopt.styles.synthesis import style_cost

    return style_cost(style)


def _family(spec) -> str:
    """What two gaits must share for one to warm-start the other: all of the spec but the step
    length and the mesh (zero-weight cost terms dropped)."""
    import json

    d = spec.to_dict()
    for name in ("step_length", "intervals", "degree"):
        d.pop(name, None)
    d["cost"] = {k: w for k, w in d["cost"].items() if w}
    return json.dumps(d, sort_keys=True, default=str)


def style_json(gait: Gait, robot: Robot) -> dict[str, Any]:
    """A gait's style fit for the page (:meth:`gaitopt.styles.rules.Fit.to_json`, plus
    ``"describe"``); only a verified gait has one — otherwise ``{"note": why not}``."""
    from gaitopt.styles.ranking import StyleError, gait_fit

    try:
        fit = gait_fit(gait, robot)
    except StyleError as exc:
        return {"note": str(exc)}
    except Exception as exc:  # a robot without the frames the descriptors need
        return {"note": f"not scored: {type(exc).__name__}: {exc}"}
    return {**fit.to_json(), "describe": fit.describe()}


class SolveThreads:
    """Solve jobs run on a few daemon threads, first come first served.

    Why not a ``ThreadPoolExecutor``: Python joins its threads at exit, so Ctrl-C or SIGTERM
    would leave a stopped studio waiting for a running solve (IPOPT's budget is 10 minutes);
    a job nobody can fetch any more is not worth finishing."""

    def __init__(self, workers: int) -> None:
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        for k in range(workers):
            threading.Thread(target=self._serve, name=f"studio-solve-{k}", daemon=True).start()

    def submit(self, fn, *args) -> None:
        self._jobs.put((fn, args))

    def shutdown(self, wait: bool = False, cancel_futures: bool = True) -> None:
        """No more jobs after those queued (``Executor.shutdown``'s signature; nothing waits)."""
        self._jobs.put(None)

    def _serve(self) -> None:
        while (item := self._jobs.get()) is not None:
            fn, args = item
            fn(*args)
        self._jobs.put(None)  # let the next thread see the end too


# --- the user's robots ----------------------------------------------------------------------
def user_robots(robots: Sequence[Robot | str | Path]) -> list[Robot]:
    """The robots of ``gaitopt studio --robot PATH`` (or :class:`Robot` objects, kept as they
    are), each ``robot.toml`` loaded once with :func:`~gaitopt.model.robot.load_robot`.

    A file that cannot be used raises :class:`~gaitopt.model.errors.RobotError` (a
    ``ValueError``) in one line naming the file and the reason, as does a robot whose name a
    shipped robot or an earlier one has (a solve request names its robot)."""
    from gaitopt.model.errors import RobotError

    shipped = set(shipped_robots())
    loaded: dict[str, tuple[Robot, str]] = {}
    for item in robots:
        if isinstance(item, Robot):
            robot, where = item, f"robot {item.name!r}"
        else:
            where = f"--robot {item}"
            path = Path(item).expanduser()
            if not path.is_file():
                raise RobotError(f"{where}: no such file (give the path to a robot.toml)")
            try:
                robot = load_robot(path)  # the model is checked here (masses, inertias, legs)
            except Exception as exc:  # RobotError, a URDF or xacro the parsers refuse, ...
                reason = inputs.one_line(str(exc)) or type(exc).__name__
                raise RobotError(f"{where}: {reason}") from None
        if robot.name in shipped:
            raise RobotError(
                f"{where}: its name {robot.name!r} is a shipped robot's; give it another name "
                "in its robot.toml"
            )
        if robot.name in loaded:
            raise RobotError(
                f"{where}: its name {robot.name!r} is that of {loaded[robot.name][1]}; give it "
                "another name in its robot.toml"
            )
        loaded[robot.name] = (robot, where)
    return [robot for robot, _ in loaded.values()]


# --- records ---------------------------------------------------------------------------------
@dataclass
class SolverSlot:
    """One GaitSolver and what the studio remembers about it."""

    robot: Robot
    scheme: str
    solver: Any  # gaitopt.solving.solver.GaitSolver (imported lazily: CasADi is heavy)
    lock: threading.Lock = field(default_factory=threading.Lock)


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
    #: The latest progress while it runs (see :meth:`hear`), None before its first iteration.
    progress: dict[str, Any] | None = None
    done: threading.Event = field(default_factory=threading.Event, repr=False)

    def hear(self, event) -> None:
        """A solver's progress event (:mod:`gaitopt.solving.progress`): ``solve`` (the how-manyth
        IPOPT solve), its ``iteration``, ``intervals`` and ``degree``; ``round``, the last finished
        refinement round; ``max_state_error`` and ``verified``, from the last verification. A new
        dict each time, so a request never reads one half-updated."""
        from gaitopt.solving.progress import IpoptIteration, RefinementRound

        now = dict(self.progress or {"solve": 0, "round": 0, "max_state_error": None})
        if isinstance(event, IpoptIteration):
            now["solve"] += event.iteration == 0  # IPOPT reports its starting point first
            now.update(
                iteration=event.iteration,
                objective=event.objective,
                infeasibility=event.infeasibility,
                intervals=event.intervals,
                degree=event.degree,
            )
        else:  # a finished solve or refinement round: what its verification found
            now.update(max_state_error=event.max_state_error, verified=event.verified)
            if isinstance(event, RefinementRound):
                now["round"] = event.round
        self.progress = now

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
                "progress": self.progress,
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
    #: The grid point a library files it under: the spec asked for, before refinement.
    point: Any = None


# --- the studio ------------------------------------------------------------------------------
class Studio:
    """Everything the studio's API does (see the module docstring)."""

    def __init__(
        self,
        library: str | Path | None = None,
        workers: int = 2,
        library_dirs: list[str | Path] | None = None,
        robots: Sequence[Robot | str | Path] = (),
    ) -> None:
        """``robots``: the user's robots the solve tab offers beside the shipped ones, as
        :class:`Robot` objects or paths to their ``robot.toml`` (see :func:`user_robots`)."""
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
        #: The user's robots (``--robot``), by name, in the order given; loaded once, here.
        self.user_robots: dict[str, Robot] = {r.name: r for r in user_robots(robots)}
        self._reach: dict[str, float] = {}
        self._slots: dict[tuple[str, str], SolverSlot] = {}
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._gaits: OrderedDict[str, StoredGait] = OrderedDict()
        self._library_ids: dict[tuple[str, int], str] = {}
        self._animations: OrderedDict[str, bytes] = OrderedDict()
        self._ids = itertools.count(1)
        self._executor = SolveThreads(workers)

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)

    # --- robots and options ------------------------------------------------------------------
    def robot_names(self) -> list[str]:
        """The robots a solve may name: the shipped ones, then the user's (``--robot``)."""
        return [*shipped_robots(), *self.user_robots]

    def robot(self, name: str) -> Robot:
        if name in self.user_robots:
            return self.user_robots[name]
        names = shipped_robots()
        if name not in names:
            raise ApiError(
                400, f"unknown robot {name!r}; choose one of {_choices(self.robot_names())}"
            )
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
        for name in self.robot_names():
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
                "styles": _recipes(),
                "schemes": list(SCHEMES),
                "default_intervals": DEFAULT_INTERVALS,
                "step_length": STEP_LENGTH_SLIDER,
                "defaults": {"robot": "compass", "cost": "effort", "scheme": "lgr"},
                "library": self.library,
                "library_available": _library_module() is not None,
            }
        )

    # --- solving -----------------------------------------------------------------------------
    def _slot(self, robot_name: str, scheme: str, styled: bool = False) -> SolverSlot:
        if scheme not in SCHEMES:
            raise ApiError(400, f"unknown scheme {scheme!r}; choose one of {_choices(SCHEMES)}")
        robot = self.robot(robot_name)
        key = (robot_name, scheme, styled)
        with self._lock:
            if key not in self._slots:
                from gaitopt.problem.formulation import GaitProblem
                from gaitopt.solving.solver import GaitSolver

                problem = GaitProblem(robot, scheme)
                if styled:  # the style terms, as ``gaitopt solve --style`` registers them
                    from gaitopt.styles.synthesis import add_terms

                    add_terms(problem)
                self._slots[key] = SolverSlot(robot, scheme, GaitSolver(problem))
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
        style = _style(body)
        step_length = _number(body, "step_length", required=True)
        torque_limit = _number(body, "torque_limit", required=False, limit="torque")
        friction = _number(body, "friction", required=False, limit="friction")
        wait = body.get("wait", False)
        if wait is True:
            wait = MAX_WAIT
        if wait is not False and (
            isinstance(wait, bool) or not isinstance(wait, int | float) or not wait >= 0
        ):
            raise ApiError(400, f"wait must be true, false or seconds >= 0, got {_short(wait)}")
        slot = self._slot(robot, scheme, styled=style is not None)
        try:
            mix = _style_cost(style) if style else cost
            spec = slot.solver.spec(step_length, mix, friction=friction, torque_limit=torque_limit)
        except ValueError as exc:  # GaitError, InputError
            raise ApiError(400, _short_message(str(exc))) from None
        request = {
            "robot": robot,
            "scheme": scheme,
            "step_length": step_length,
            "cost": spec.cost_name,
            "style": style,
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
        from gaitopt.solving.progress import listening

        try:
            with slot.lock, listening(job.hear, iterations=True):
                with _IPOPT_LOCK:
                    job.started = time.time()
                    job.state = "running"
                    # cold, as gaitopt solve starts: the plain problem first, then refinement
                    gait = slot.solver.solve_spec(spec, coarse=True)
                start = "cold"
                neighbour = None if gait.success else self._neighbour(spec)
                if neighbour is not None:
                    with _IPOPT_LOCK:
                        warm = slot.solver.solve_spec(spec, guess=neighbour.gait, coarse=True)
                    if warm.success:
                        gait, start = warm, f"cold, then warm from {neighbour.id}"
                if gait.success:
                    with _IPOPT_LOCK:
                        gait = slot.solver.refine(gait)  # verified to the default tolerance
            source = {"kind": "solve", "job": job.id, "start": start, "style": job.request["style"]}
            stored = self._store(gait, slot.robot, source, point=spec)
            job.start, job.gait_id = start, stored.id
            job.summary = jsonable({**gait.summary(), "styles": style_json(gait, slot.robot)})
            job.state = "done"
        except Exception as exc:  # a bug or a solver crash: report it, keep serving
            traceback.print_exc()
            job.error, job.state = f"{type(exc).__name__}: {exc}", "error"
        finally:
            job.finished = time.time()
            job.done.set()

    def _neighbour(self, spec) -> StoredGait | None:
        """The session's verified gait of ``spec``'s family nearest in step length (see the
        module docstring), the earliest stored of equals; None if there is none."""
        family = _family(spec)
        with self._lock:
            known = list(self._gaits.values())
        same = [g for g in known if g.gait.verified and _family(g.gait.spec) == family]
        if not same:
            return None
        return min(same, key=lambda g: abs(g.gait.spec.step_length - spec.step_length))

    def job(self, job_id: str) -> Job:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise ApiError(404, f"no solve job {job_id!r} (finished jobs are kept a while only)")
        return job

    # --- gaits -------------------------------------------------------------------------------
    def _store(self, gait: Gait, robot: Robot, source: dict[str, Any], point=None) -> StoredGait:
        stored = StoredGait(f"g{next(self._ids)}", gait, robot, source, point=point)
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

    def gait_npz(self, gait_id: str) -> bytes:
        """The gait's own file (``Gait.load`` reads it back), for the page's download link."""
        from .downloads import gait_npz

        return gait_npz(self.stored(gait_id).gait)

    def gait_csv(self, gait_id: str) -> bytes:
        """The gait's trajectories as CSV: ``gaitopt export --format csv``'s table."""
        from .downloads import trajectories_csv

        stored = self.stored(gait_id)
        return trajectories_csv(stored.gait, stored.robot).encode("utf-8")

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
        path = self._library_path(body)
        if not Path(path).is_file():
            raise ApiError(404, f"no gait library file at {path}")
        try:
            # One connection per request: sqlite3 connections belong to their thread.
            return path, module.Library(path, readonly=True)
        except (module.LibraryError, OSError, sqlite3.Error) as exc:
            raise ApiError(400, _short_message(" ".join(str(exc).split()))) from None

    def _library_path(self, body: Any) -> str:
        """The request's library ``path`` (or the open library's), resolved inside the library
        directories (:meth:`_allowed`)."""
        if not isinstance(body, dict):
            raise ApiError(400, f"a library request is a JSON object, got {type(body).__name__}")
        path = body.get("path") or self.library
        if not path or not isinstance(path, str):
            raise ApiError(400, "no library file: give 'path' (or start the studio with --library)")
        return self._allowed(path)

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
            try:
                entries = library.query()
            except module.LibraryError as exc:  # pages SQLite cannot read
                raise ApiError(400, _short_message(str(exc))) from None
        damaged = _damaged(library)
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
                "damaged": damaged,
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
                "damaged": _damaged(library),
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

    def library_add(self, body: Any) -> dict[str, Any]:
        """Add a session gait (``{"gait": "g12", "path": ..., "create": false}``) to a library
        in the library directories, with its style descriptors (as a sweep stores them); a new
        file only with ``create``. A gait whose grid point the library has is not added twice."""
        path = self._library_path(body)
        gait_id = body.get("gait")
        if not isinstance(gait_id, str):
            raise ApiError(
                400, f"gait must be a session gait id (e.g. 'g3'), got {_short(gait_id)}"
            )
        stored = self.stored(gait_id)
        if not stored.gait.success:
            raise ApiError(400, f"gait {gait_id} did not converge: there is nothing to keep")
        create = body.get("create", False)
        if not isinstance(create, bool):
            raise ApiError(400, f"create must be true or false, got {_short(create)}")
        if not Path(path).is_file() and not create:
            raise ApiError(404, f"no gait library file at {path} (ask to create it)")
        return jsonable({"path": path, **self._add(stored, path, create)})

    def _add(self, stored: StoredGait, path: str, create: bool) -> dict[str, Any]:
        from gaitopt.library.store import Library, LibraryError, point_key
        from gaitopt.styles.descriptors import gait_descriptors

        point = stored.point or stored.gait.spec
        try:
            with Library(path, create=create, derive=gait_descriptors) as library:
                library.check_writable()
                existing = library.has(point_key(point))
                library_id = library.add(stored.gait, stored.robot, point=point)
                count = len(library)
        except (LibraryError, OSError, sqlite3.Error) as exc:
            raise ApiError(400, _short_message(" ".join(str(exc).split()))) from None
        return {
            "id": library_id,
            "added": not existing,
            "count": count,
            "verified": bool(stored.gait.verified),
        }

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


def _damaged(library) -> list[dict[str, Any]]:
    """The rows a query skipped as unreadable, for the page to say so (``gaitopt library check``
    lists them all)."""
    return [{"id": i, "reason": why} for i, why in sorted(library.damaged.items())]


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
            "styles": style_json(gait, robot),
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
                "npz": f"/api/gaits/{stored.id}/gait.npz",
                "csv": f"/api/gaits/{stored.id}/trajectories.csv",
            },
        }
    )
