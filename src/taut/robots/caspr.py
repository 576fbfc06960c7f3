"""Import a single-platform robot from CASPR's model files (``*_bodies.xml``, ``*_cables.xml``).

CASPR (Lau, Eden, Tan, Oetomo, "CASPR: a comprehensive cable-robot analysis and
simulation platform for the research of cable-driven parallel robots", IROS
2016; https://github.com/darwinlau/CASPR) describes a robot in two files.  What
taut reads, and how CASPR itself reads it (``BodyModelRigid.LoadXmlObj``,
``CableModelIdeal.LoadXmlObj``, ``CableAttachmentPoint``):

``bodies.xml``
    one ``<link_rigid>`` with a ``SPATIAL_EULER_XYZ`` joint (pose
    ``q = (x, y, z, a, b, c)``, ``R = Rx(a) Ry(b) Rz(c)``), its parent the base
    (``<parent><num>0`` at location ``0 0 0``); ``<physical>``: ``<mass>`` (kg),
    ``<com_location>`` (m, platform frame, from the joint origin), and
    ``<inertia ref="com"|"joint">`` with ``Ixx Iyy Izz Ixy Ixz Iyz`` (kg m^2),
    placed as they are into the tensor ``[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz],
    [Ixz, Iyz, Izz]]``; ``ref="joint"`` means about the joint origin, and the
    parallel-axis theorem gives the inertia about the centre of mass.
``cables.xml``
    ``<cables default_cable_set="...">`` with ``<cable_set id="...">`` children;
    each ``<cable_ideal name=... attachment_reference="joint"|"com">`` has
    ``<properties>`` ``<force_min>``/``<force_max>`` (N) and two
    ``<attachment>`` elements (``<link>`` 0 = base, 1 = platform,
    ``<location>`` in m).  A platform location is relative to the joint origin
    (``"joint"``) or to the centre of mass (``"com"``, CASPR adds
    ``com_location``); a base location is in the base frame either way.
    The base attachment may instead be a ``<base_rotating_pulley>``
    (``BaseRotatingPulleyAttachment``): ``<fixed_location>`` (where the cable
    enters the pulley, base frame, m), ``<pulley_radius>`` (m) and
    ``<cable_entry_vector>`` (the direction in which the cable arrives there,
    which is the swivel axis): taut's swivel pulley
    (:mod:`taut.robots.pulleys`), entered at the frame anchor.

The joint origin is the platform's reference point ``P`` of
:class:`~taut.robots.spatial.SpatialRobot`, so a CASPR pose ``q`` is
``Pose.from_euler_xyz(*q)``.  Gravity is CASPR's, ``(0, 0, -9.81)`` m/s^2 with ``z`` up
(:data:`~taut.robots.gravity.SPATIAL_GRAVITY`).
Numbers are ASCII decimals (``1_000`` or digits of another script, which
Python's ``float`` would take, are refused naming the element).  Anything
taut does not model is refused with the element named: other joint
types, several links, a parent location other than the origin, screw-driven
pulleys (``screw_base_rotating_pulley``), multi-segment or spring cables.  The files are
parsed with the standard library (``xml.etree.ElementTree``, which does not
fetch CASPR's external DTDs).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from taut.errors import RobotModelError
from taut.robots.cable_checks import check_cable_count
from taut.robots.gravity import SPATIAL_GRAVITY
from taut.robots.inertia import steiner_term
from taut.robots.pulleys import SwivelPulleys
from taut.robots.spatial import SpatialRobot
from taut.typing import FloatArray

_INERTIA_KEYS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")

#: A number as CASPR's files write them (MATLAB's ``str2double`` reads): ASCII digits, a sign, a point, an
#: exponent, or ``Inf`` or ``NaN`` (which the robot's checks refuse by name).  Python's ``float`` also takes
#: ``1_000`` and digits of other scripts (``٩١``); those are refused rather than read as numbers no other
#: reader of the file would see.
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf(?:inity)?|nan)", re.ASCII | re.IGNORECASE)


def _parse(path: str | Path, root_tag: str) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise FileNotFoundError(f"no CASPR file {path}") from None
    except ET.ParseError as error:
        raise RobotModelError(f"{path}: not well-formed XML ({error})") from None
    if root.tag != root_tag:
        raise RobotModelError(f"{path}: the root element is <{root.tag}>, a CASPR {root_tag} file has <{root_tag}>")
    return root


def _child(path: str | Path, element: ET.Element, tag: str, where: str) -> ET.Element:
    child = element.find(tag)
    if child is None:
        raise RobotModelError(f"{path}: {where} has no <{tag}>")
    return child


def _numbers(path: str | Path, element: ET.Element, tag: str, where: str, count: int) -> FloatArray:
    text = _child(path, element, tag, where).text or ""
    tokens = text.split()
    odd = [token for token in tokens if not _NUMBER.fullmatch(token)]
    if odd:
        raise RobotModelError(f"{path}: {where} <{tag}> must hold {count} numbers, got {text.strip()!r} "
                              f"({odd[0]!r} is not a decimal number)")
    if len(tokens) != count:
        raise RobotModelError(f"{path}: {where} <{tag}> must hold {count} numbers, got {text.strip()!r}")
    return np.array([float(token) for token in tokens])


def _platform(path: str | Path) -> tuple[str, float, FloatArray, FloatArray]:
    """``(name, mass, centre of mass, inertia about it)`` of the single link of a bodies file."""
    root = _parse(path, "bodies_system")
    links = root.findall("./links/*")
    if len(links) != 1 or links[0].tag != "link_rigid":
        found = ", ".join(f"<{link.tag}>" for link in links) or "none"
        raise RobotModelError(f"{path}: taut imports single-platform models (one <link_rigid>), found {found}")
    link = links[0]
    name = link.get("name") or Path(path).stem
    where = f"<link_rigid name={name!r}>"
    joint = _child(path, link, "joint", where).get("type")
    if joint != "SPATIAL_EULER_XYZ":
        raise RobotModelError(f"{path}: {where} joint type {joint!r}: taut imports SPATIAL_EULER_XYZ platforms")
    parent = _child(path, link, "parent", where)
    if (_child(path, parent, "num", f"{where} <parent>").text or "").strip() != "0":
        raise RobotModelError(f"{path}: {where} <parent><num> must be 0 (the base)")
    if np.any(_numbers(path, parent, "location", f"{where} <parent>", 3) != 0.0):
        raise RobotModelError(f"{path}: {where} <parent><location> must be 0 0 0 (the joint at the base origin)")
    physical = _child(path, link, "physical", where)
    mass = float(_numbers(path, physical, "mass", where, 1)[0])
    com = _numbers(path, physical, "com_location", where, 3)
    inertia_element = _child(path, physical, "inertia", where)
    values = {key: float(_numbers(path, inertia_element, key, f"{where} <inertia>", 1)[0]) for key in _INERTIA_KEYS}
    tensor = np.array([[values["Ixx"], values["Ixy"], values["Ixz"]],
                       [values["Ixy"], values["Iyy"], values["Iyz"]],
                       [values["Ixz"], values["Iyz"], values["Izz"]]])
    reference = inertia_element.get("ref")
    if reference == "joint":
        tensor = tensor - steiner_term(mass, com)
    elif reference != "com":
        raise RobotModelError(f'{path}: {where} <inertia ref={reference!r}>: CASPR knows "com" and "joint"')
    return name, mass, com, tensor


def from_caspr(bodies: str | Path, cables: str | Path, cable_set: str | None = None, *,
               name: str | None = None) -> SpatialRobot:
    """A :class:`SpatialRobot` from CASPR's bodies and cables files (module docstring).

    Parameters
    ----------
    bodies, cables : path
        The ``*_bodies.xml`` and ``*_cables.xml`` files.
    cable_set : str, optional
        Id of the ``<cable_set>``; ``None``: the file's ``default_cable_set``.
    name : str, optional
        The robot's name (default: the link's ``name`` attribute).

    Returns
    -------
    SpatialRobot
        Cables in file order named as in the file, limits from ``force_min``/``force_max``, swivel
        pulleys where the file has ``<base_rotating_pulley>`` attachments.

    Raises
    ------
    RobotModelError
        Naming the file and element: an unknown cable set (listing the known
        ones), an element taut does not model, a malformed number, or
        geometry/inertia that :class:`SpatialRobot` refuses.
    FileNotFoundError
        If a file does not exist.
    """
    link_name, mass, com, inertia = _platform(bodies)
    root = _parse(cables, "cables")
    known = [element.get("id", "") for element in root.findall("cable_set")]
    wanted = root.get("default_cable_set") if cable_set is None else cable_set
    if wanted is None:
        raise RobotModelError(f"{cables}: no cable_set given and the file has no default_cable_set "
                              f"(cable sets: {known})")
    chosen = [element for element in root.findall("cable_set") if element.get("id") == wanted]
    if not chosen:
        raise RobotModelError(f"{cables}: unknown cable set {wanted!r}; the file has {known}")
    check_cable_count(f"{cables}: cable set {wanted!r}", len(chosen[0]))
    frame: list[FloatArray] = []
    platform: list[FloatArray] = []
    axes: list[FloatArray] = []
    radii: list[float] = []
    t_min: list[float] = []
    t_max: list[float] = []
    names: list[str] = []
    for cable in chosen[0]:
        label = cable.get("name") or str(len(names) + 1)
        where = f"cable set {wanted!r}, <{cable.tag} name={label!r}>"
        if cable.tag != "cable_ideal":
            raise RobotModelError(f"{cables}: {where}: taut models ideal cables (<cable_ideal>) only")
        reference = cable.get("attachment_reference")
        if reference not in ("joint", "com"):
            raise RobotModelError(f'{cables}: {where}: attachment_reference {reference!r}, CASPR knows "joint" '
                                  'and "com"')
        properties = _child(cables, cable, "properties", where)
        t_min.append(float(_numbers(cables, properties, "force_min", where, 1)[0]))
        t_max.append(float(_numbers(cables, properties, "force_max", where, 1)[0]))
        attachments = list(_child(cables, cable, "attachments", where))
        kinds = [a.tag for a in attachments]
        if len(attachments) != 2 or kinds[1] != "attachment" or kinds[0] not in ("attachment", "base_rotating_pulley"):
            tags = ", ".join(f"<{tag}>" for tag in kinds)
            raise RobotModelError(f"{cables}: {where}: taut models a straight cable between two <attachment> "
                                  f"points (one on link 0, one on link 1), the first of them possibly a "
                                  f"<base_rotating_pulley>, found {tags}")
        points = {}
        axis, radius = np.array([0.0, 0.0, 1.0]), 0.0
        for attachment in attachments:
            if attachment.tag == "base_rotating_pulley":
                pulley = f"{where} <base_rotating_pulley>"
                points["0"] = _numbers(cables, attachment, "fixed_location", pulley, 3)
                radius = float(_numbers(cables, attachment, "pulley_radius", pulley, 1)[0])
                axis = _numbers(cables, attachment, "cable_entry_vector", pulley, 3)
                continue
            link = (_child(cables, attachment, "link", where).text or "").strip()
            points[link] = _numbers(cables, attachment, "location", f"{where} <attachment>", 3)
        if set(points) != {"0", "1"}:
            raise RobotModelError(f"{cables}: {where}: needs one attachment on link 0 and one on link 1, "
                                  f"found links {sorted(points)}")
        frame.append(points["0"])
        platform.append(points["1"] + (com if reference == "com" else 0.0))
        axes.append(axis)
        radii.append(radius)
        names.append(label)
    try:
        pulleys = SwivelPulleys(np.array(axes).reshape(-1, 3), radii, names) if any(radii) else None
        return SpatialRobot(np.array(frame).reshape(-1, 3), np.array(platform).reshape(-1, 3), mass, com, inertia,
                            t_min, t_max, SPATIAL_GRAVITY, name=name or link_name, cable_names=names,
                            pulleys=pulleys)
    except RobotModelError as error:
        raise RobotModelError(f"{bodies}, {cables} (cable set {wanted!r}): {error}") from None
