"""A robot: a URDF plus the small description a gait problem needs (feet, symmetry, actuation, bounds).

Why a description beside the URDF: a URDF says what the body is, not how it walks. Which frames are
feet, which joints are driven, how the left/right symmetry relabels the state at each step and what the
default limits are, are facts about the walker, kept as data (``robots/<name>/robot.toml``) so that no
robot-specific equation ever appears in the formulation code.

Parametric robots are xacro files: ``load_robot("compass", leg_length=1.2)`` renders the URDF with that
argument. yourdfpy validates every URDF before Pinocchio sees it, so a malformed file gets a readable
error instead of a parser crash.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import tomllib

#: Coordinates a root joint adds, in Pinocchio's order (all are also velocity coordinates).
ROOT_JOINTS: dict[str, tuple[str, ...]] = {
    "fixed": (),
    "sagittal-translation": ("base_x", "base_z"),
    "sagittal": ("base_x", "base_z", "base_pitch"),
    "floating-euler": ("base_x", "base_y", "base_z", "base_yaw", "base_pitch", "base_roll"),
    "free-flyer": ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"),
}
_ROOT_PARTS = {
    "base_x": pin.JointModelPX,
    "base_y": pin.JointModelPY,
    "base_z": pin.JointModelPZ,
    "base_yaw": pin.JointModelRZ,
    "base_pitch": pin.JointModelRY,
    "base_roll": pin.JointModelRX,
}
CONTACTS = {"planar": (0, 2), "point": (0, 1, 2)}  # world axes of the foot's reaction force


class RobotError(ValueError):
    """A robot, URDF or description that cannot be used; the message says what and how to fix it."""


def robots_dir() -> Path:
    """Where the shipped robots live (installed package data, or the source tree's ``robots/``)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "robots", here.parent / "robots"):
        if candidate.is_dir():
            return candidate
    raise RobotError("gaitopt's robots/ folder is missing; reinstall gaitopt")


def shipped_robots() -> list[str]:
    """Names accepted by :func:`load_robot`."""
    return sorted(p.parent.name for p in robots_dir().glob("*/robot.toml"))


def root_joint_model(kind: str) -> pin.JointModel | None:
    """The Pinocchio joint that attaches a URDF's root link to the world."""
    if kind not in ROOT_JOINTS:
        raise RobotError(f"unknown root joint {kind!r}; choose one of {', '.join(ROOT_JOINTS)}")
    if kind == "fixed":
        return None
    if kind == "free-flyer":
        return pin.JointModelFreeFlyer()
    composite = pin.JointModelComposite()
    for coordinate in ROOT_JOINTS[kind]:
        composite.addJoint(_ROOT_PARTS[coordinate]())
    return composite


def render_urdf(path: str | Path, parameters: dict[str, Any] | None = None) -> str:
    """The URDF text of ``path``; ``.xacro`` files are expanded with ``parameters`` as arguments."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"URDF file not found: {path}")
    if path.name.endswith(".xacro"):
        import xacro

        mappings = {k: repr(float(v)) for k, v in (parameters or {}).items()}
        try:
            return xacro.process_file(str(path), mappings=mappings).toxml()
        except Exception as exc:  # xacro raises its own XacroException and xml errors
            raise RobotError(f"cannot expand xacro file {path}: {exc}") from exc
    if parameters:
        raise RobotError(f"{path} is a plain URDF; parameters {sorted(parameters)} need a .xacro")
    try:
        return path.read_text()
    except UnicodeDecodeError:
        raise RobotError(f"malformed URDF {path}: not a text file (not UTF-8)") from None


def validate_urdf(xml: str, source: str = "URDF") -> None:
    """Raise :class:`RobotError` naming the problem if ``xml`` is not a usable URDF.

    Why three checks: the XML parser gives the line and column of a syntax error; the link names
    catch a joint that points nowhere (Pinocchio only says "not a valid URDF model"); yourdfpy then
    checks the URDF schema itself.
    """
    import xml.etree.ElementTree as ET

    import yourdfpy

    if not xml.strip():
        raise RobotError(f"malformed {source}: the file is empty")
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise RobotError(f"malformed {source}: not well-formed XML ({exc})") from exc
    if root.tag != "robot":
        raise RobotError(f"malformed {source}: the root element is <{root.tag}>, not <robot>")
    # Only the model's own <link>/<joint> children: ROS URDFs also nest <joint> elements (without
    # parent or child) in <transmission> blocks, which are not part of the kinematic tree.
    links = {link.get("name") for link in root.findall("link")}
    if not links:
        raise RobotError(f"{source} has no links")
    for joint in root.findall("joint"):
        for end in ("parent", "child"):
            element = joint.find(end)
            name = None if element is None else element.get("link")
            if name not in links:
                raise RobotError(
                    f"malformed {source}: joint {joint.get('name')!r} has {end} link {name!r}, "
                    f"which is not among the links ({', '.join(sorted(links))})"
                )
    try:
        yourdfpy.URDF.load(
            io.BytesIO(xml.encode()),
            build_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:
        raise RobotError(f"malformed {source}: {exc}") from exc


#: URDF geometry sizes that must be positive (a negative length renders and solves, but is nonsense).
_GEOMETRY_SIZES = {
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
}


def check_physics(xml: str, source: str = "URDF") -> None:
    """Raise :class:`RobotError` naming the link for a body no physics can move: a mass <= 0, an
    inertia that is not positive semi-definite (or breaks the triangle inequality of its principal
    moments), or a geometry of non-positive size.

    Why before any solve: a negative mass makes the dynamics unbounded (the verification's
    integration then never ends) and a zero mass makes the mass matrix singular; the solver's own
    errors name neither the link nor the cause. A point mass (zero inertia) is fine.
    """
    import xml.etree.ElementTree as ET

    root = ET.fromstring(xml)
    for link in root.iter("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        if inertial is not None:
            _check_inertial(inertial, f"{source}: link {name!r}")
        for element in (*link.iter("visual"), *link.iter("collision")):
            geometry = element.find("geometry")
            for shape in () if geometry is None else list(geometry):
                for attr in _GEOMETRY_SIZES.get(shape.tag, ()):
                    value = _float_attr(shape, attr, f"{source}: link {name!r} {shape.tag}")
                    if value is not None and not value > 0:
                        raise RobotError(
                            f"{source}: link {name!r} has a {shape.tag} {attr} of {value:g}; "
                            "sizes must be > 0 (check the robot's parameters)"
                        )
                if shape.tag == "box":
                    sizes = (shape.get("size") or "").split()
                    if any(not float(x) > 0 for x in sizes if _is_number(x)):
                        raise RobotError(
                            f"{source}: link {name!r} has a box of size {' '.join(sizes)}; "
                            "sizes must be > 0"
                        )


def _check_inertial(inertial, where: str) -> None:
    mass_element = inertial.find("mass")
    mass = None if mass_element is None else _float_attr(mass_element, "value", f"{where} mass")
    if mass is not None and not mass >= 0:
        raise RobotError(
            f"{where} has mass {mass:g} kg; masses must be >= 0 (and the robot's mass matrix "
            "positive definite)"
        )
    element = inertial.find("inertia")
    if element is None:
        return
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = {k: _float_attr(element, k, f"{where} inertia") or 0.0 for k in keys}
    matrix = np.array(
        [
            [values["ixx"], values["ixy"], values["ixz"]],
            [values["ixy"], values["iyy"], values["iyz"]],
            [values["ixz"], values["iyz"], values["izz"]],
        ]
    )
    moments = np.linalg.eigvalsh(matrix)
    scale = max(1.0, float(np.abs(moments).max()))
    tol = 1e-9 * scale
    if moments.min() < -tol or 2 * moments.max() > moments.sum() + tol:
        raise RobotError(
            f"{where} has an inertia that no rigid body has (principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)}); it must be positive semi-definite with "
            "each moment at most the sum of the other two"
        )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _float_attr(element, attr: str, where: str) -> float | None:
    text = element.get(attr)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise RobotError(f"{where}: {attr}={text!r} is not a number") from None


def load_model(
    urdf: str | Path, root_joint: str = "fixed", parameters: dict[str, Any] | None = None
) -> pin.Model:
    """A Pinocchio model of a URDF (or xacro) file, attached to the world by ``root_joint``."""
    xml = render_urdf(urdf, parameters)
    validate_urdf(xml, str(urdf))
    return model_from_xml(xml, root_joint)


def model_from_xml(xml: str, root_joint: str = "fixed") -> pin.Model:
    joint = root_joint_model(root_joint)
    try:
        if joint is None:
            return pin.buildModelFromXML(xml)
        return pin.buildModelFromXML(xml, joint, "root")
    except Exception as exc:
        raise RobotError(f"Pinocchio cannot build a model from this URDF: {exc}") from exc


EXAMPLE_ROBOT_DATA = "example-robot-data:"


def resolve_urdf(urdf: str, base: Path, source: str = "description") -> Path:
    """A description's ``urdf``: a path relative to it, or ``example-robot-data:<path>`` for a file
    of the installed example-robot-data package (referenced, never copied)."""
    if not urdf.startswith(EXAMPLE_ROBOT_DATA):
        return (base / urdf).resolve()
    relative = urdf[len(EXAMPLE_ROBOT_DATA) :].lstrip("/")
    try:
        from example_robot_data.robots_loader import getModelPath

        root = Path(getModelPath(relative))
    except ImportError:
        raise RobotError(
            f"{source} uses {urdf!r}: install example-robot-data (pip install example-robot-data)"
        ) from None
    except OSError as exc:  # getModelPath raises IOError when the file is in no known folder
        raise RobotError(f"{source}: {urdf!r} is not in example-robot-data ({exc})") from None
    return (root / relative).resolve()


@dataclass(frozen=True)
class Bounds:
    """Default limits of a gait problem; every one can be overridden per problem."""

    torque: float = 50.0
    joint_velocity: float = 10.0
    base_velocity: float = 10.0
    step_time: tuple[float, float] = (0.2, 3.0)
    friction: float = 0.7
    position: dict[str, tuple[float, float]] = field(default_factory=dict)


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
    #: motion (see :func:`gaitopt.guess.consistent_efforts`) instead of zeros and the weight on
    #: the stance foot. Off by default: measured, it helps the core prototype (cold start 151 ->
    #: 50 IPOPT iterations) but not Bolt (61 -> 114) or the compass (about even).
    consistent_guess: bool = False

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
        )


def _armature(data: dict, actuated: list[str], source: str) -> dict[str, float]:
    """``armature``: one number for every actuated joint, or a table by joint name; kg m² >= 0."""
    from gaitopt import inputs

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
        from gaitopt import inputs

        try:
            return inputs.number(self.data.get(key, default), f"{self.source}: {self.prefix}{key}")
        except inputs.InputError as exc:
            raise RobotError(str(exc)) from None


def _bounds(b: dict, source: str) -> Bounds:
    """The ``[bounds]`` table, every value checked, errors naming the file and key."""
    from gaitopt import inputs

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
    )


class Robot:
    """A Pinocchio model with its description: coordinates, actuation, symmetry and bounds as arrays."""

    def __init__(self, description: RobotDescription, parameters: dict[str, Any] | None = None):
        unknown = sorted(set(parameters or {}) - set(description.parameters))
        if unknown:
            known = ", ".join(description.parameters) or "none"
            raise RobotError(
                f"robot {description.name!r} has no parameter {', '.join(unknown)}; "
                f"its parameters are: {known}"
            )
        self.description = description
        self.parameters = {**description.parameters, **(parameters or {})}
        overrides = {k: v for k, v in self.parameters.items()}
        self.urdf_xml = render_urdf(description.urdf, overrides if overrides else None)
        validate_urdf(self.urdf_xml, str(description.urdf))
        self.model = model_from_xml(self.urdf_xml, description.root_joint)
        self._check()
        self._set_armature()
        try:
            check_physics(self.urdf_xml, str(description.urdf))
        except RobotError as exc:
            given = ", ".join(f"{k}={v:g}" for k, v in (parameters or {}).items())
            raise RobotError(f"{exc}{f' (given {given})' if given else ''}") from None
        self._check_legs()
        self._check_mass_matrix()

    def _set_armature(self) -> None:
        """The description's rotor inertias into ``model.armature`` (so every algorithm, numeric
        and symbolic, sees them; the serialized model that keys the dynamics cache carries them)."""
        model = self.model
        for name, value in self.description.armature.items():
            if not model.existJointName(name) or model.getJointId(name) == 0:  # 0: universe
                joints = ", ".join(n for n in model.names[1:] if n != "root")
                raise RobotError(
                    f"robot {self.name!r}: armature names joint {name!r}, which is not in the "
                    f"URDF; its joints are: {joints}"
                )
            joint = model.joints[model.getJointId(name)]
            model.armature[joint.idx_v : joint.idx_v + joint.nv] = value

    def _check_mass_matrix(self) -> None:
        """Massless links are fine (feet, frames), dynamics without a solution are not: the mass
        matrix on the motions the stance foot allows (its null space) must be positive definite.
        Checked at the neutral pose, naming the massless bodies."""
        model = self.model
        data = model.createData()
        q = pin.neutral(model)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        stance = model.getFrameId(self.description.feet[0])
        J = pin.computeFrameJacobian(model, data, q, stance, pin.LOCAL_WORLD_ALIGNED)
        J = J[list(self.contact_axes), :]
        _, sv, vt = np.linalg.svd(J)
        Z = vt[int(np.sum(sv > 1e-9)) :].T  # the motions that keep the stance foot still
        eigenvalues = np.linalg.eigvalsh(Z.T @ M @ Z) if Z.size else np.ones(1)
        if eigenvalues.min() > 1e-9 * max(1.0, float(np.abs(eigenvalues).max())):
            return
        import xml.etree.ElementTree as ET

        massless = [
            f"link {link.get('name')!r} has mass 0 kg"
            for link in ET.fromstring(self.urdf_xml).iter("link")
            if (mass := link.find("inertial/mass")) is not None
            and _is_number(mass.get("value", ""))
            and float(mass.get("value")) == 0.0
        ]
        given = ", ".join(f"{k}={v:g}" for k, v in self.parameters.items())
        raise RobotError(
            f"{self.description.urdf}: the mass matrix is singular"
            + (f" ({'; '.join(massless)})" if massless else "")
            + f"; give the moving links mass (parameters: {given or 'none'})"
        )

    @property
    def name(self) -> str:
        return self.description.name

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.model.nq}, nv={self.model.nv}, nu={self.nu})"

    # --- coordinates -------------------------------------------------------------------------
    @cached_property
    def coordinate_names(self) -> list[str]:
        """One name per velocity coordinate: root coordinates, then each joint's."""
        names = list(ROOT_JOINTS[self.description.root_joint])
        if self.description.root_joint == "free-flyer":
            names = [*names[:3], "base_wx", "base_wy", "base_wz"]
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            name = self.model.names[joint_id]
            if name == "root" and self.description.root_joint != "fixed":
                continue
            names += [name] if joint.nv == 1 else [f"{name}_{i}" for i in range(joint.nv)]
        return names

    def index(self, coordinate: str) -> int:
        """Velocity index of a named coordinate (a joint name or a base coordinate)."""
        try:
            return self.coordinate_names.index(coordinate)
        except ValueError:
            raise RobotError(
                f"robot {self.name!r} has no coordinate {coordinate!r}; "
                f"its coordinates are: {', '.join(self.coordinate_names)}"
            ) from None

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nu(self) -> int:
        return len(self.description.actuated)

    @property
    def total_mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def ncontact(self) -> int:
        return len(CONTACTS[self.description.contact])

    @property
    def contact_axes(self) -> tuple[int, ...]:
        return CONTACTS[self.description.contact]

    @property
    def forward_index(self) -> int:
        """The base coordinate shifted by one step length at each step."""
        return self.index("base_x")

    @cached_property
    def actuation(self) -> np.ndarray:
        """B (nv × nu): generalized force of each actuator."""
        selection = np.zeros((self.nv, self.nu))
        for k, joint in enumerate(self.description.actuated):
            selection[self.index(joint), k] = 1.0
        return selection

    @cached_property
    def symmetry(self) -> np.ndarray:
        """S (nv × nv), a signed permutation: the state seen with the legs' roles swapped."""
        perm = np.arange(self.nv)
        for left, right in self.description.swap:
            i, j = self.index(left), self.index(right)
            perm[i], perm[j] = j, i
        sign = np.ones(self.nv)
        for name in self.description.negate:
            sign[self.index(name)] = -1.0
        return np.diag(sign)[perm]

    # --- bounds ------------------------------------------------------------------------------
    def position_bounds(
        self, overrides: dict[str, tuple[float, float]] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position bounds: the description's, with ``overrides`` by name."""
        lo, hi = np.full(self.nq, -np.inf), np.full(self.nq, np.inf)
        for name, (a, b) in {**self.description.bounds.position, **(overrides or {})}.items():
            i = self.config_index(name)
            lo[i], hi[i] = a, b
        return lo, hi

    def config_index(self, coordinate: str) -> int:
        """Configuration index of a named coordinate (differs from :meth:`index` after a
        quaternion; a free-flyer's angular rates have none and are refused)."""
        from gaitopt.configuration import _q_index_of_v

        i = self.index(coordinate)
        if self.nq == self.nv:
            return i
        if coordinate in ("base_wx", "base_wy", "base_wz"):
            raise RobotError(f"{coordinate!r} is a velocity coordinate; bound the joints instead")
        return _q_index_of_v(self.model)[i]

    def velocity_bounds(self, joint_limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Symmetric velocity bounds; ``joint_limit`` replaces the joints' default limit."""
        b = self.description.bounds
        joint = b.joint_velocity if joint_limit is None else joint_limit
        root_nv = 0 if self.description.root_joint == "fixed" else self.model.joints[1].nv
        base = set(self.coordinate_names[:root_nv])
        limit = np.array([b.base_velocity if n in base else joint for n in self.coordinate_names])
        return -limit, limit

    # --- checks ------------------------------------------------------------------------------
    def _check(self) -> None:
        d = self.description
        frames = [f.name for f in self.model.frames]
        for frame in (*d.feet, d.hip_frame):
            if frame not in frames:
                raise RobotError(
                    f"robot {d.name!r}: frame {frame!r} is not in the URDF; frames are: "
                    + ", ".join(frames)
                )
        for joint in d.actuated:
            self.index(joint)
        for pair in d.swap:
            for name in pair:
                self.index(name)
        for name in (*d.negate, *d.bounds.position, *d.nominal):
            self.index(name)
        if d.root_joint != "fixed" and "base_x" not in self.coordinate_names:
            raise RobotError(f"robot {d.name!r}: a walking robot needs a root joint with base_x")
        from gaitopt.configuration import check_mirror

        check_mirror(self, f"robot {d.name!r}")

    def _check_legs(self) -> None:
        """A foot at the hip (a zero-length leg) cannot take a step: refuse it before any solve."""
        d = self.description
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, pin.neutral(self.model))
        hip = data.oMf[self.model.getFrameId(d.hip_frame)].translation
        for foot in d.feet:
            length = float(np.linalg.norm(data.oMf[self.model.getFrameId(foot)].translation - hip))
            if not length > 1e-6:
                raise RobotError(
                    f"robot {d.name!r}: foot {foot!r} is at the hip frame {d.hip_frame!r} "
                    f"(leg length {length:g} m); a walking robot needs legs of positive length"
                )

    @cached_property
    def dynamics(self):
        """The robot's :class:`gaitopt.dynamics.SymbolicDynamics` (generated or cached)."""
        from gaitopt.dynamics import symbolic_dynamics

        return symbolic_dynamics(self.model)


def load_robot(robot: str | Path | Robot, **parameters: float) -> Robot:
    """A shipped robot by name (``"compass"``, ``"five_link"``), or a path to a ``robot.toml``.

    Keyword arguments set the robot's xacro parameters, e.g. ``load_robot("compass", leg_mass=4)``.
    """
    if isinstance(robot, Robot):
        if parameters:
            return Robot(robot.description, {**robot.parameters, **parameters})
        return robot
    path = Path(robot)
    if path.suffix == ".toml" or path.is_file():
        return Robot(RobotDescription.from_toml(path), parameters)
    if str(robot) in shipped_robots():
        return Robot(
            RobotDescription.from_toml(robots_dir() / str(robot) / "robot.toml"), parameters
        )
    raise RobotError(
        f"unknown robot {str(robot)!r}: give a shipped name ({', '.join(shipped_robots())}) "
        "or the path to a robot.toml that names its URDF"
    )
