"""The walking facts a URDF does not hold: a ``robot.toml`` parsed and checked key by key.

Why a description beside the URDF: a URDF says what the body is, not how it walks. Which frames are
feet, which joints are driven, how the left/right symmetry relabels the state at each step and what
the default limits are, are facts about the walker, kept as data (``robots/<name>/robot.toml``) so
that no robot-specific equation ever appears in the formulation code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from gaitopt import inputs
from gaitopt.model.errors import RobotError
from gaitopt.model.urdf import ROOT_JOINTS, resolve_urdf

CONTACTS = {"planar": (0, 2), "point": (0, 1, 2)}  # world axes of the foot's reaction force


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
    #: The ``robot.toml`` as parsed, and the file it came from: what a gait file carries so that
    #: the robot can be rebuilt wherever the file is read (:attr:`gaitopt.model.robot.Robot.record`).
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    source: str = field(default="", compare=False, repr=False)

    @classmethod
    def from_toml(cls, path: str | Path) -> RobotDescription:
        path = Path(path)
        if not path.is_file():
            raise RobotError(f"robot description not found: {path}")
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise RobotError(f"malformed robot description {path}: {exc}") from exc
        return cls.from_dict(data, base=path.parent, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, base: Path = Path("."), source: str = "description"):
        """A description from a parsed ``robot.toml``; every key's type and value is checked, and
        an error names the file and the key."""
        required = ("name", "urdf", "root_joint", "feet", "hip_frame", "actuated")
        missing = [k for k in required if k not in data]
        if missing:
            raise RobotError(f"{source} lacks required keys: {', '.join(missing)}")
        get = _Keys(data, source)
        feet = get.strings("feet")
        if len(feet) != 2:
            raise RobotError(f"{source}: 'feet' must name two frames, [stance, swing]")
        sym = get.table("symmetry")
        swap = _Keys(sym, source, "symmetry.").pairs("swap")
        negate = _Keys(sym, source, "symmetry.").strings("negate", ())
        parameters = get.table("parameters")
        contact = get.string("contact", "planar")
        if contact not in CONTACTS:
            raise RobotError(f"{source}: contact must be one of {', '.join(CONTACTS)}")
        root_joint = get.string("root_joint")
        if root_joint not in ROOT_JOINTS:
            raise RobotError(
                f"{source}: root_joint {root_joint!r} is not one of {', '.join(ROOT_JOINTS)}"
            )
        return cls(
            name=get.string("name"),
            urdf=resolve_urdf(get.string("urdf"), base, source),
            root_joint=root_joint,
            feet=tuple(feet),
            hip_frame=get.string("hip_frame"),
            actuated=tuple(get.strings("actuated")),
            contact=contact,
            swing_clearance=get.boolean("swing_clearance", False),
            clearance_height=get.number("clearance_height", 0.0),
            swap=swap,
            negate=tuple(negate),
            parameters={k: _Keys(parameters, source, "parameters.").number(k) for k in parameters},
            bounds=_bounds(get.table("bounds"), source),
            summary=get.string("summary", "", empty=True),
            nominal={
                k: _Keys(get.table("nominal"), source, "nominal.").number(k)
                for k in get.table("nominal")
            },
            armature=_armature(data, get.strings("actuated"), source),
            consistent_guess=get.boolean("consistent_guess", False),
            posture=_posture(get.table("posture"), source),
            raw=dict(data),
            source=source,
        )


def _armature(data: dict, actuated: list[str], source: str) -> dict[str, float]:
    """``armature``: one number for every actuated joint, or a table by joint name; kg m² >= 0."""
    value = data.get("armature", {})
    if not isinstance(value, dict):
        value = {name: value for name in actuated}
    out = {}
    for name, amount in value.items():
        try:
            out[name] = inputs.number(amount, f"{source}: armature.{name}")
        except inputs.InputError as exc:
            raise RobotError(str(exc)) from None
        if out[name] < 0:
            raise RobotError(
                f"{source}: armature.{name} must be >= 0 (a rotor inertia in kg m²), got {amount}"
            )
    return out


#: The keys of ``[posture]``: name -> what the value must be (angles in degrees).
POSTURE_KEYS = {
    "tilt": "an angle in degrees, 0 < tilt < 90",
    "yaw": "an angle in degrees, 0 < yaw < 90",
    "height": "[MIN, MAX] in m",
    "weight": "a weight >= 0",
    "acceleration": "a weight >= 0",
}


def _posture(table: dict, source: str) -> Posture:
    """The ``[posture]`` table, each key checked (see :func:`check_posture`)."""
    unknown = sorted(set(table) - set(POSTURE_KEYS))
    if unknown:
        raise RobotError(
            f"{source}: posture.{unknown[0]} is not a posture key; the keys are "
            + ", ".join(POSTURE_KEYS)
        )
    try:
        return check_posture(table, f"{source}: posture.")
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
        else:
            out[key] = inputs.number(value, name)
            if out[key] < 0:
                raise inputs.InputError(f"{name} must be a weight >= 0, got {out[key]:g}")
    return Posture(**out)


class _Keys:
    """Typed reads of one TOML table; a wrong type is a :class:`RobotError` naming file and key."""

    def __init__(self, data: dict, source: str, prefix: str = "") -> None:
        self.data, self.source, self.prefix = data, source, prefix

    def _fail(self, key: str, expected: str, value: Any) -> RobotError:
        text = repr(value)
        text = text if len(text) < 60 else text[:57] + "..."
        return RobotError(f"{self.source}: {self.prefix}{key} must be {expected}, got {text}")

    def string(self, key: str, default: str | None = None, empty: bool = False) -> str:
        value = self.data.get(key, default)
        if not isinstance(value, str) or (not value and not empty):
            raise self._fail(key, "a non-empty string" if not empty else "a string", value)
        return value

    def strings(self, key: str, default: tuple = ()) -> list[str]:
        value = self.data.get(key, list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise self._fail(key, "a list of names", value)
        return value

    def pairs(self, key: str) -> tuple[tuple[str, str], ...]:
        value = self.data.get(key, [])
        ok = isinstance(value, list) and all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) for n in p)
            for p in value
        )
        if not ok:
            raise self._fail(key, 'a list of name pairs, e.g. [["hip_a", "hip_b"]]', value)
        return tuple(tuple(p) for p in value)

    def table(self, key: str) -> dict:
        value = self.data.get(key, {})
        if not isinstance(value, dict):
            raise self._fail(key, "a table", value)
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise self._fail(key, "true or false", value)
        return value

    def number(self, key: str, default: float | None = None) -> float:
        try:
            return inputs.number(self.data.get(key, default), f"{self.source}: {self.prefix}{key}")
        except inputs.InputError as exc:
            raise RobotError(str(exc)) from None


def _bounds(b: dict, source: str) -> Bounds:
    """The ``[bounds]`` table, every value checked, errors naming the file and key."""

    def key(name: str, default: float) -> float:
        try:
            return inputs.positive(b.get(name, default), f"{source}: bounds.{name}")
        except inputs.InputError as exc:
            raise RobotError(str(exc)) from None

    try:
        step_time = inputs.step_time(
            b.get("step_time", list(Bounds().step_time)), f"{source}: bounds.step_time"
        )
        positions = _Keys(b, source, "bounds.").table("position")
        position = {
            k: inputs.pair(v, f"{source}: bounds.position.{k}") for k, v in positions.items()
        }
    except inputs.InputError as exc:
        raise RobotError(str(exc)) from None
    return Bounds(
        torque=key("torque", Bounds.torque),
        joint_velocity=key("joint_velocity", Bounds.joint_velocity),
        base_velocity=key("base_velocity", Bounds.base_velocity),
        step_time=step_time,
        friction=key("friction", Bounds.friction),
        position=position,
        given=frozenset(b),
    )
