"""The result of one gait optimization: a periodic step as data, and its file format.

A :class:`Gait` holds the trajectory at the transcription's points (times, q, v, a, u, λ), the impact
(pre-impact velocity is the last point's v; post-impact velocity and impulse), the solver's outcome,
the verification report, and the :class:`GaitSpec` that produced it, so that any gait can be
re-solved, compared or shown without the problem object in memory.

File format (``.gait.npz``, readable with plain numpy): arrays ``times, q, v, a, u, lam, v_plus,
impulse`` plus ``meta``, a JSON string with the spec, the scalar results, the verification report,
the robot's coordinate names and, since gaitopt embeds them, ``robot``: the robot it was solved
with (:attr:`gaitopt.model.robot.Robot.record`: its ``robot.toml`` as parsed and its rendered URDF
with a SHA-256), so the file can be drawn and measured anywhere (:mod:`gaitopt.results.gait_robot`).
``FORMAT`` names the version; loading checks it. Files without ``robot`` (older ones) still load.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "gaitopt.results.gait/1"
ARRAYS = ("times", "q", "v", "a", "u", "lam", "v_plus", "impulse")
#: The plausibility facts a summary repeats (see :mod:`gaitopt.results.plausibility`).
PLAUSIBILITY = ("active_bounds", "max_tilt_deg", "swing_peak_height", "leg_length", "stance_slip")


@dataclass(frozen=True)
class GaitSpec:
    """Everything that defines a gait problem: enough to build and solve it again."""

    robot: str
    robot_parameters: dict[str, float] = field(default_factory=dict)
    scheme: str = "lgr"
    intervals: int = 10
    degree: int = 4
    step_length: float = 0.5
    #: Lateral distance between the footprints (m); 0 for planar robots.
    step_width: float = 0.0
    #: Heading change per step (rad, positive to the left); 0 walks straight. A turning gait is a
    #: two-step stride (:mod:`gaitopt.solving.stride`): both of its steps carry the stride's turning.
    turning: float = 0.0
    cost: dict[str, float] = field(default_factory=lambda: {"effort": 1.0})
    friction: float = 0.7
    torque_limit: float = 50.0
    step_time: tuple[float, float] = (0.2, 3.0)
    impact_validity: bool = False
    swing_clearance: bool = False
    #: Joint velocity limit (rad/s or m/s) replacing the robot's default; None keeps it.
    velocity_limit: float | None = None
    #: Position bounds by coordinate name, replacing the robot's defaults for those coordinates.
    position_bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: The posture the gait was solved with (see :func:`gaitopt.model.posture.resolve`): a
    #: free-flyer's ``tilt`` and ``yaw`` bounds (degrees), the posture and acceleration terms'
    #: ``weight`` and ``acceleration``; empty for the compass (and gaits written before).
    posture: dict[str, float] = field(default_factory=dict)
    #: Per-actuator torque limits by joint name where they differ (a URDF's effort limits);
    #: ``torque_limit`` holds for the actuators not named (and is their largest).
    torque_limits: dict[str, float] = field(default_factory=dict)

    def torque_limits_of(self, actuated) -> np.ndarray:
        """The torque limit of each actuator named in ``actuated``, in that order."""
        return np.array([float(self.torque_limits.get(n, self.torque_limit)) for n in actuated])

    @property
    def cost_name(self) -> str:
        """A short label: the single cost's name, or ``name*weight+...`` for a mix."""
        active = {k: w for k, w in self.cost.items() if w}
        if len(active) == 1 and next(iter(active.values())) == 1.0:
            return next(iter(active))
        return "+".join(f"{k}*{w:g}" for k, w in active.items())

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["step_time"] = list(self.step_time)
        d["position_bounds"] = {k: list(v) for k, v in sorted(self.position_bounds.items())}
        d["posture"] = dict(sorted(self.posture.items()))
        d["torque_limits"] = dict(sorted(self.torque_limits.items()))
        for name in ("step_width", "turning", "posture", "torque_limits"):  # older gaits keep keys
            if not d[name]:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GaitSpec:
        d = dict(d)
        d["step_time"] = tuple(d["step_time"])
        d["position_bounds"] = {k: tuple(v) for k, v in d.get("position_bounds", {}).items()}
        return cls(**d)


@dataclass
class Gait:
    """One periodic walking step (see the module docstring for the fields' meaning)."""

    spec: GaitSpec
    times: np.ndarray  # (P,) the transcription's points, 0 .. step_time
    q: np.ndarray  # (P, nq)
    v: np.ndarray  # (P, nv)
    a: np.ndarray  # (P, nv)
    u: np.ndarray  # (P, nu)
    lam: np.ndarray  # (P, nc) stance-foot reaction force, world axes (tangential..., normal)
    v_plus: np.ndarray  # (nv,) velocity just after impact, before relabelling
    impulse: np.ndarray  # (nc,) swing-foot impact impulse
    success: bool
    status: str
    cost: float
    iterations: int
    solve_seconds: float
    coordinate_names: list[str]
    verification: dict[str, Any] = field(default_factory=dict)
    solver_stats: dict[str, Any] = field(default_factory=dict)
    #: The robot it was solved with, as data (:attr:`gaitopt.model.robot.Robot.record`); None in
    #: files written before gaitopt embedded it.
    robot_record: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    #: The solver's raw primal/dual vectors, for warm-starting a neighbour (not saved to files).
    warm: dict[str, np.ndarray] | None = field(default=None, repr=False, compare=False)

    # --- derived quantities ------------------------------------------------------------------
    @property
    def step_time(self) -> float:
        return float(self.times[-1])

    @property
    def step_length(self) -> float:
        return self.spec.step_length

    @property
    def speed(self) -> float:
        """Average forward speed over the step (m/s)."""
        return self.step_length / self.step_time

    @property
    def impact_valid(self) -> bool | None:
        return self.verification.get("impact_valid")

    @property
    def verified(self) -> bool | None:
        """Whether the gait met the verification tolerance it was asked to meet (see
        :class:`gaitopt.results.verify.Tolerance`); None for a gait never held to one (e.g. older files)."""
        return self.verification.get("verified")

    @property
    def mesh(self) -> np.ndarray:
        """The interval fractions of the mesh the gait was solved on (they sum to 1)."""
        from gaitopt.problem.transcription import make_transcription

        spec = self.spec
        return make_transcription(spec.scheme, spec.intervals, spec.degree or 4).mesh_of(self.times)

    @property
    def tolerance(self) -> float | None:
        """The state-error tolerance the gait was held to, or None."""
        return (self.verification.get("tolerance") or {}).get("state")

    def summary(self) -> dict[str, Any]:
        """The scalar results, as plain JSON-able values (a stride's step adds ``turning`` and
        ``stride``: its label, partner and the stride's own verification)."""
        ver = self.verification
        refinement = ver.get("refinement") or {}
        plausible = ver.get("plausibility") or {}
        out = {
            "robot": self.spec.robot,
            "scheme": self.spec.scheme,
            "step_length": self.step_length,
            "cost_name": self.spec.cost_name,
            "success": bool(self.success),
            "status": self.status,
            "cost": float(self.cost),
            "step_time": self.step_time,
            "speed": self.speed,
            "solve_seconds": float(self.solve_seconds),
            "iterations": int(self.iterations),
            "max_state_error": ver.get("max_state_error"),
            "max_position_error": ver.get("max_position_error"),
            "periodicity_error": ver.get("periodicity_error"),
            "max_violation": ver.get("max_violation"),
            "impact_valid": ver.get("impact_valid"),
            "verified": self.verified,
            "tolerance": self.tolerance,
            "verified_reasons": ver.get("verified_reasons"),
            "intervals": int(self.spec.intervals),
            "degree": int(self.spec.degree),
            "smoothing": refinement.get("smoothing"),
            # every solve of this gait, its mesh refinement included
            "total_iterations": refinement.get("iterations", self.iterations),
            "total_solve_seconds": refinement.get("solve_seconds", self.solve_seconds),
            # the whole solve's wall time: builds, every solve and verification (None in older
            # files); solve_seconds and total_solve_seconds are IPOPT's alone
            "wall_seconds": refinement.get("wall_seconds", self.solver_stats.get("wall_seconds")),
            "refinement_rounds": refinement.get("rounds"),
            # why refinement stopped: "verified", "16 refinement rounds", "time budget of 60 s",
            # a mesh too large, a failed solve; None for a gait that was not refined
            "refinement_stopped": refinement.get("stopped"),
            "dropped_branches": ver.get("dropped_branches"),
            # is it a plausible walk (gaitopt.results.plausibility)? None in older files
            **{key: plausible.get(key) for key in PLAUSIBILITY},
        }
        if self.spec.turning or ver.get("stride"):
            out.update(turning=self.spec.turning, stride=ver.get("stride"))
        return out

    def coordinate(self, name: str) -> np.ndarray:
        """The trajectory of one named coordinate (e.g. ``"hip_b"``)."""
        return self.q[:, self.coordinate_names.index(name)]

    # --- files -------------------------------------------------------------------------------
    def check_robot(self, robot, source: str = "gait") -> None:
        """Raise ``ValueError`` naming ``source`` unless the trajectories fit ``robot`` (q has
        nq columns, v and a nv, u nu) and are finite: a view or a simulation of a gait that
        does not fit fails deep inside Pinocchio or SciPy with a message that names neither."""
        expected = {"q": robot.nq, "v": robot.nv, "a": robot.nv, "u": robot.nu}
        for name, columns in expected.items():
            have = np.shape(getattr(self, name))[1]
            if have != columns:
                raise ValueError(
                    f"{source}: {name} has {have} columns but robot {robot.name!r} has "
                    f"{columns}; the gait is not a gait of this robot (or of these parameters)"
                )
        for name in ("q", "v"):
            values = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(values)):
                rows = sorted({int(r) for r in np.nonzero(~np.isfinite(values))[0]})
                raise ValueError(
                    f"{source}: {name} holds non-finite values (NaN or inf) at point(s) "
                    f"{', '.join(map(str, rows[:5]))}{' ...' if len(rows) > 5 else ''}"
                )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gait to ``path`` (``.npz`` appended if missing); atomic, never half-written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        meta = {
            "format": FORMAT,
            "spec": self.spec.to_dict(),
            "success": bool(self.success),
            "status": self.status,
            "cost": float(self.cost),
            "iterations": int(self.iterations),
            "solve_seconds": float(self.solve_seconds),
            "coordinate_names": list(self.coordinate_names),
            "verification": jsonable(self.verification),
            "solver_stats": jsonable(self.solver_stats),
        }
        if self.robot_record is not None:
            meta["robot"] = self.robot_record
        arrays = {name: np.asarray(getattr(self, name)) for name in ARRAYS}
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(meta)), **arrays)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Gait:
        """Read a gait written by :meth:`save`; a foreign or corrupt file raises ``ValueError``."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no gait file at {path}")
        meta, arrays = _read_npz(path)
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            found = meta.get("format") if isinstance(meta, dict) else None
            raise ValueError(f"{path}: gait format {found!r}, expected {FORMAT!r}")
        missing = [k for k in _META_KEYS if k not in meta]
        if missing:
            raise ValueError(f"{path}: not a complete gait file (meta lacks {', '.join(missing)})")
        _check_meta(path, meta)
        try:
            spec = GaitSpec.from_dict(meta["spec"])
        except (TypeError, KeyError, ValueError) as exc:
            raise ValueError(f"{path}: unreadable spec in the gait file ({exc})") from None
        _check_shapes(path, arrays, meta["coordinate_names"])
        return cls(
            spec=spec,
            success=meta["success"],
            status=meta["status"],
            cost=meta["cost"],
            iterations=meta["iterations"],
            solve_seconds=meta["solve_seconds"],
            coordinate_names=meta["coordinate_names"],
            verification=meta.get("verification", {}),
            solver_stats=meta.get("solver_stats", {}),
            robot_record=meta.get("robot"),
            **arrays,
        )


_META_KEYS = (
    "spec",
    "success",
    "status",
    "cost",
    "iterations",
    "solve_seconds",
    "coordinate_names",
)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_names_to(check: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda d: (
        isinstance(d, dict) and all(isinstance(k, str) and check(v) for k, v in d.items())
    )


def _is_pair(x: Any) -> bool:
    return isinstance(x, list | tuple) and len(x) == 2 and all(_is_number(v) for v in x)


#: What each field of a gait file's meta and spec must be (a file is data from anywhere).
_META_TYPES: dict[str, Callable[[Any], bool]] = {
    "success": lambda x: isinstance(x, bool),
    "status": lambda x: isinstance(x, str),
    "cost": _is_number,
    "iterations": lambda x: isinstance(x, int) and not isinstance(x, bool),
    "solve_seconds": _is_number,
    "coordinate_names": lambda x: isinstance(x, list) and all(isinstance(n, str) for n in x),
    "verification": lambda x: isinstance(x, dict),
    "solver_stats": lambda x: isinstance(x, dict),
    "robot": lambda x: isinstance(x, dict),
}
_SPEC_TYPES: dict[str, Callable[[Any], bool]] = {
    "robot": lambda x: isinstance(x, str) and bool(x),
    "robot_parameters": _is_names_to(_is_number),
    "scheme": lambda x: isinstance(x, str),
    "intervals": lambda x: isinstance(x, int) and not isinstance(x, bool) and x > 0,
    "degree": lambda x: isinstance(x, int) and not isinstance(x, bool) and x >= 0,
    "step_length": _is_number,
    "step_width": _is_number,
    "turning": _is_number,
    "cost": _is_names_to(_is_number),
    "friction": _is_number,
    "torque_limit": _is_number,
    "step_time": _is_pair,
    "impact_validity": lambda x: isinstance(x, bool),
    "swing_clearance": lambda x: isinstance(x, bool),
    "velocity_limit": lambda x: x is None or _is_number(x),
    "position_bounds": _is_names_to(_is_pair),
    "posture": _is_names_to(_is_number),
    "torque_limits": _is_names_to(_is_number),
}


def _check_meta(path: Path, meta: dict[str, Any]) -> None:
    """Every field of the right type, so that a damaged file fails here, naming the field, and
    not later in a view or a solver."""
    spec = meta["spec"]
    if not isinstance(spec, dict):
        raise ValueError(f"{path}: the gait file's spec is not an object")
    unknown = sorted(set(spec) - set(_SPEC_TYPES))
    if unknown:
        raise ValueError(f"{path}: unknown spec field(s) {', '.join(map(repr, unknown))[:200]}")
    for where, fields, values in (("", _META_TYPES, meta), ("spec.", _SPEC_TYPES, spec)):
        for name, check in fields.items():
            if name in values and not check(values[name]):
                text = repr(values[name])[:60]
                raise ValueError(f"{path}: gait file field {where}{name} is invalid ({text})")


def _read_npz(path: Path) -> tuple[Any, dict[str, np.ndarray]]:
    """The meta JSON and arrays of a gait file; a ``ValueError`` naming the file otherwise (numpy's
    own messages, e.g. about ``allow_pickle``, would mislead: gait files never hold pickles)."""
    try:
        data = np.load(path, allow_pickle=False)
    except Exception:
        raise ValueError(f"{path} is not a gaitopt gait file (not an .npz archive)") from None
    with data:
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path} is not a gaitopt gait file (a .npy array, not an archive)")
        missing = [name for name in ("meta", *ARRAYS) if name not in data.files]
        if missing:
            raise ValueError(f"{path} is not a gaitopt gait file (no {', '.join(missing)} arrays)")
        try:
            meta = json.loads(str(data["meta"]))
            arrays = {name: np.asarray(data[name], dtype=float) for name in ARRAYS}
        except Exception as exc:
            raise ValueError(f"{path}: damaged gait file ({type(exc).__name__})") from None
    return meta, arrays


def _check_shapes(path: Path, arrays: dict[str, np.ndarray], names: list[str]) -> None:
    """Arrays that agree with each other: P points of every trajectory, nv coordinates."""
    times = arrays["times"]
    points = len(times) if times.ndim == 1 else -1
    if points < 2 or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
        raise ValueError(f"{path}: times must be at least two increasing finite values")
    for name in ("q", "v", "a", "u", "lam"):
        array = arrays[name]
        if array.ndim != 2 or array.shape[0] != points:
            raise ValueError(
                f"{path}: {name} has shape {array.shape}, expected ({points}, ...) like times"
            )
    if arrays["v"].shape[1] != len(names):
        raise ValueError(
            f"{path}: v has {arrays['v'].shape[1]} coordinates but the file names {len(names)}"
        )


def jsonable(value: Any, nonfinite: Callable[[float], Any] | None = None) -> Any:
    """numpy scalars and arrays inside dicts/lists, as plain JSON values.

    Strict JSON has no NaN or infinity: ``nonfinite`` maps them (e.g. ``lambda x: None`` for a web
    client, ``str`` for a command line's output); by default they are kept, which Python's own
    ``json`` reads back.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v, nonfinite) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v, nonfinite) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), nonfinite)
    if isinstance(value, np.generic):
        value = value.item()
    if nonfinite is not None and isinstance(value, float) and not math.isfinite(value):
        return nonfinite(value)
    return value
