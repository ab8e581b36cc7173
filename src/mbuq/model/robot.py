"""A serial robot as its URDF describes it: links, joints, inertials (data only).

:func:`mbuq.io.urdf.read_urdf` builds a :class:`RobotDescription` from a URDF
file; :mod:`mbuq.model.robot_equations` turns it into the equations of the
chain. Everything here is in the URDF's own terms, before any merging of fixed
links: a joint's ``<origin>`` places its frame in its parent link's frame, a
link's ``<inertial>`` gives its mass, its centre of mass and its rotational
inertia about the centre of mass (in the frame ``<inertial><origin rpy>``).

The *uncertain quantities* a problem file may name are

===================================  ==========  ===================================
key                                  unit        URDF
===================================  ==========  ===================================
``<joint>.origin.x|y|z``             m           ``<joint><origin xyz>``
``<joint>.origin.roll|pitch|yaw``    rad         ``<joint><origin rpy>``
``<link>.mass``                      kg          ``<link><inertial><mass value>``
``<link>.com.x|y|z``                 m           ``<link><inertial><origin xyz>``
``<link>.inertia.ixx|iyy|izz|...``   kg m²       ``<link><inertial><inertia>``
===================================  ==========  ===================================

:meth:`RobotDescription.nominal` gives the URDF's value of a key,
:meth:`RobotDescription.check_key` says what is wrong with an invalid one.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Inertial",
    "Link",
    "Joint",
    "RobotDescription",
    "MOVABLE",
    "ORIGIN_ATTRIBUTES",
    "COM_ATTRIBUTES",
    "INERTIA_ATTRIBUTES",
    "MAX_MAGNITUDE",
]

#: Joint types that are coordinates (``continuous``: an unbounded revolute angle).
MOVABLE = ("revolute", "continuous", "prismatic")
#: Attributes of ``<joint>.origin``: the translation (m), then roll, pitch, yaw (rad).
ORIGIN_ATTRIBUTES = ("x", "y", "z", "roll", "pitch", "yaw")
#: Attributes of ``<link>.com`` (m).
COM_ATTRIBUTES = ("x", "y", "z")
#: Attributes of ``<link>.inertia`` (kg m², about the centre of mass).
INERTIA_ATTRIBUTES = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
#: Largest magnitude of a URDF number or an uncertain quantity's value (SI units): far
#: beyond any robot, and far below where the products of the equations (a mass times a
#: squared length and velocity) and the squares of the statistics overflow.
MAX_MAGNITUDE = 1e100


@dataclass(frozen=True)
class Inertial:
    """A link's ``<inertial>``.

    Attributes
    ----------
    mass : float
        kg.
    com : tuple of 3 float
        Centre of mass in the link's frame (m): ``<origin xyz>``.
    rpy : tuple of 3 float
        Orientation of the inertia's frame in the link's frame (rad): ``<origin rpy>``.
    inertia : tuple of 6 float
        ``ixx, iyy, izz, ixy, ixz, iyz`` about the centre of mass, in that frame (kg m²).
    """

    mass: float
    com: tuple
    rpy: tuple
    inertia: tuple


@dataclass(frozen=True)
class Link:
    """A URDF ``<link>``; ``inertial`` is None for a massless link (a frame)."""

    name: str
    inertial: Inertial | None


@dataclass(frozen=True)
class Joint:
    """A URDF ``<joint>``.

    Attributes
    ----------
    name, type, parent, child : str
        ``type`` is one of :data:`MOVABLE` or ``"fixed"`` (the reader refuses the others).
    xyz, rpy : tuple of 3 float
        ``<origin>``: the joint frame in the parent link's frame (m, rad; fixed-axis
        roll about x, then pitch about y, then yaw about z).
    axis : tuple of 3 float
        Unit axis in the joint frame (``<axis xyz>``, normalised; default x).
    """

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple
    rpy: tuple
    axis: tuple = (1.0, 0.0, 0.0)

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE


@dataclass(frozen=True)
class RobotDescription:
    """A robot whose movable joints form one chain from its root link.

    Attributes
    ----------
    name : str
        ``<robot name>``.
    source : str
        The URDF file, as named in messages.
    root : str
        The root link (the base frame results are expressed in).
    links : dict of str to Link
        Every link, in file order.
    joints : tuple of Joint
        Every joint, parents before children (a depth-first order from the root).
    """

    name: str
    source: str
    root: str
    links: dict
    joints: tuple

    # -- structure -------------------------------------------------------------------
    @property
    def movable_joints(self) -> tuple:
        """The movable joints from the root outwards: the coordinates, in order."""
        return tuple(j for j in self.joints if j.movable)

    @property
    def coordinate_names(self) -> tuple:
        return tuple(j.name for j in self.movable_joints)

    @property
    def joint_names(self) -> tuple:
        return tuple(j.name for j in self.joints)

    def parent_joint(self, link: str):
        """The joint whose child is ``link`` (None for the root)."""
        for joint in self.joints:
            if joint.child == link:
                return joint
        return None

    def path(self, link: str) -> tuple:
        """The joints from the root to ``link``, root first."""
        joints = []
        joint = self.parent_joint(link)
        while joint is not None:
            joints.append(joint)
            joint = self.parent_joint(joint.parent)
        return tuple(reversed(joints))

    def body_of(self, link: str) -> int:
        """Index (in :attr:`movable_joints`) of the movable joint that moves ``link``
        rigidly: the last one on its path; -1 for links fixed to the root."""
        movable = [j.name for j in self.path(link) if j.movable]
        return self.coordinate_names.index(movable[-1]) if movable else -1

    # -- uncertain quantities ----------------------------------------------------------
    def quantity_keys(self) -> tuple:
        """Every key a problem file may make uncertain (see the module docstring)."""
        keys = [f"{j.name}.origin.{a}" for j in self.joints for a in ORIGIN_ATTRIBUTES]
        for link in self.links.values():
            keys.append(f"{link.name}.mass")
            keys += [f"{link.name}.com.{a}" for a in COM_ATTRIBUTES]
            keys += [f"{link.name}.inertia.{a}" for a in INERTIA_ATTRIBUTES]
        return tuple(keys)

    def split_key(self, key: str) -> tuple:
        """``(owner, group, part)`` of a key: ``("elbow_joint", "origin", "z")``,
        ``("forearm_link", "mass", "")``. The owner is the longest link or joint name the
        key starts with followed by a dot (URDF names may hold dots themselves); without
        one, the text before the first dot."""
        names = [n for n in (*self.links, *self.joint_names) if key.startswith(f"{n}.")]
        owner = max(names, key=len) if names else key.partition(".")[0]
        group, _, part = key[len(owner) + 1:].partition(".")
        return owner, group, part

    def check_key(self, key: str) -> str | None:
        """None if ``key`` names a quantity of this robot, else why not (with the valid
        names). ``origin`` keys name joints, the others links (a link and a joint may
        share a name in a URDF)."""
        owner, group, part = self.split_key(key)
        attribute = f"{group}.{part}" if part else group
        joints = set(self.joint_names)
        valid = {"com": COM_ATTRIBUTES, "inertia": INERTIA_ATTRIBUTES}
        if group == "origin" and owner in joints:
            if part in ORIGIN_ATTRIBUTES:
                return None
            return (f"joint {owner!r} has the uncertain quantities "
                    f"{[f'{owner}.origin.{a}' for a in ORIGIN_ATTRIBUTES]}")
        if owner in self.links and (attribute == "mass" or (group in valid
                                                             and part in valid[group])):
            return None
        if owner in self.links:
            names = [f"{owner}.mass"] + [f"{owner}.{g}.{a}" for g, attrs in valid.items()
                                         for a in attrs]
            if owner in joints:
                names = [f"{owner}.origin.{a}" for a in ORIGIN_ATTRIBUTES] + names
            return f"link {owner!r} has the uncertain quantities {names}"
        if owner in joints:
            return (f"joint {owner!r} has the uncertain quantities "
                    f"{[f'{owner}.origin.{a}' for a in ORIGIN_ATTRIBUTES]}")
        return (f"{owner!r} is neither a link nor a joint of {self.source}; links: "
                f"{list(self.links)}; joints: {list(self.joint_names)}")

    def nominal(self, key: str) -> float:
        """The URDF's value of ``key`` (0 for the inertial quantities of a massless link)."""
        owner, group, part = self.split_key(key)
        attribute = f"{group}.{part}" if part else group
        if group == "origin":
            joint = next(j for j in self.joints if j.name == owner)
            return float((joint.xyz + joint.rpy)[ORIGIN_ATTRIBUTES.index(part)])
        inertial = self.links[owner].inertial
        if inertial is None:
            return 0.0
        if attribute == "mass":
            return float(inertial.mass)
        if group == "com":
            return float(inertial.com[COM_ATTRIBUTES.index(part)])
        return float(inertial.inertia[INERTIA_ATTRIBUTES.index(part)])
