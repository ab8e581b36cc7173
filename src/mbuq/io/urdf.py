"""Reading URDF files into a :class:`~mbuq.model.robot.RobotDescription`.

Only what the equations need is read: links with their ``<inertial>``, joints
with ``<origin>``, ``<axis>``, ``<parent>`` and ``<child>``. Meshes, visuals,
collisions, limits and simulator extensions are ignored (never opened). The
file must describe a fixed-base robot whose movable joints (revolute,
continuous, prismatic) lie on one path from the root link; fixed joints may
hang anywhere (tool frames, sensors, a closed gripper). Refused, with a
:class:`~mbuq.errors.ProblemFileError` naming the file and the element:
floating and planar joints, mimic joints, branching movable joints, cycles,
several roots, unknown links, non-finite numbers, a zero axis, and any
document type declaration (entities are never expanded: a URDF needs none).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import ProblemFileError
from ..model.robot import MAX_MAGNITUDE, MOVABLE, Inertial, Joint, Link, RobotDescription
from .text_file import read_text

__all__ = ["read_urdf", "parse_urdf", "MAX_URDF_BYTES"]

#: Largest URDF accepted (the robots of example-robot-data are below 150 KB with all
#: their visual elements).
MAX_URDF_BYTES = 20 * 2**20


def read_urdf(path, shown: str | None = None) -> RobotDescription:
    """Read the URDF file ``path``; messages name it as ``shown`` (default: ``path``)."""
    shown = str(path) if shown is None else shown
    text = read_text(path, shown, "URDF file", MAX_URDF_BYTES)
    return parse_urdf(text, shown)


def parse_urdf(text: str, source: str = "<urdf>") -> RobotDescription:
    """Parse URDF text; ``source`` names it in messages."""
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ProblemFileError(f"{source}: document type declarations and entities are not "
                               "accepted in a URDF file (they are never needed)")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ProblemFileError(f"{source}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise ProblemFileError(f"{source}: the root element is <{root.tag}>; expected <robot>")
    reader = _Reader(source)
    links = reader.links(root)
    joints = reader.joints(root, links)
    ordered, base = _tree(source, links, joints)
    _check_serial(source, ordered, links)
    return RobotDescription(root.get("name", Path(source).stem), source, base, links,
                            tuple(ordered))


class _Reader:
    def __init__(self, source: str):
        self.source = source

    def err(self, where: str, reason: str) -> ProblemFileError:
        return ProblemFileError(f"{self.source}: {where}: {reason}")

    def name(self, element, what: str, seen: dict) -> str:
        name = element.get("name")
        if not name:
            raise self.err(f"<{what}> #{len(seen) + 1}", "has no name")
        if name in seen:
            raise self.err(f"{what} {name!r}", "is defined twice")
        return name

    def numbers(self, where: str, text, count: int, default: tuple) -> tuple:
        if text is None:
            return default
        parts = text.split()
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            what = "a number" if count == 1 else f"{count} numbers"
            raise self.err(where, f"{text!r} is not {what}") from None
        if len(values) != count:
            raise self.err(where, f"{text!r}: expected {count} numbers, got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise self.err(where, f"{text!r}: expected finite numbers")
        if any(abs(v) > MAX_MAGNITUDE for v in values):
            raise self.err(where, f"{text!r}: a magnitude above {MAX_MAGNITUDE:g} (SI units) "
                                  "describes no robot; rescale")
        return values

    def number(self, where: str, text, default: float) -> float:
        return self.numbers(where, text, 1, (default,))[0]

    def origin(self, element, where: str) -> tuple:
        origin = element.find("origin")
        if origin is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return (self.numbers(f"{where} <origin xyz>", origin.get("xyz"), 3, (0.0, 0.0, 0.0)),
                self.numbers(f"{where} <origin rpy>", origin.get("rpy"), 3, (0.0, 0.0, 0.0)))

    def links(self, root) -> dict:
        links: dict = {}
        for element in root.findall("link"):
            name = self.name(element, "link", links)
            inertial = element.find("inertial")
            if inertial is not None:
                where = f"link {name!r} <inertial>"
                mass_element = inertial.find("mass")
                mass = self.number(f"{where} <mass value>",
                                   None if mass_element is None else mass_element.get("value"),
                                   0.0)
                com, rpy = self.origin(inertial, where)
                inertia_element = inertial.find("inertia")
                inertia = tuple(
                    self.number(f"{where} <inertia {key}>",
                                None if inertia_element is None else inertia_element.get(key),
                                0.0)
                    for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
                links[name] = Link(name, Inertial(mass, com, rpy, inertia))
            else:
                links[name] = Link(name, None)
        if not links:
            raise ProblemFileError(f"{self.source}: no <link> elements")
        return links

    def joints(self, root, links: dict) -> list:
        joints: dict = {}
        for element in root.findall("joint"):
            name = self.name(element, "joint", joints)
            where = f"joint {name!r}"
            kind = element.get("type")
            if kind in ("floating", "planar"):
                raise self.err(where, f"type {kind!r}: floating bases and planar joints are "
                                      "not supported (mbuq takes fixed-base serial robots)")
            if kind not in MOVABLE + ("fixed",):
                shown = "has no type" if kind is None else f"type {kind!r}"
                raise self.err(where, f"{shown}; expected one of "
                                      f"{list(MOVABLE + ('fixed',))}")
            if element.find("mimic") is not None:
                raise self.err(where, "mimic joints are not supported (each movable joint "
                                      "must be an independent coordinate)")
            ends = {}
            for end in ("parent", "child"):
                tag = element.find(end)
                link = None if tag is None else tag.get("link")
                if not link:
                    raise self.err(where, f"has no <{end} link=...>")
                if link not in links:
                    raise self.err(where, f"{end} link {link!r} is not a <link> of the file")
                ends[end] = link
            xyz, rpy = self.origin(element, where)
            axis = (1.0, 0.0, 0.0)
            if kind in MOVABLE:
                axis_element = element.find("axis")
                axis = self.numbers(f"{where} <axis xyz>",
                                    None if axis_element is None else axis_element.get("xyz"),
                                    3, (1.0, 0.0, 0.0))
                norm = math.sqrt(sum(a * a for a in axis))
                if not norm > 0.0:
                    raise self.err(f"{where} <axis xyz>", "the axis is zero")
                axis = tuple(a / norm for a in axis)
            joints[name] = Joint(name, kind, ends["parent"], ends["child"], xyz, rpy, axis)
        return list(joints.values())


def _tree(source: str, links: dict, joints: list) -> tuple:
    """The joints in depth-first order from the single root link, and that root."""
    parent_of: dict = {}
    children: dict = {name: [] for name in links}
    for joint in joints:
        if joint.child in parent_of:
            raise ProblemFileError(f"{source}: link {joint.child!r} is the child of two joints "
                                   f"({parent_of[joint.child].name!r}, {joint.name!r}); a URDF "
                                   "is a tree")
        parent_of[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        reason = ("every link has a parent joint (a cycle)" if not roots
                  else f"several links have no parent joint: {roots}")
        raise ProblemFileError(f"{source}: not one tree: {reason}")
    ordered, stack = [], [roots[0]]
    while stack:
        link = stack.pop()
        for joint in reversed(children[link]):
            ordered.append(joint)
            stack.append(joint.child)
    if len(ordered) != len(joints):
        lost = sorted({j.name for j in joints} - {j.name for j in ordered})
        raise ProblemFileError(f"{source}: joints {lost} are not reachable from the root link "
                               f"{roots[0]!r} (a cycle)")
    return ordered, roots[0]


def _check_serial(source: str, ordered: list, links: dict) -> None:
    """Movable joints must lie on one path: no two branch from one link's subtree."""
    below: dict = {}  # link -> number of movable joints in its subtree
    for joint in reversed(ordered):
        below[joint.child] = below.get(joint.child, 0)
        below[joint.parent] = (below.get(joint.parent, 0) + below[joint.child]
                               + (1 if joint.movable else 0))
    if not any(joint.movable for joint in ordered):
        raise ProblemFileError(f"{source}: no movable joint (revolute, continuous or "
                               "prismatic); there is nothing to move")
    for link in links:
        branches = [j for j in ordered if j.parent == link
                    and below.get(j.child, 0) + (1 if j.movable else 0) > 0]
        if len(branches) > 1:
            names = [j.name for j in branches]
            raise ProblemFileError(
                f"{source}: not a serial chain: the joints {names} branch from link {link!r} "
                "and each leads to movable joints; mbuq takes robots whose movable joints lie "
                "on one path (fixed joints may branch)")
