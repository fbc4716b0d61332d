"""The result of one gait optimization: a periodic step as data, and its file format.

A :class:`Gait` holds the trajectory at the transcription's points (times, q, v, a, u, λ), the impact
(pre-impact velocity is the last point's v; post-impact velocity and impulse), the solver's outcome,
the verification report, and the :class:`GaitSpec` that produced it, so that any gait can be
re-solved, compared or shown without the problem object in memory.

File format (``.gait.npz``, readable with plain numpy): arrays ``times, q, v, a, u, lam, v_plus,
impulse`` plus ``meta``, a JSON string with the spec, the scalar results, the verification report and
the robot's coordinate names. ``FORMAT`` names the version; loading checks it.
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

FORMAT = "gaitopt.gait/1"
ARRAYS = ("times", "q", "v", "a", "u", "lam", "v_plus", "impulse")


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
        if not self.step_width:  # planar gaits keep the files and library keys they had
            del d["step_width"]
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

    def summary(self) -> dict[str, Any]:
        """The scalar results, as plain JSON-able values."""
        ver = self.verification
        return {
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
        }

    def coordinate(self, name: str) -> np.ndarray:
        """The trajectory of one named coordinate (e.g. ``"hip_b"``)."""
        return self.q[:, self.coordinate_names.index(name)]

    # --- files -------------------------------------------------------------------------------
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
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {name: data[name] for name in ARRAYS}
        except Exception as exc:
            raise ValueError(f"{path} is not a gaitopt gait file ({exc})") from exc
        if meta.get("format") != FORMAT:
            raise ValueError(f"{path}: gait format {meta.get('format')!r}, expected {FORMAT!r}")
        return cls(
            spec=GaitSpec.from_dict(meta["spec"]),
            success=meta["success"],
            status=meta["status"],
            cost=meta["cost"],
            iterations=meta["iterations"],
            solve_seconds=meta["solve_seconds"],
            coordinate_names=meta["coordinate_names"],
            verification=meta.get("verification", {}),
            solver_stats=meta.get("solver_stats", {}),
            **arrays,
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
