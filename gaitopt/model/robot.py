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

import difflib
import hashlib
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from gaitopt.inputs import is_number_text
from gaitopt.model.description import CONTACTS, RobotDescription
from gaitopt.model.errors import RobotError
from gaitopt.model.limits import placeholders, urdf_limits, warn_limits
from gaitopt.model.symmetry import check_mirror, check_reflection, q_index_of_v
from gaitopt.model.urdf import (
    ROOT_JOINTS,
    check_physics,
    model_from_xml,
    render_urdf,
    transmission_armature,
    validate_urdf,
    xacro_arguments,
)

#: How a user points a command or function to a gait's robot when its copy cannot be used.
POINT_TO_ROBOT = "point to its robot.toml with --robot PATH (robot= in Python)"


def urdf_checksum(xml: str) -> str:
    """The SHA-256 of a rendered URDF (hex): how a gait file's copy of its robot is checked."""
    return hashlib.sha256(xml.encode()).hexdigest()


def robots_dir() -> Path:
    """Where the shipped robots live (installed package data, or the source tree's ``robots/``)."""
    package = Path(__file__).resolve().parents[1]  # gaitopt/
    for candidate in (package / "robots", package.parent / "robots"):
        if candidate.is_dir():
            return candidate
    raise RobotError("gaitopt's robots/ folder is missing; reinstall gaitopt")


def shipped_robots() -> list[str]:
    """Names accepted by :func:`load_robot`."""
    return sorted(p.parent.name for p in robots_dir().glob("*/robot.toml"))


class Robot:
    """A Pinocchio model with its description: coordinates, actuation, symmetry and bounds as arrays."""

    def __init__(
        self,
        description: RobotDescription,
        parameters: dict[str, Any] | None = None,
        *,
        urdf_xml: str | None = None,
    ):
        """``urdf_xml``: the URDF already rendered with ``parameters`` (a robot rebuilt from a gait
        file's copy, :meth:`from_record`); by default it is rendered from ``description.urdf``."""
        unknown = sorted(set(parameters or {}) - set(description.parameters))
        if unknown:
            known = ", ".join(description.parameters) or "none"
            raise RobotError(
                f"robot {description.name!r} has no parameter {', '.join(unknown)}; "
                f"its parameters are: {known}"
            )
        self.description = description
        _check_arguments(description)
        self.parameters = {**description.parameters, **(parameters or {})}
        if urdf_xml is None:
            urdf_xml = render_urdf(description.urdf, self.parameters or None)
        self.urdf_xml = urdf_xml
        validate_urdf(self.urdf_xml, str(description.urdf))
        self.model = model_from_xml(self.urdf_xml, description.root_joint, str(description.urdf))
        self._check()
        self._set_armature()
        try:
            check_physics(self.urdf_xml, str(description.urdf))
        except RobotError as exc:
            given = ", ".join(f"{k}={v:g}" for k, v in (parameters or {}).items())
            raise RobotError(f"{exc}{f' (given {given})' if given else ''}") from None
        self._check_legs()
        self._check_mass_matrix()
        #: The URDF's joint limits, the defaults that robot.toml's [bounds] override.
        self.urdf_limits = urdf_limits(self.urdf_xml)
        self._warn_placeholder_limits()

    def _set_armature(self) -> None:
        """Rotor inertias into ``model.armature`` (so every algorithm, numeric and symbolic, sees
        them; the serialized model that keys the dynamics cache carries them): the description's
        ``armature`` if it has one, else what the URDF's transmissions give (see
        :func:`gaitopt.model.urdf.transmission_armature`)."""
        model = self.model
        armature = self.description.armature or transmission_armature(
            self.urdf_xml, str(self.description.urdf)
        )
        #: Where each joint's rotor inertia came from: "robot.toml", "URDF", or none.
        self.armature_source = (
            "robot.toml" if self.description.armature else "URDF" if armature else None
        )
        for name, value in armature.items():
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
            and is_number_text(mass.get("value", ""))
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

    # --- the copy a gait file carries ----------------------------------------------------------
    @cached_property
    def record(self) -> dict[str, Any]:
        """What a gait file carries of this robot, so that it can be drawn and measured wherever
        the file is read: the description as parsed (its URDF path made absolute), the rendered
        URDF and its SHA-256, the parameters and the description's path.

        Why the rendered URDF and not a path: a path breaks when the file moves to another
        machine or directory, and a xacro renders differently with other arguments. Meshes stay
        references (by path or ``package://`` URI, as the URDF gives them). A description that
        no longer matches what its ``robot.toml`` says (changed in memory with
        ``dataclasses.replace``) is left out: a copy must be the robot that was solved."""
        d = self.description
        record: dict[str, Any] = {
            "name": d.name,
            "source": d.source,
            "parameters": dict(self.parameters),
            "urdf": self.urdf_xml,
            "urdf_sha256": urdf_checksum(self.urdf_xml),
        }
        data = {**d.raw, "urdf": str(d.urdf)}
        try:
            faithful = bool(d.raw) and RobotDescription.from_dict(data, d.urdf.parent) == d
        except RobotError:
            faithful = False
        if faithful:
            record["description"] = data
        return record

    @classmethod
    def from_record(cls, record: dict[str, Any], where: str = "gait file") -> Robot:
        """The robot a :attr:`record` describes, with no file read (meshes aside); a
        :class:`RobotError` naming ``where`` if the copy is incomplete or damaged."""
        if not isinstance(record, dict) or not isinstance(record.get("description"), dict):
            raise RobotError(f"{where} carries no complete copy of its robot; {POINT_TO_ROBOT}")
        xml = record.get("urdf")
        if not isinstance(xml, str) or urdf_checksum(xml) != record.get("urdf_sha256"):
            raise RobotError(
                f"{where}: the copy of robot {record.get('name')!r} it carries is damaged "
                f"(its URDF checksum differs); {POINT_TO_ROBOT}"
            )
        try:
            data = record["description"]
            source = str(record.get("source") or data.get("name"))
            description = RobotDescription.from_dict(data, Path(str(data["urdf"])).parent, source)
            return cls(description, record.get("parameters") or {}, urdf_xml=xml)
        except (RobotError, KeyError, TypeError) as exc:
            raise RobotError(
                f"{where}: cannot rebuild the robot it carries ({exc}); {POINT_TO_ROBOT}"
            ) from None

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
    def _in_effect(self) -> dict[str, set[str]]:
        """Per kind, the joints whose URDF limit is used (robot.toml sets none for them)."""
        given, joints = self.description.bounds.given, set(self.coordinate_names)
        return {
            "effort": set() if "torque" in given else set(self.description.actuated),
            "velocity": set() if "joint_velocity" in given else joints,
            "position": joints - set(self.description.bounds.position),
        }

    def _warn_placeholder_limits(self) -> None:
        """One warning line for URDF limits in effect that look like placeholders (see
        :mod:`gaitopt.model.limits`): a bound that binds nothing should not pass unseen."""
        g = float(np.linalg.norm(self.model.gravity.linear))
        holding = self.total_mass * g * leg_length(self)
        found = placeholders(self.urdf_limits, self._in_effect(), holding)
        warn_limits(self.name, self.description.source or str(self.description.urdf), found)

    def position_bounds(
        self, overrides: dict[str, tuple[float, float]] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position bounds: the URDF's, replaced by the description's and then
        by ``overrides``, by name."""
        lo, hi = np.full(self.nq, -np.inf), np.full(self.nq, np.inf)
        defaults = {
            **{k: v for k, v in self.urdf_limits.position.items() if k in self.coordinate_names},
            **self.description.bounds.position,
        }
        if self.description.posture.height is not None:  # [posture] height: base_z's bounds
            defaults["base_z"] = self.description.posture.height
        for name, (a, b) in {**defaults, **(overrides or {})}.items():
            i = self.config_index(name)
            lo[i], hi[i] = a, b
        return lo, hi

    @cached_property
    def torque_limits(self) -> np.ndarray:
        """Each actuator's torque limit (nu,): robot.toml's ``bounds.torque`` if it sets one,
        else the URDF's effort limit, else the default."""
        b = self.description.bounds
        effort = {} if "torque" in b.given else self.urdf_limits.effort
        return np.array([effort.get(name, b.torque) for name in self.description.actuated])

    def config_index(self, coordinate: str) -> int:
        """Configuration index of a named coordinate (differs from :meth:`index` after a
        quaternion; a free-flyer's angular rates have none and are refused)."""
        i = self.index(coordinate)
        if self.nq == self.nv:
            return i
        if coordinate in ("base_wx", "base_wy", "base_wz"):
            raise RobotError(f"{coordinate!r} is a velocity coordinate; bound the joints instead")
        return q_index_of_v(self.model)[i]

    def velocity_bounds(self, joint_limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Symmetric velocity bounds; ``joint_limit`` replaces every joint's limit, which is
        otherwise robot.toml's ``bounds.joint_velocity`` if it sets one, else the URDF's."""
        b = self.description.bounds
        urdf = {} if "joint_velocity" in b.given else self.urdf_limits.velocity
        root_nv = 0 if self.description.root_joint == "fixed" else self.model.joints[1].nv
        base = set(self.coordinate_names[:root_nv])

        def limit(name: str) -> float:
            if name in base:
                return b.base_velocity
            return joint_limit if joint_limit is not None else urdf.get(name, b.joint_velocity)

        limits = np.array([limit(n) for n in self.coordinate_names])
        return -limits, limits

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
        check_mirror(self, f"robot {d.name!r}")
        check_reflection(self, d.source or f"robot {d.name!r}")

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
    def swing_hip(self) -> str:
        """The frame at the swing leg's hip, where the swing leg's angle is measured from.

        It is the joint nearest the root on the swing foot's chain that the stance foot's chain
        does not share (the leg's first joint), unless that joint sits at the hip frame (the
        compass, the five-link walker): then the hip frame itself, so the study's swing angle is
        unchanged. Why not the hip frame of a 3D robot: a pelvis centre sits half a hip width
        from either hip, and tipping the pelvis moves it against the foot without moving the leg
        (measured: swing-velocity held the pelvis-to-toe angle constant, cost 5e-15)."""
        model, d = self.model, self.description
        joint = leg_root(self, d.feet[1])
        if joint is None:
            return d.hip_frame
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        hip = data.oMf[model.getFrameId(d.hip_frame)].translation
        if np.linalg.norm(data.oMi[joint].translation - hip) < 1e-9:
            return d.hip_frame
        return model.names[joint]

    @cached_property
    def swing_reach(self) -> float:
        """The swing leg's length from :attr:`swing_hip` to the swing foot along its chain (the
        joints' offsets summed): the longest the hip-to-foot vector can be."""
        model, d = self.model, self.description
        foot = model.frames[model.getFrameId(d.feet[1])]
        root = leg_root(self, d.feet[1])
        length = float(np.linalg.norm(foot.placement.translation))
        joint = foot.parentJoint
        while root is not None and joint != root and joint > 0:
            length += float(np.linalg.norm(model.jointPlacements[joint].translation))
            joint = model.parents[joint]
        return length

    @cached_property
    def swing_leg_rigid(self) -> bool:
        """Whether the swing foot is fixed to the body its leg's first joint moves (no joint
        between :attr:`swing_hip` and the foot: the compass): the hip-to-foot vector then keeps
        its length, and the swing leg's angle is the study's ``atan2`` of it."""
        foot = self.model.frames[self.model.getFrameId(self.description.feet[1])]
        root = leg_root(self, self.description.feet[1])
        return root is None or foot.parentJoint == root

    @cached_property
    def dynamics(self):
        """The robot's :class:`gaitopt.model.dynamics.SymbolicDynamics` (generated or cached)."""
        from gaitopt.model.dynamics import symbolic_dynamics

        return symbolic_dynamics(self.model)


def _check_arguments(description: RobotDescription) -> None:
    """Every ``[parameters]`` name is an argument of the xacro file: xacro ignores an argument
    it does not declare, so a misspelt one would silently leave the robot unchanged."""
    urdf = description.urdf
    declared = xacro_arguments(urdf) if urdf.name.endswith(".xacro") and urdf.is_file() else None
    unknown = sorted(set(description.parameters) - (declared or set()))
    if declared is None or not unknown:
        return
    close = difflib.get_close_matches(unknown[0], sorted(declared), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise RobotError(
        f"{description.source or repr(description.name)}: [parameters] {unknown[0]} is not an "
        f"argument of {urdf.name}{hint}; its arguments are: {', '.join(sorted(declared))}"
    )


def _chain(model: pin.Model, frame: str) -> list[int]:
    """The joints from ``frame``'s parent joint up to the root (universe excluded)."""
    joint, out = model.frames[model.getFrameId(frame)].parentJoint, []
    while joint > 0:
        out.append(joint)
        joint = model.parents[joint]
    return out


def leg_root(robot, foot: str) -> int | None:
    """The first joint of ``foot``'s leg: the joint nearest the root on its chain that the other
    foot's chain does not share (None if the feet share every joint)."""
    other = next(f for f in robot.description.feet if f != foot)
    shared = set(_chain(robot.model, other))
    own = [j for j in _chain(robot.model, foot) if j not in shared]
    return own[-1] if own else None


def leg_length(robot) -> float:
    """Distance from the hip frame to a foot along the kinematic chain (joint offsets summed)."""
    model = robot.model
    foot = model.frames[model.getFrameId(robot.description.feet[1])]
    hip = model.frames[model.getFrameId(robot.description.hip_frame)]
    length = float(np.linalg.norm(foot.placement.translation))
    joint = foot.parentJoint
    while joint > hip.parentJoint and joint > 0:
        length += float(np.linalg.norm(model.jointPlacements[joint].translation))
        joint = model.parents[joint]
    return length


def pendulum_step_time(robot) -> float:
    """About the swing period of the legs as pendulums, 2 sqrt(L / g): a fast step's time."""
    g = float(np.linalg.norm(robot.model.gravity.linear))
    return 2.0 * np.sqrt(leg_length(robot) / g)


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
