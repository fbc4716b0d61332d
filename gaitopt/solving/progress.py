"""Progress of solves and refinement as events, for whoever listens: a command line, a sweep's bar,
the studio's page.

Why events and not prints: the same refinement runs under ``gaitopt solve`` (one line per round),
in a sweep's worker process (its events travel back to the bar, :mod:`gaitopt.sweeps.progress`)
and on a studio thread (the page polls the job). The domain code only calls :func:`report`; what
is done with an event is the listener's business.

Three events, small frozen data classes:

- :class:`IpoptIteration` — one IPOPT iteration of a gait solve (through CasADi's
  ``iteration_callback``); only listeners that ask for them (``iterations=True``) get them, since
  a sweep does thousands per second;
- :class:`Solve` — one IPOPT solve of a gait (or a stride) finished, verified or not, other than
  a refinement round's;
- :class:`RefinementRound` — one round of mesh refinement (:func:`gaitopt.solving.mesh.refine_to`,
  :meth:`gaitopt.solving.stride.StrideSolver.refine`) finished: its solve, mesh and worst state
  error. The rounds of a gait's refinement are the ones its ``verification["refinement"]`` counts.

Both of the last two are a :class:`Finished` (the facts every solve has), and every IPOPT solve is
exactly one of them: a count of both is a count of the solves.

Listeners are per thread of control (a :class:`contextvars.ContextVar`): a studio solve on one
thread never hears another thread's solve. A listener that raises stops the solve it listens to
and its exception propagates from that solve, as an exception of the caller's own code would.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class IpoptIteration:
    """One IPOPT iteration: its number (0 is the starting point), the objective, and the worst
    violation of the constraints and bounds at that iterate, on a mesh of ``intervals`` ×
    ``degree``."""

    iteration: int
    objective: float
    infeasibility: float
    intervals: int
    degree: int


@dataclass(frozen=True)
class Finished:
    """What every finished IPOPT solve of a gait tells (``stride`` for a two-step stride): its
    point, mesh, IPOPT iterations and seconds, and what its verification found."""

    step_length: float
    cost: str
    intervals: int
    degree: int
    iterations: int
    seconds: float
    success: bool
    status: str = ""
    #: The solve's verification (None if it was not verified, e.g. a sweep's coarse passes).
    max_state_error: float | None = None
    verified: bool | None = None
    stride: bool = False


@dataclass(frozen=True)
class Solve(Finished):
    """One finished IPOPT solve, other than a refinement round's."""


@dataclass(frozen=True)
class RefinementRound(Finished):
    """One finished refinement round: ``round`` counts from 1, like
    ``verification["refinement"]["rounds"]``."""

    round: int = 0
    #: The control smoothing weight of this round (0 for the study's own problem).
    smoothing: float = 0.0
    #: Seconds since the refinement began (its solves and verifications).
    elapsed: float = 0.0


def finished(gait, **more: Any) -> dict[str, Any]:
    """The :class:`Finished` facts of a solve that returned ``gait``, updated by ``more``
    (``Solve(**finished(gait))``)."""
    spec, report_ = gait.spec, gait.verification
    facts = {
        "step_length": spec.step_length,
        "cost": spec.cost_name,
        "intervals": spec.intervals,
        "degree": spec.degree,
        "iterations": int(gait.iterations),
        "seconds": float(gait.solve_seconds),
        "success": bool(gait.success),
        "status": gait.status,
        "max_state_error": report_.get("max_state_error"),
        "verified": report_.get("verified"),
    }
    return {**facts, **more}


Event = IpoptIteration | Solve | RefinementRound  # a Finished is always one of the two
EVENTS: dict[str, type] = {cls.__name__: cls for cls in (IpoptIteration, Solve, RefinementRound)}

#: The listeners of this thread of control: (callback, wants IPOPT iterations).
_LISTENERS: contextvars.ContextVar[tuple[tuple[Callable[[Event], Any], bool], ...]] = (
    contextvars.ContextVar("gaitopt_progress_listeners", default=())
)


@contextlib.contextmanager
def listening(callback: Callable[[Event], Any] | None, iterations: bool = False) -> Iterator[None]:
    """Within the block, ``callback(event)`` hears every event of this thread's solves (with
    ``iterations``, IPOPT's iterations too). Blocks nest: every listener hears. ``None`` listens
    to nothing (so callers can pass an optional callback straight through)."""
    if callback is None:
        yield
        return
    token = _LISTENERS.set((*_LISTENERS.get(), (callback, bool(iterations))))
    try:
        yield
    finally:
        _LISTENERS.reset(token)


def report(event: Event) -> None:
    """Tell this thread's listeners (an IPOPT iteration only those that asked for them)."""
    iteration = isinstance(event, IpoptIteration)
    for callback, iterations in _LISTENERS.get():
        if iterations or not iteration:
            callback(event)


def listened() -> bool:
    """Whether anyone listens (so that an event is worth building)."""
    return bool(_LISTENERS.get())


def wants_iterations() -> bool:
    return any(iterations for _, iterations in _LISTENERS.get())


def to_dict(event: Event) -> dict[str, Any]:
    """An event as plain values (``"event"``: its class), to send between processes."""
    return {"event": type(event).__name__, **dataclasses.asdict(event)}


def from_dict(values: dict[str, Any]) -> Event:
    """The event :func:`to_dict` made."""
    values = dict(values)
    return EVENTS[values.pop("event")](**values)


# --- IPOPT's iterations --------------------------------------------------------------------------
class IterationCallback(ca.Callback):
    """A CasADi ``iteration_callback`` for an NLP of the given sizes: counts IPOPT's iterations of
    one solve and reports them as :class:`IpoptIteration` to listeners that want them. Pass it in
    ``nlpsol``'s options; call :meth:`start` before and :meth:`finish` after each solve.

    CasADi turns whatever a callback raises into a warning and a stopped solve. So a listener's
    exception (or a signal handler's, e.g. Ctrl-C's KeyboardInterrupt, which runs in the callback
    if it arrives during a solve) stops IPOPT and is raised again by :meth:`finish`, in the
    caller; a stop the callback did not ask for is an interruption that escaped it, raised as
    KeyboardInterrupt."""

    def __init__(self, nx: int, ng: int, np_: int, intervals: int, degree: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.mesh = (int(intervals), int(degree))
        self.count, self.error, self.stopped = 0, None, False
        self.bounds: tuple[np.ndarray, ...] = ()
        self.construct("gaitopt_iterations", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes.get(ca.nlpsol_out(i), 0), 1)

    def start(self, lbx, ubx, lbg, ubg) -> None:
        """A new solve within these bounds (the infeasibility is measured against them)."""
        self.count, self.error, self.stopped = 0, None, False
        self.bounds = tuple(np.asarray(b, dtype=float).ravel() for b in (lbx, ubx, lbg, ubg))

    def finish(self, status: str | None = None) -> None:
        """After a solve that ended with IPOPT's ``status``: raise what interrupted it, if
        anything did."""
        error, self.error = self.error, None
        if error is not None:
            raise error
        if status == "User_Requested_Stop" and not self.stopped:
            raise KeyboardInterrupt("IPOPT was interrupted")

    def eval(self, arg):
        try:
            return [self._iterate(arg)]
        except BaseException as exc:  # raised again by finish(): Ctrl-C too
            self.error, self.stopped = exc, True
            return [1]

    def _iterate(self, arg) -> int:
        """0 to go on, 1 to stop (after an error)."""
        iteration, self.count = self.count, self.count + 1
        if self.error is not None:
            self.stopped = True
            return 1
        if wants_iterations():
            report(self._event(iteration, arg))
        return 0

    def _event(self, iteration: int, arg) -> IpoptIteration:
        lbx, ubx, lbg, ubg = self.bounds or ((),) * 4
        x, g = np.asarray(arg[0]).ravel(), np.asarray(arg[2]).ravel()
        worst = max(
            _excess(lbx, x, ubx) if len(lbx) == len(x) else 0.0,
            _excess(lbg, g, ubg) if len(lbg) == len(g) else 0.0,
        )
        return IpoptIteration(iteration, float(arg[1]), worst, *self.mesh)


def _excess(lower: np.ndarray, value: np.ndarray, upper: np.ndarray) -> float:
    """The largest amount by which ``value`` leaves [lower, upper] (0 inside)."""
    if not len(value):
        return 0.0
    return float(max(np.max(lower - value), np.max(value - upper), 0.0))
