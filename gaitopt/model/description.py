"""The walking facts a URDF does not hold: a ``robot.toml`` parsed and checked key by key.

Why a description beside the URDF: a URDF says what the body is, not how it walks. Which frames are
feet, which joints are driven, how the left/right symmetry relabels the state at each step and what
the default limits are, are facts about the walker, kept as data (``robots/<name>/robot.toml``) so
that no robot-specific equation ever appears in the formulation code.

Every key a ``robot.toml`` may hold is declared once, with its type, range and default, in
:data:`KEYS` (a new key is one entry there). A description is read against it: an unknown key is
an error with a "did you mean", a value of the wrong type (numbers as strings too) or outside its
range is an error naming the file and the key, and a list of names may not name one thing twice.
What needs the URDF (frames, joints, the mirror map's geometry) is checked by
:class:`gaitopt.model.robot.Robot`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from copy import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from gaitopt import inputs
from gaitopt.model.errors import RobotError
from gaitopt.model.urdf import ROOT_JOINTS, resolve_urdf

CONTACTS = {"planar": (0, 2), "point": (0, 1, 2)}  # world axes of the foot's reaction force
#: Root joints whose robot moves in the sagittal plane only: their feet take planar contact.
PLANAR_ROOTS = ("sagittal", "sagittal-translation")


@dataclass(frozen=True)
class Bounds:
    """Default limits of a gait problem; every one can be overridden per problem.

    The URDF's joint limits come first (see :mod:`gaitopt.model.limits`): ``torque`` and
    ``joint_velocity`` replace them for every joint only where ``robot.toml`` sets them (``given``
    names the keys it sets), ``position`` per joint; the values here are the defaults for joints
    the URDF gives no limit."""

    torque: float = 50.0
    joint_velocity: float = 10.0
    base_velocity: float = 10.0
    step_time: tuple[float, float] = (0.2, 3.0)
    friction: float = 0.7
    position: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: The ``[bounds]`` keys the robot.toml sets (the others are defaults).
    given: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Posture:
    """How the base may stand while walking (the ``[posture]`` table); None: the robot's default
    (see :func:`gaitopt.model.posture.resolve`).

    Why bounds and a term: a free-flyer's base is otherwise free to tip (measured, the core
    prototype's pelvis at 45-88° with its hips on their bounds), and a robot with more joints than
    the compass has motions no cost of the study's sees, which an optimum leaves anywhere."""

    #: Largest angle (degrees) between the base's z axis and the vertical: cos(tilt) <= R[2, 2].
    tilt: float | None = None
    #: Largest heading (degrees) of the base's x axis from the walking direction.
    yaw: float | None = None
    #: Base height bounds (m): the base_z coordinate's position bounds.
    height: tuple[float, float] | None = None
    #: Weight of the posture term, the squared distance to the nominal pose.
    weight: float | None = None
    #: Weight of the acceleration term, the squared generalized accelerations.
    acceleration: float | None = None
    #: Highest the swing foot may rise above the ground (m); ``inf`` lifts the bound.
    swing_height: float | None = None


# --- how one value is read -----------------------------------------------------------------------
#: A reader: (value, "file: key") -> the checked value, or :class:`RobotError` naming the key.
Reader = Callable[[Any, str], Any]


def _fail(where: str, expected: str, value: Any) -> RobotError:
    text = repr(value)
    text = text if len(text) < 60 else text[:57] + "..."
    return RobotError(f"{where} must be {expected}, got {text}")


def text(empty: bool = False) -> Reader:
    """A string (non-empty unless ``empty``)."""

    def read(value: Any, where: str) -> str:
        if not isinstance(value, str) or (not value and not empty):
            raise _fail(where, "a string" if empty else "a non-empty string", value)
        return value

    return read


def choice(options) -> Reader:
    """One of ``options`` (their names)."""

    def read(value: Any, where: str) -> str:
        if not isinstance(value, str) or value not in options:
            raise _fail(where, f"one of {', '.join(options)}", value)
        return value

    return read


def boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise _fail(where, "true or false", value)
    return value


def number(lo: float = -math.inf, hi: float = math.inf, kind: str | None = None) -> Reader:
    """A TOML number (text is refused: ``"50"`` is a typo in a file) with ``lo <= x <= hi``, or
    inside the range of ``kind`` of :data:`gaitopt.inputs.LIMITS`."""

    def read(value: Any, where: str) -> float:
        if isinstance(value, str):
            hint = ", not text: drop the quotes" if inputs.is_number_text(value) else ""
            raise RobotError(f"{where} must be a number{hint}, got {value[:40]!r}")
        try:
            out = inputs.number(value, where) if kind is None else inputs.limit(value, where, kind)
        except inputs.InputError as exc:
            raise RobotError(str(exc)) from None
        if not lo <= out <= hi:
            expected = f"<= {hi:g}" if lo == -math.inf else f">= {lo:g}"
            expected = expected if math.inf in (-lo, hi) else f"between {lo:g} and {hi:g}"
            raise RobotError(f"{where} must be {expected}, got {out:g}")
        return out

    return read


def names(count: int | None = None, at_least: int = 0) -> Reader:
    """A list of distinct names: exactly ``count`` of them, or at least ``at_least``."""

    def read(value: Any, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise _fail(where, "a list of names", value)
        twice = sorted({v for v in value if value.count(v) > 1})
        if twice:
            raise RobotError(f"{where} names {', '.join(map(repr, twice))} twice; name each once")
        if count is not None and len(value) != count:
            raise RobotError(f"{where} must name {count} things, got {len(value)}: {value}")
        if len(value) < at_least:
            raise RobotError(f"{where} must name at least {at_least}, got an empty list")
        return tuple(value)

    return read


def pairs(value: Any, where: str) -> tuple[tuple[str, str], ...]:
    """Pairs of distinct names, no name in two pairs (a swap of each pair's two coordinates)."""
    ok = isinstance(value, list) and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) and n for n in p)
        for p in value
    )
    if not ok:
        raise _fail(where, 'a list of name pairs, e.g. [["hip_a", "hip_b"]]', value)
    for a, b in value:
        if a == b:
            raise RobotError(f"{where} swaps {a!r} with itself; a pair names two coordinates")
    flat = [n for p in value for n in p]
    twice = sorted({n for n in flat if flat.count(n) > 1})
    if twice:
        raise RobotError(f"{where} names {', '.join(map(repr, twice))} in two pairs")
    return tuple((a, b) for a, b in value)


def step_window(value: Any, where: str) -> tuple[float, float]:
    if isinstance(value, list) and any(isinstance(v, str) for v in value):
        raise RobotError(f"{where} must be two numbers [MIN, MAX], not text: drop the quotes")
    try:
        return inputs.step_time(value, where)
    except inputs.InputError as exc:
        raise RobotError(str(exc)) from None


def interval(value: Any, where: str) -> tuple[float, float]:
    """[MIN, MAX], two numbers."""
    if not isinstance(value, list) or len(value) != 2:
        raise _fail(where, "two numbers [MIN, MAX]", value)
    lo, hi = (number()(v, f"{where} {end}") for v, end in zip(value, ("MIN", "MAX"), strict=True))
    if lo > hi:
        raise RobotError(f"{where} must have MIN <= MAX, got [{lo:g}, {hi:g}]")
    return lo, hi


def table_of(read: Reader) -> Reader:
    """A table of free names (joints, parameters), each value read by ``read``."""

    def read_table(value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise _fail(where, "a table", value)
        return {name: read(v, f"{where}.{name}") for name, v in value.items()}

    return read_table


def either(table: Reader, one: Reader) -> Reader:
    """A table read by ``table`` or a single value read by ``one``."""
    return lambda value, where: (table if isinstance(value, dict) else one)(value, where)


@dataclass(frozen=True)
class Key:
    """One key of a ``robot.toml``: how its value is read, and its default (none if
    ``required``)."""

    read: Reader
    default: Any = None
    required: bool = False


def required(read: Reader) -> Key:
    return Key(read, required=True)


#: Every key of a ``robot.toml``: a :class:`Key`, or a table of keys. One line per key; the
#: dotted name (``bounds.torque``) is what errors say.
KEYS: dict[str, Any] = {
    "name": required(text()),
    "urdf": required(text()),
    "root_joint": required(choice(ROOT_JOINTS)),
    "feet": required(names(count=2)),
    "hip_frame": required(text()),
    "actuated": required(names(at_least=1)),
    "contact": Key(choice(CONTACTS), "planar"),
    "swing_clearance": Key(boolean, False),
    "clearance_height": Key(number(0.0, 10.0), 0.0),
    "summary": Key(text(empty=True), ""),
    "armature": Key(either(table_of(number(0.0)), number(0.0)), {}),
    "consistent_guess": Key(boolean, False),
    "symmetry": {"swap": Key(pairs, ()), "negate": Key(names(), ())},
    "parameters": Key(table_of(number()), {}),
    "nominal": Key(table_of(number()), {}),
    "bounds": {
        "torque": Key(number(kind="torque"), Bounds.torque),
        "joint_velocity": Key(number(kind="velocity"), Bounds.joint_velocity),
        "base_velocity": Key(number(kind="velocity"), Bounds.base_velocity),
        "step_time": Key(step_window, Bounds.step_time),
        "friction": Key(number(kind="friction"), Bounds.friction),
        "position": Key(table_of(interval), {}),
    },
    # a free-flyer base's posture bounds and the regularization weights (gaitopt.model.posture)
    "posture": Key(lambda value, where: _posture(value, where), Posture()),
}


def read_keys(data: Any, keys: dict[str, Any], source: str, prefix: str = "") -> dict[str, Any]:
    """``data`` read against ``keys`` (see :data:`KEYS`): every value checked, defaults filled
    in; an unknown key, a missing required one or a bad value is a :class:`RobotError`."""
    where = prefix.rstrip(".") or "the description"
    if not isinstance(data, dict):
        raise _fail(f"{source}: {where}", "a table", data)
    for name in data:
        if name not in keys:
            raise RobotError(f"{source}: unknown key {prefix}{name}{_did_you_mean(name, keys)}")
    missing = [f"{prefix}{k}" for k, key in keys.items() if _required(key) and k not in data]
    if missing:
        raise RobotError(f"{source} lacks required keys: {', '.join(missing)}")
    out = {}
    for name, key in keys.items():
        if isinstance(key, dict):
            out[name] = read_keys(data.get(name, {}), key, source, f"{prefix}{name}.")
        else:
            present = name in data  # a default is copied: no two descriptions share a table
            out[name] = (
                key.read(data[name], f"{source}: {prefix}{name}") if present else copy(key.default)
            )
    return out


def _required(key: Any) -> bool:
    return isinstance(key, Key) and key.required


def _did_you_mean(name: str, keys) -> str:
    close = difflib.get_close_matches(name, list(keys), n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]}?)"
    return f"; the keys here are {', '.join(keys)}"


@dataclass(frozen=True)
class RobotDescription:
    """The walking facts about a URDF (see ``robots/compass/robot.toml`` for a commented example)."""

    name: str
    urdf: Path
    root_joint: str
    feet: tuple[str, str]
    hip_frame: str
    actuated: tuple[str, ...]
    contact: str = "planar"
    swing_clearance: bool = False
    clearance_height: float = 0.0
    swap: tuple[tuple[str, str], ...] = ()
    negate: tuple[str, ...] = ()
    parameters: dict[str, float] = field(default_factory=dict)
    bounds: Bounds = field(default_factory=Bounds)
    summary: str = ""
    #: Coordinates of the guess's reference pose that are not zero (e.g. bent knees), by name.
    nominal: dict[str, float] = field(default_factory=dict)
    #: Reflected rotor inertia (kg m²) added to each named joint's diagonal of the mass matrix
    #: (Pinocchio's ``model.armature``). Why: a geared motor's rotor spins at the gear ratio, so
    #: its inertia is felt at the joint; without it a link that is light about a joint axis (the
    #: core prototype's pelvis about its pitch axis) leaves a nearly massless motion that chatters
    #: between the collocation points.
    armature: dict[str, float] = field(default_factory=dict)
    #: The default guess's accelerations, torques and contact forces from inverse dynamics of its
    #: motion (see :func:`gaitopt.problem.guess.consistent_efforts`) instead of zeros and the weight on
    #: the stance foot. Off by default: measured, it helps the core prototype (cold start 151 ->
    #: 50 IPOPT iterations) but not Bolt (61 -> 114) or the compass (about even).
    consistent_guess: bool = False
    #: Posture bounds and regularization weights (``[posture]``); see :class:`Posture`.
    posture: Posture = field(default_factory=Posture)
    #: The ``robot.toml`` as parsed: what a gait file carries so that the robot can be rebuilt
    #: wherever the file is read (:attr:`gaitopt.model.robot.Robot.record`).
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    #: Where the description came from (its file), for the errors of checks that need the URDF.
    source: str = field(default="", compare=False, repr=False)

    @classmethod
    def from_toml(cls, path: str | Path) -> RobotDescription:
        path = Path(path)
        if not path.is_file():
            raise RobotError(f"robot description not found: {path}")
        try:
            data = tomllib.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise RobotError(
                f"robot description {path} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise RobotError(f"malformed robot description {path}: {exc}") from exc
        return cls.from_dict(data, base=path.parent, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, base: Path = Path("."), source: str = "description"):
        """A description from a parsed ``robot.toml``: every key read against :data:`KEYS`,
        then the facts that tie keys together checked (see :func:`_check_together`)."""
        d = read_keys(data, KEYS, source)
        _check_together(d, source)
        armature = d["armature"]
        if not isinstance(armature, dict):  # one number: every actuated joint's
            armature = {name: armature for name in d["actuated"]}
        b = d["bounds"]
        return cls(
            name=d["name"],
            urdf=resolve_urdf(d["urdf"], base, source),
            root_joint=d["root_joint"],
            feet=d["feet"],
            hip_frame=d["hip_frame"],
            actuated=d["actuated"],
            contact=d["contact"],
            swing_clearance=d["swing_clearance"],
            clearance_height=d["clearance_height"],
            swap=d["symmetry"]["swap"],
            negate=d["symmetry"]["negate"],
            parameters=d["parameters"],
            bounds=Bounds(
                torque=b["torque"],
                joint_velocity=b["joint_velocity"],
                base_velocity=b["base_velocity"],
                step_time=tuple(b["step_time"]),
                friction=b["friction"],
                position=b["position"],
                given=frozenset(data.get("bounds") or {}),  # the keys the file sets
            ),
            summary=d["summary"],
            nominal=d["nominal"],
            armature=armature,
            consistent_guess=d["consistent_guess"],
            posture=d["posture"],
            raw=dict(data),
            source=source,
        )


#: The keys of ``[posture]``: name -> what the value must be (angles in degrees).
POSTURE_KEYS = {
    "tilt": "an angle in degrees, 0 < tilt < 90",
    "yaw": "an angle in degrees, 0 < yaw < 90",
    "height": "[MIN, MAX] in m",
    "weight": "a weight >= 0",
    "acceleration": "a weight >= 0",
    "swing_height": "a height in m > 0 (inf: no bound)",
}


def _posture(table: Any, where: str) -> Posture:
    """The ``[posture]`` table (``where``: "file: posture"), each key checked (see
    :func:`check_posture`)."""
    if not isinstance(table, dict):
        raise _fail(where, "a table", table)
    unknown = sorted(set(table) - set(POSTURE_KEYS))
    if unknown:
        raise RobotError(
            f"{where}.{unknown[0]} is not a posture key{_did_you_mean(unknown[0], POSTURE_KEYS)}"
        )
    try:
        return check_posture(table, f"{where}.")
    except inputs.InputError as exc:
        raise RobotError(str(exc)) from None


def check_posture(
    values: dict[str, Any], prefix: str, names: dict[str, str] | None = None
) -> Posture:
    """A :class:`Posture` from ``values`` (robot.toml keys, or command-line overrides), each
    checked; an error names the key as ``prefix + key`` (or ``names[key]``)."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if value is None:
            continue
        name = (names or {}).get(key, f"{prefix}{key}")
        if key in ("tilt", "yaw"):
            out[key] = inputs.number(value, name)
            if not 0.0 < out[key] < 90.0:
                raise inputs.InputError(
                    f"{name} must be an angle in degrees with 0 < {key} < 90, got {out[key]:g}"
                )
        elif key == "height":
            out[key] = inputs.pair(value, name)
        elif key == "swing_height":
            out[key] = _height_or_inf(value, name)
            if not out[key] > 0.0:
                raise inputs.InputError(
                    f"{name} must be a height in m > 0 (inf lifts the bound), got {out[key]:g}"
                )
        else:
            out[key] = inputs.number(value, name)
            if out[key] < 0:
                raise inputs.InputError(f"{name} must be a weight >= 0, got {out[key]:g}")
    return Posture(**out)


def _height_or_inf(value: Any, name: str) -> float:
    """A number, or infinity (``inf``, TOML's ``inf``): a bound a user lifts."""
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    if isinstance(value, float) and value == math.inf:
        return math.inf
    return inputs.number(value, name)


def _check_together(d: dict[str, Any], source: str) -> None:
    """What no single key says: a sagittal robot's contact is planar (a point contact's lateral
    force has nothing to push against, the dynamics are singular), and a walker's mirror map
    swaps its legs (an empty swap list relabels nothing, so each step would start on the wrong
    leg)."""
    if d["contact"] == "point" and d["root_joint"] in PLANAR_ROOTS:
        raise RobotError(
            f'{source}: contact = "point" needs a 3D root joint (free-flyer or '
            f"floating-euler); a {d['root_joint']} robot moves in the sagittal plane only, so "
            'use contact = "planar"'
        )
    if d["root_joint"] == "free-flyer" and not d["symmetry"]["swap"]:
        raise RobotError(
            f"{source}: a free-flyer robot needs a mirror map: add [symmetry] swap = [[left, "
            "right], ...] and negate = ['base_y', 'base_wx', 'base_wz', <abduction/rotation "
            "joints>]"
        )
    if d["root_joint"] != "fixed" and not d["symmetry"]["swap"]:
        raise RobotError(
            f"{source}: [symmetry] swap is empty; the mirror map must swap the legs' joints, "
            'e.g. swap = [["hip_a", "hip_b"]]'
        )
