"""A gait's trajectories for the tools researchers use: CSV (spreadsheets, pandas), MATLAB ``.mat``
and JSON (plotting scripts).

Why a format of our own is not enough: the study's own platform was MATLAB, and a spreadsheet or a
plotting script should not need gaitopt's Python to read a gait. Every export holds the same
numbers, in columns named by the robot's coordinates, with their units:

``t``
    time within the step (s);
``q_<coordinate>``, ``v_<coordinate>``, ``a_<coordinate>``
    configuration, velocity and acceleration (rad, m; rad/s, m/s; rad/s², m/s²; a quaternion's
    components are unitless, ``1``);
``u_<actuated joint>``
    actuator torque (N m) or force (N);
``force_<axis>``
    the stance foot's reaction force on the robot, world axes (N);
``stance_foot_<axis>``, ``swing_foot_<axis>``
    the feet's positions (m), numeric Pinocchio forward kinematics of q, in the step's frame
    (the stance foot's contact point at the origin, x forward, z up).

Each step is given twice (column ``grid``): at the transcription's own points (``collocation``,
the gait's arrays exactly as solved) and on a uniform time grid of ``samples`` times from 0 to the
step time (``uniform``), where q follows the cubic Hermite curve through (q, v) and v, a, u and the
forces are linear between the points (:func:`gaitopt.results.metrics.resample_q`: the
interpolation the metrics and the views use). A stride (two steps of a turning gait) exports both
steps, marked A and B in column ``step``.

Formats (see ``docs/export.md`` for reading them back):

- ``csv``: one table, a header row of ``name [unit]``; floats written in full (repr) precision;
- ``json``: ``{"format", "robot", "spec", "verification", "columns", "units", "steps": [{"step",
  "spec", "verification", "summary", "impact", "collocation": {column: [...]}, "uniform": ...}]}``
  (strict JSON: NaN and infinities are null);
- ``mat``: :func:`scipy.io.savemat` with the same fields; each grid a struct of matrices (``t``,
  ``q``, ``v``, ``a``, ``u``, ``force``, ``stance_foot``, ``swing_foot``) and ``data``, the table
  as one matrix in the order of ``columns``; the spec and verification as structs (names made
  MATLAB identifiers) and, unabridged, as JSON text (``spec_json``, ``verification_json``).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitopt.results.gait import Gait, jsonable
from gaitopt.results.metrics import frame_positions, resample_linear, resample_q
from gaitopt.results.stride import Stride

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from gaitopt.model.robot import Robot

FORMAT = "gaitopt.results.export/1"
FORMATS = ("csv", "mat", "json")
#: Uniform samples per step by default: every 1 % of the step time, both ends included.
SAMPLES = 101
#: At most this many uniform samples per step (a typo must not fill the disk).
MAX_SAMPLES = 1_000_000
AXES = "xyz"
#: The quantities of a grid, in column order, and how a grid's arrays are named in a .mat file.
QUANTITIES = ("q", "v", "a", "u", "force", "stance_foot", "swing_foot")


# --- names and units -------------------------------------------------------------------------
@dataclass(frozen=True)
class Channels:
    """The names and units of one robot's exported quantities (see the module docstring)."""

    names: dict[str, list[str]]  # quantity -> its coordinates' names (without the prefix)
    units: dict[str, list[str]]  # quantity -> each coordinate's unit

    def columns(self) -> list[str]:
        """Every numeric column, ``t`` first: ``q_hip_a``, ..., ``swing_foot_z``."""
        return ["t", *(f"{k}_{n}" for k in QUANTITIES for n in self.names[k])]

    def column_units(self) -> list[str]:
        return ["s", *(u for k in QUANTITIES for u in self.units[k])]


def channels(gait: Gait, robot: Robot) -> Channels:
    """The exported quantities' names and units for ``gait`` of ``robot``."""
    kinds = velocity_kinds(robot)
    q_names, q_units = configuration_channels(robot, gait, kinds)
    v_names = list(gait.coordinate_names)
    linear = {"linear": "m", "angular": "rad"}
    v_units = [linear[k] for k in kinds]
    actuated = list(robot.description.actuated[: gait.u.shape[1]])
    axes = [AXES[a] for a in robot.contact_axes][: gait.lam.shape[1]]
    return Channels(
        names={
            "q": q_names,
            "v": v_names,
            "a": v_names,
            "u": actuated,
            "force": axes,
            "stance_foot": list(AXES),
            "swing_foot": list(AXES),
        },
        units={
            "q": q_units,
            "v": [f"{u}/s" for u in v_units],
            "a": [f"{u}/s^2" for u in v_units],
            "u": ["N m" if kinds[robot.index(n)] == "angular" else "N" for n in actuated],
            "force": ["N"] * len(axes),
            "stance_foot": ["m"] * 3,
            "swing_foot": ["m"] * 3,
        },
    )


def velocity_kinds(robot: Robot) -> list[str]:
    """``"angular"`` or ``"linear"`` for each velocity coordinate, read from its joint's motion
    subspace (the joint's own Jacobian columns in its frame): no table of joint types to keep."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    kinds = []
    for joint in range(1, model.njoints):
        J = pin.getJointJacobian(model, data, joint, pin.LOCAL)
        for k in range(model.idx_vs[joint], model.idx_vs[joint] + model.nvs[joint]):
            kinds.append("angular" if np.linalg.norm(J[3:, k]) > 1e-12 else "linear")
    return kinds


def configuration_channels(robot: Robot, gait: Gait, kinds: list[str]) -> tuple[list, list]:
    """Names and units of q. Where q has one entry per velocity (nq == nv) they are the
    coordinates' own; a joint with more (a quaternion, a continuous joint's cos/sin) gives its
    translations first (m), then unitless entries."""
    if gait.q.shape[1] == len(gait.coordinate_names):
        names = list(gait.coordinate_names)
        return names, [{"linear": "m", "angular": "rad"}[k] for k in kinds]
    from gaitopt.model.urdf import ROOT_JOINTS

    model, names, units = robot.model, [], []
    for joint in range(1, model.njoints):
        nq, nv, iv = model.nqs[joint], model.nvs[joint], model.idx_vs[joint]
        own = gait.coordinate_names[iv : iv + nv]
        if nq == nv:
            names += own
            units += [{"linear": "m", "angular": "rad"}[k] for k in kinds[iv : iv + nv]]
            continue
        if joint == 1 and robot.description.root_joint == "free-flyer":
            names += list(ROOT_JOINTS["free-flyer"])
        else:
            names += [f"{model.names[joint]}_q{i}" for i in range(nq)]
        translations = kinds[iv : iv + nv].count("linear")
        units += ["m"] * translations + ["1"] * (nq - translations)
    return names, units


# --- the numbers -----------------------------------------------------------------------------
def grid(gait: Gait, robot: Robot, times: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The quantities of :data:`QUANTITIES` and ``t``, at the gait's points (``times`` None: its
    arrays as they are) or resampled at ``times`` (see the module docstring)."""
    if times is None:
        out = {"t": gait.times, "q": gait.q, "v": gait.v, "a": gait.a, "u": gait.u}
        out["force"] = gait.lam
    else:
        knots = _distinct_knots(gait.times)
        t_knots = gait.times[knots]
        out = {"t": np.asarray(times, dtype=float)}
        out["q"] = resample_q(robot, t_knots, gait.q[knots], out["t"], gait.v[knots])
        for name, values in (("v", gait.v), ("a", gait.a), ("u", gait.u), ("force", gait.lam)):
            out[name] = resample_linear(t_knots, values[knots], out["t"])
    feet = frame_positions(robot, out["q"], list(robot.description.feet))
    out["stance_foot"], out["swing_foot"] = feet[:, 0], feet[:, 1]
    return {k: np.asarray(v, dtype=float).reshape(len(out["t"]), -1) for k, v in out.items()}


def uniform_times(gait: Gait, samples: int = SAMPLES) -> np.ndarray:
    """``samples`` equally spaced times from the step's start to its end, both included."""
    return np.linspace(gait.times[0], gait.times[-1], int(samples))


def _distinct_knots(times: np.ndarray) -> np.ndarray:
    """The points to interpolate between: a repeated time (a transcription may repeat a knot)
    kept once, so that no interval has zero length."""
    return np.concatenate(([True], np.diff(np.asarray(times, dtype=float)) > 1e-12))


def _matrix(values: dict[str, np.ndarray]) -> np.ndarray:
    """A grid's quantities side by side, in the order of :meth:`Channels.columns`."""
    return np.hstack([values["t"], *(values[k] for k in QUANTITIES)])


# --- what is exported ------------------------------------------------------------------------
@dataclass
class Step:
    """One exported step: its label (``"A"``/``"B"`` in a stride, else None), its gait, and
    its two grids."""

    label: str | None
    gait: Gait
    collocation: dict[str, np.ndarray]
    uniform: dict[str, np.ndarray]


@dataclass
class Export:
    """What :func:`export` writes, in memory: the steps, their channels, and the verification
    of the whole (a gait's own, or a stride's: both steps and their links)."""

    robot: str
    channels: Channels
    steps: list[Step]
    verification: dict[str, Any]

    @property
    def spec(self) -> dict[str, Any]:
        return self.steps[0].gait.spec.to_dict()

    def table(self, units: bool = True) -> pandas.DataFrame:
        """Every step's two grids as one table (the CSV's): ``step`` (strides only), ``grid``,
        then the numeric columns, named ``name [unit]`` (``units=False``: ``name``)."""
        import pandas as pd

        columns = self.channels.columns()
        if units:
            columns = [
                f"{c} [{u}]" for c, u in zip(columns, self.channels.column_units(), strict=True)
            ]
        frames = []
        for step in self.steps:
            for kind in ("collocation", "uniform"):
                frame = pd.DataFrame(_matrix(getattr(step, kind)), columns=columns)
                frame.insert(0, "grid", kind)
                if step.label is not None:
                    frame.insert(0, "step", step.label)
                frames.append(frame)
        return pd.concat(frames, ignore_index=True)


def prepare(
    source: Gait | Stride, robot: Robot | str | os.PathLike | None = None, samples: int = SAMPLES
) -> Export:
    """The :class:`Export` of a gait or a stride. ``robot``: a :class:`Robot`, a ``robot.toml``
    path, or None for the robot the gait file carries (so a user's robot outside ``robots/``
    exports from any directory; see :func:`gaitopt.results.gait_robot.gait_robot`)."""
    from gaitopt import inputs

    samples = inputs.integer(samples, "samples", range(2, MAX_SAMPLES + 1))
    gaits = list(source.steps) if isinstance(source, Stride) else [source]
    labels = ["A", "B"] if isinstance(source, Stride) else [None]
    from gaitopt.results.gait_robot import gait_robot

    robot = gait_robot(gaits[0], robot)  # as given, a robot.toml path, or the file's own copy
    steps = [
        Step(label, g, grid(g, robot), grid(g, robot, uniform_times(g, samples)))
        for label, g in zip(labels, gaits, strict=True)
    ]
    return Export(robot.name, channels(gaits[0], robot), steps, dict(source.verification))


def export(
    source: Gait | Stride,
    path: str | os.PathLike,
    format: str | None = None,
    *,
    samples: int = SAMPLES,
    robot: Robot | str | os.PathLike | None = None,
) -> Path:
    """Write ``source`` (a gait or a stride) to ``path`` as ``format`` (``csv``, ``mat`` or
    ``json``; by default the path's suffix). Atomic: a file is never half-written."""
    path = Path(path)
    format = format_of(path, format)
    data = prepare(source, robot, samples)
    tmp = path.with_name(path.name + ".tmp")
    try:
        WRITERS[format](data, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def format_of(path: str | os.PathLike, format: str | None = None) -> str:
    """The export format: ``format`` if given (and the path's suffix must agree if it has one of
    the formats' suffixes), else the path's suffix; ``ValueError`` naming the choices."""
    from gaitopt import inputs

    suffix = Path(path).suffix.lower().lstrip(".")
    if format is None:
        if suffix not in FORMATS:
            raise inputs.InputError(
                f"cannot tell the export format of {path}: name it .csv, .mat or .json, "
                "or give the format (csv, mat or json)"
            )
        return suffix
    format = inputs.choice(format, "export format", FORMATS)
    if suffix in FORMATS and suffix != format:
        raise inputs.InputError(f"{path} ends in .{suffix} but the format is {format}")
    return format


# --- writers ---------------------------------------------------------------------------------
def _write_csv(data: Export, path: Path) -> None:
    data.table().to_csv(path, index=False)


def _write_json(data: Export, path: Path) -> None:
    names, units = data.channels.columns(), data.channels.column_units()
    doc = {
        "format": FORMAT,
        "robot": data.robot,
        "spec": data.spec,
        "verification": data.verification,
        "columns": names,
        "units": dict(zip(names, units, strict=True)),
        "steps": [_step_json(step, names) for step in data.steps],
    }
    text = json.dumps(jsonable(doc, nonfinite=lambda _: None), allow_nan=False)
    path.write_text(text)


def _step_json(step: Step, names: list[str]) -> dict[str, Any]:
    grids = {
        kind: dict(zip(names, _matrix(getattr(step, kind)).T.tolist(), strict=True))
        for kind in ("collocation", "uniform")
    }
    return {**_step_facts(step), **grids}


def _step_facts(step: Step) -> dict[str, Any]:
    gait = step.gait
    return {
        "step": step.label,
        "spec": gait.spec.to_dict(),
        "verification": gait.verification,
        "summary": gait.summary(),
        "impact": {"v_plus": gait.v_plus, "impulse": gait.impulse},
    }


def _write_mat(data: Export, path: Path) -> None:
    from scipy.io import savemat

    doc = {
        "format": FORMAT,
        "robot": data.robot,
        "spec": _matlab(data.spec),
        "spec_json": json.dumps(jsonable(data.spec)),
        "verification": _matlab(data.verification),
        "verification_json": json.dumps(jsonable(data.verification)),
        "columns": _cell(data.channels.columns()),
        "units": _cell(data.channels.column_units()),
        "names": {k: _cell(v) for k, v in data.channels.names.items()},
        "steps": _cell([_step_mat(step) for step in data.steps]),
    }
    with open(path, "wb") as fh:
        savemat(fh, doc, long_field_names=True, do_compression=True, oned_as="column")


def _step_mat(step: Step) -> dict[str, Any]:
    facts = _step_facts(step)
    out = {k: _matlab(v) for k, v in facts.items()}
    out["step"] = step.label or ""
    out["verification_json"] = json.dumps(jsonable(step.gait.verification))
    for kind in ("collocation", "uniform"):
        values = getattr(step, kind)
        out[kind] = {**{k: values[k] for k in ("t", *QUANTITIES)}, "data": _matrix(values)}
    return out


WRITERS: dict[str, Callable[[Export, Path], None]] = {
    "csv": _write_csv,
    "json": _write_json,
    "mat": _write_mat,
}


# --- MATLAB values ---------------------------------------------------------------------------
def _cell(values: list) -> np.ndarray:
    """A MATLAB cell array (a numpy object array) of ``values``."""
    out = np.empty(len(values), dtype=object)
    for i, value in enumerate(values):
        out[i] = value
    return out


def _matlab(value: Any) -> Any:
    """A JSON-like value as ``savemat`` stores it: dicts as structs (keys made identifiers),
    lists of numbers as vectors, other lists as cells, None as the empty matrix."""
    value = jsonable(value)
    if isinstance(value, dict):
        return _struct(value)
    if isinstance(value, list):
        if value and all(_is_number(v) for v in value):
            return np.asarray(value, dtype=float)
        return _cell([_matlab(v) for v in value])
    if value is None:
        return np.zeros((0, 0))
    return value


def _struct(values: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        base = name = identifier(key)
        count = 1
        while name in out:  # two keys that differ only in characters MATLAB refuses
            count += 1
            name = f"{base[:56]}_{count}"
        out[name] = _matlab(value)
    return out


def identifier(key: str) -> str:
    """``key`` as a MATLAB field name: letters, digits and ``_``, a letter first, ≤ 63 long."""
    name = re.sub(r"\W", "_", str(key))
    if not name or not name[0].isalpha():
        name = "x" + name
    return name[:63]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
