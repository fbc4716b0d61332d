"""A URDF's joint limits (position, velocity, effort), and which of them look like placeholders.

Why the URDF's limits are the defaults: a robot's URDF states what its joints can do, and a user
who brings one expects a solver to respect it (Crocoddyl, Drake and TOWR read them). ``robot.toml``
``[bounds]`` overrides them (``torque`` and ``joint_velocity`` for every joint, ``[bounds.position]``
per joint); where neither says anything, :class:`gaitopt.model.description.Bounds`' defaults
apply. Many published URDFs carry placeholder limits (ODRI Bolt's effort 1000 N m and velocity
1000 rad/s, ±10 rad of range); they are used as given, and named in one warning line so that a
user sees a torque bound that binds nothing.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

#: An effort limit above this many times the torque that holds the robot's whole weight at a
#: leg's length is taken for a placeholder (Bolt's 1000 N m is 900 times it).
EFFORT_PLACEHOLDER = 10.0
#: A joint speed above this (rad/s, about 950 rpm at the joint) is taken for a placeholder.
VELOCITY_PLACEHOLDER = 100.0
#: A revolute range wider than a full turn bounds nothing: a placeholder.
RANGE_PLACEHOLDER = 2.0 * math.pi


class LimitWarning(UserWarning):
    """A URDF limit in effect that looks like a placeholder, or one that cannot be used."""


@dataclass(frozen=True)
class JointLimits:
    """The limits a URDF gives, by joint name (joints without a ``<limit>`` are absent)."""

    position: dict[str, tuple[float, float]] = field(default_factory=dict)
    velocity: dict[str, float] = field(default_factory=dict)
    effort: dict[str, float] = field(default_factory=dict)
    #: Limits given that cannot be used (a zero effort or velocity, an empty range):
    #: (kind, joint, in words), kind one of "effort", "velocity", "position".
    unusable: tuple[tuple[str, str, str], ...] = ()
    #: Which joints are revolute (their ranges are angles).
    revolute: frozenset[str] = frozenset()


def urdf_limits(xml: str) -> JointLimits:
    """The ``<limit>`` of every revolute, continuous and prismatic joint of a URDF.

    A continuous joint has no position limit (its ``lower``/``upper`` are ignored, as the URDF
    specification says); a zero or negative effort or velocity, or ``lower >= upper``, is no limit
    (often written as a placeholder): it is reported in ``unusable`` and the default applies."""
    position, velocity, effort, unusable, revolute = {}, {}, {}, [], set()
    for joint in ET.fromstring(xml).findall("joint"):
        kind, name, limit = joint.get("type"), joint.get("name"), joint.find("limit")
        if kind not in ("revolute", "continuous", "prismatic") or limit is None:
            continue
        if kind != "prismatic":
            revolute.add(name)
        values = {k: _number(limit.get(k)) for k in ("lower", "upper", "effort", "velocity")}
        for key, store in (("effort", effort), ("velocity", velocity)):
            value = values[key]
            if value is not None and value > 0:
                store[name] = value
            elif value is not None:
                unusable.append((key, name, f"{key} {value:g} of {name}"))
        lower, upper = values["lower"], values["upper"]
        if kind != "continuous" and lower is not None and upper is not None:
            if lower < upper:
                position[name] = (lower, upper)
            else:
                unusable.append(("position", name, f"range [{lower:g}, {upper:g}] of {name}"))
    return JointLimits(position, velocity, effort, tuple(unusable), frozenset(revolute))


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else None
    except ValueError:
        return None
    return value if value is None or math.isfinite(value) else None


def placeholders(
    limits: JointLimits,
    in_effect: dict[str, set[str]],
    holding_torque: float,
) -> list[str]:
    """The limits in effect (``in_effect``: kind -> joint names whose URDF limit would be used)
    that look like placeholders or cannot be used, each kind in words (``holding_torque``: m g L
    of the robot, N m)."""
    out = [text for kind, name, text in limits.unusable if name in in_effect.get(kind, ())]
    if out:
        out = ["ignored, so the defaults apply: " + ", ".join(out)]
    groups = (
        ("effort", limits.effort, lambda v: v > EFFORT_PLACEHOLDER * holding_torque, "N m"),
        ("velocity", limits.velocity, lambda v: v > VELOCITY_PLACEHOLDER, "rad/s"),
    )
    for kind, values, suspicious, unit in groups:
        names = sorted(n for n in in_effect.get(kind, ()) if n in values and suspicious(values[n]))
        if names:
            shown = sorted({values[n] for n in names})
            out.append(f"{kind} {'/'.join(f'{v:g}' for v in shown)} {unit} of {_names(names)}")

    def span(name: str) -> float:
        lower, upper = limits.position[name]
        return upper - lower

    wide = sorted(
        n
        for n in in_effect.get("position", ())
        if n in limits.position and n in limits.revolute and span(n) > RANGE_PLACEHOLDER
    )
    if wide:
        ranges = sorted({limits.position[n] for n in wide})
        text = "/".join(f"[{a:g}, {b:g}]" for a, b in ranges)
        out.append(f"range {text} rad of {_names(wide)} (more than a turn)")
    return out


def _names(names: list[str]) -> str:
    return (
        ", ".join(names) if len(names) <= 4 else f"{', '.join(names[:3])} and {len(names) - 3} more"
    )


def warn_limits(robot_name: str, source: str, found: list[str]) -> None:
    """One warning line naming the placeholder (and unusable) URDF limits in effect."""
    if found:
        warnings.warn(
            f"robot {robot_name!r} ({source}): URDF limits that look like placeholders: "
            + "; ".join(found)
            + " (set bounds.torque, bounds.joint_velocity or [bounds.position] in robot.toml)",
            LimitWarning,
            stacklevel=3,
        )
