"""URDF and xacro files to Pinocchio models: rendering, validation, physics checks, root joints.

Why validation before Pinocchio: its URDF parser says only "not a valid URDF model" for a joint that
points nowhere and crashes on some malformed files; yourdfpy and the checks here name the element
and the reason, and catch bodies no physics can move (negative masses, impossible inertias) before
any solve runs.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from gaitopt.inputs import is_number_text
from gaitopt.model.errors import RobotError

log = logging.getLogger(__name__)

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


def xacro_arguments(path: str | Path) -> set[str] | None:
    """The argument names a xacro file declares (``<xacro:arg name=...>``), with those of the
    files it includes by a plain path; None when they cannot all be known (an include through a
    substitution such as ``$(find ...)``, or a file that is not XML: rendering then says why)."""
    import xml.etree.ElementTree as ET

    found: set[str] = set()
    seen: set[Path] = set()
    todo = [Path(path)]
    while todo:
        file = todo.pop().resolve()
        if file in seen:
            continue
        seen.add(file)
        try:
            root = ET.parse(file).getroot()
        except (ET.ParseError, OSError):
            return None
        for element in root.iter():
            namespace, _, tag = str(element.tag).rpartition("}")
            if "ros.org/wiki/xacro" not in namespace:
                continue
            if tag == "arg" and element.get("name"):
                found.add(element.get("name"))
            elif tag == "include":
                name = element.get("filename", "")
                if "$" in name or not name:
                    return None
                todo.append(file.parent / name)
    return found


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
    _check_tree(root, source)
    try:
        yourdfpy.URDF.load(
            io.BytesIO(xml.encode()),
            build_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:
        raise RobotError(f"malformed {source}: {exc}") from exc


#: The joint types of the URDF format.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _check_tree(root, source: str) -> None:
    """Names given once, known joint types, and links that form one tree: what urdfdom refuses
    with only "not a valid URDF model" to Pinocchio's caller."""
    for kind in ("link", "joint"):
        seen: set[str | None] = set()
        for element in root.findall(kind):
            name = element.get("name")
            if name in seen:
                raise RobotError(f"malformed {source}: {kind} {name!r} is defined twice")
            seen.add(name)
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if kind not in JOINT_TYPES:
            raise RobotError(
                f"malformed {source}: joint {name!r} has type {kind!r}; URDF joint types are "
                + ", ".join(JOINT_TYPES)
            )
        child = joint.find("child").get("link")
        if child in parent_of:
            raise RobotError(
                f"malformed {source}: link {child!r} is the child of joints "
                f"{parent_of[child]!r} and {name!r}; a URDF's links form a tree"
            )
        parent_of[child] = name
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in parent_of]
    if len(roots) != 1:
        which = (
            f"{len(roots)} root links ({', '.join(map(repr, roots[:4]))})"
            if roots
            else "no root link"
        )
        raise RobotError(
            f"malformed {source}: it has {which}; every link but one must be the child of a "
            "joint, and the joints must not form a loop"
        )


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
                    if any(not float(x) > 0 for x in sizes if is_number_text(x)):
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
    return model_from_xml(xml, root_joint, str(urdf))


def model_from_xml(xml: str, root_joint: str = "fixed", source: str = "this URDF") -> pin.Model:
    """The Pinocchio model of URDF text. urdfdom, Pinocchio's parser, prints its reasons on the
    process's stderr; they are caught, logged (shown with ``gaitopt --verbose``) and put into the
    error's one line."""
    joint = root_joint_model(root_joint)
    with captured_stderr() as printed:
        try:
            if joint is None:
                return pin.buildModelFromXML(xml)
            return pin.buildModelFromXML(xml, joint, "root")
        except Exception as exc:
            failure = exc
    reasons = [line.strip().removeprefix("Error:").strip() for line in printed]
    reasons = [r for r in reasons if r and not r.startswith("at line ")]
    why = "; ".join(reasons) or " ".join(str(failure).split())
    raise RobotError(f"Pinocchio cannot build a model from {source}: {why}") from None


@contextlib.contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """The lines C and C++ code (urdfdom) writes to file descriptor 2 meanwhile, logged at INFO
    instead of printed. Why the descriptor: such code bypasses ``sys.stderr``."""
    lines: list[str] = []
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())
            for line in lines:
                log.info("%s", line)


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


def transmission_armature(xml: str, source: str = "URDF") -> dict[str, float]:
    """Reflected rotor inertia (kg m²) of each joint a ``<transmission>`` drives, where its
    actuator gives a rotor inertia: ``rotor_inertia × reduction²``.

    The rotor inertia is Drake's ``<drake:rotor_inertia value=.../>`` (or a ``<rotorInertia>``
    element); the reduction is ROS's ``<mechanicalReduction>`` (or Drake's ``<drake:gear_ratio
    value=.../>``), 1 if absent. Why only with a rotor inertia: a reduction alone says nothing
    about a rotor's inertia, and gaitopt invents no physics."""
    import xml.etree.ElementTree as ET

    out: dict[str, float] = {}
    for transmission in ET.fromstring(xml).iter("transmission"):
        joints = [j.get("name") for j in transmission.iter() if _local(j.tag) == "joint"]
        for actuator in (a for a in transmission.iter() if _local(a.tag) == "actuator"):
            values = {_local(e.tag): e.get("value", e.text) for e in actuator.iter()}
            inertia = values.get("rotor_inertia", values.get("rotorInertia"))
            if inertia is None:
                continue
            reduction = values.get("mechanicalReduction", values.get("gear_ratio", "1"))
            where = f"{source}: transmission {transmission.get('name')!r}"
            if not (is_number_text(str(inertia)) and is_number_text(str(reduction))):
                raise RobotError(f"{where}: rotor inertia and reduction must be numbers")
            if float(inertia) < 0:
                raise RobotError(f"{where}: rotor inertia must be >= 0, got {inertia}")
            for joint in joints:
                out[joint] = out.get(joint, 0.0) + float(inertia) * float(reduction) ** 2
    return out


def _local(tag: str) -> str:
    """An XML tag without its namespace or prefix (``{uri}gear_ratio``, ``drake:gear_ratio``)."""
    return tag.rsplit("}", 1)[-1].rsplit(":", 1)[-1]
