"""Pinocchio on a modified URDF: the independent reference of the robot tests.

The reference never sees mbuq's equations: a URDF's numbers are rewritten in its XML
(joint origins, inertials, an added payload link) and Pinocchio parses the result.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

ORIGIN = ("x", "y", "z", "roll", "pitch", "yaw")
INERTIA = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def _triple(element, attribute: str) -> list:
    return [float(v) for v in (element.get(attribute) or "0 0 0").split()]


def _origin(parent):
    origin = parent.find("origin")
    if origin is None:
        origin = ET.SubElement(parent, "origin", xyz="0 0 0", rpy="0 0 0")
    return origin


def _set(origin, index: int, value: float) -> None:
    attribute, i = ("xyz", index) if index < 3 else ("rpy", index - 3)
    values = _triple(origin, attribute)
    values[i] = value
    origin.set(attribute, " ".join(repr(float(v)) for v in values))


def modified_urdf(path, values: dict, payload=None) -> str:
    """The URDF text of ``path`` with ``values`` ({mbuq key: number}) written in, and a
    ``payload`` ``(link, mass, (x, y, z))`` as a fixed child link without inertia."""
    root = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {link.get("name"): link for link in root.findall("link")}
    for key, value in values.items():
        owner, _, attribute = key.partition(".")
        group, _, part = attribute.partition(".")
        if owner in joints:
            _set(_origin(joints[owner]), ORIGIN.index(part), value)
            continue
        inertial = links[owner].find("inertial")
        if group == "mass":
            inertial.find("mass").set("value", repr(float(value)))
        elif group == "com":
            _set(_origin(inertial), "xyz".index(part), value)
        else:
            inertial.find("inertia").set(part, repr(float(value)))
    if payload is not None:
        link, mass, com = payload
        body = ET.SubElement(root, "link", name="reference_payload")
        inertial = ET.SubElement(body, "inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(c)) for c in com),
                      rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(mass)))
        ET.SubElement(inertial, "inertia", **{k: "0" for k in INERTIA})
        joint = ET.SubElement(root, "joint", name="reference_payload_joint", type="fixed")
        ET.SubElement(joint, "parent", link=link)
        ET.SubElement(joint, "child", link="reference_payload")
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    return ET.tostring(root, encoding="unicode")


def nominal_value(path, key: str) -> float:
    """The URDF's value of an mbuq key (read independently of mbuq's reader)."""
    root = ET.parse(path).getroot()
    owner, _, attribute = key.partition(".")
    group, _, part = attribute.partition(".")
    for joint in root.findall("joint"):
        if joint.get("name") == owner:
            origin = joint.find("origin")
            index = ORIGIN.index(part)
            return _triple(origin, "xyz" if index < 3 else "rpy")[index % 3]
    inertial = next(link for link in root.findall("link")
                    if link.get("name") == owner).find("inertial")
    if group == "mass":
        return float(inertial.find("mass").get("value"))
    if group == "com":
        return _triple(inertial.find("origin"), "xyz")["xyz".index(part)]
    return float(inertial.find("inertia").get(part))


def gauss_rule(distribution, nodes: int):
    """Nodes and weights of a Gauss rule for a Uniform or Normal mbuq distribution."""
    name = type(distribution).__name__
    if name == "Uniform":
        x, w = np.polynomial.legendre.leggauss(nodes)
        low, high = distribution.low, distribution.high
        return low + (high - low) * (x + 1) / 2, w / 2
    if name == "Normal":
        x, w = np.polynomial.hermite_e.hermegauss(nodes)
        return distribution.mean + distribution.std * x, w / np.sqrt(2 * np.pi)
    raise TypeError(name)
