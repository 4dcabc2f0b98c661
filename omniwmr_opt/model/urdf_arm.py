"""A serial arm read from its URDF: the chain ``base_link`` -> ``tip_link`` as numbers.

Parsed with :mod:`yourdfpy` (a maintained URDF library); this module only walks the parsed tree. The
chain's moving joints (revolute, continuous, prismatic) become :class:`~.robot.ArmJoint` rows; fixed
joints are lumped: their transform into the next moving joint's origin (or into the tip), their child
links' inertias into the moving body they hang from (also links that hang off the chain by fixed
joints, e.g. a UR's ``ee_link`` or ``base``). Links above ``base_link`` (a ``world`` link) are not
part of the arm. Nothing is assumed: a moving joint without an effort or velocity limit, a revolute or
prismatic one without position limits, or a body of the arm without mass is refused with a
:class:`ModelError` naming it and the YAML key that supplies it (``arm.limits.<joint>.<key>``,
``arm.inertias.<link>``).

Frames: every transform is a 4x4 in the parent's URDF link frame; a link's inertia is about its CoM in
the link's axes (the ``<inertial>`` origin's rotation is applied).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import ModelError

_LIMIT_KEYS = ("lower", "upper", "velocity", "effort")
_MOVING = ("revolute", "continuous", "prismatic")


def _parse(path: Path):
    """The yourdfpy URDF of ``path`` (no meshes, no scene graph); ModelError if it cannot be read."""
    import yourdfpy

    if not path.is_file():
        raise ModelError(f"arm.urdf: no URDF file at {path}")
    # yourdfpy logs (not raises) what it could not parse; the checks below raise on what matters here
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        return yourdfpy.URDF.load(str(path), build_scene_graph=False, build_collision_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - lxml / yourdfpy raise many kinds; the user needs one line
        raise ModelError(f"{path}: cannot parse the URDF ({type(exc).__name__}: {exc})") from None
    finally:
        logger.setLevel(level)


def _chain(robot, base_link: str, tip_link: str, where: str) -> list:
    """The joints from ``base_link`` down to ``tip_link``, in order."""
    links = {link.name for link in robot.links}
    for key, name in (("base_link", base_link), ("tip_link", tip_link)):
        if name not in links:
            raise ModelError(f"{where}: arm.{key}: no link {name!r} in the URDF (links: {', '.join(sorted(links))})")
    parent_joint = {j.child: j for j in robot.joints}
    path, link = [], tip_link
    while link != base_link:
        if link not in parent_joint:
            raise ModelError(f"{where}: arm.tip_link {tip_link!r} does not hang below arm.base_link {base_link!r}")
        path.append(parent_joint[link])
        link = parent_joint[link].parent
    return path[::-1]


def _link(robot, name: str):
    return next(link for link in robot.links if link.name == name)


def _origin(joint) -> np.ndarray:
    return np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)


def _link_part(link, override: dict | None, where: str = "URDF"):
    """(mass, com, inertia about com) of a link in its own frame, or None if it has no ``<inertial>``."""
    if override is not None:
        com = np.asarray(override["com"], float)
        return float(override["mass"]), com, _inertia_matrix(override["inertia"])
    inertial = link.inertial
    if inertial is None or inertial.mass is None:
        return None
    if inertial.mass < 0:
        raise ModelError(f"{where}: link {link.name!r} has a negative mass ({inertial.mass:g} kg); "
                         f"give its inertia as arm.inertias.{link.name}")
    frame = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
    rot = frame[:3, :3]
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, float)
    return float(inertial.mass), frame[:3, 3].copy(), rot @ inertia @ rot.T


def _inertia_matrix(six) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in six)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _moved(part, transform: np.ndarray):
    """A (mass, com, inertia) part of a child frame expressed in the parent frame."""
    m, c, i_c = part
    r = transform[:3, :3]
    return m, transform[:3, :3] @ c + transform[:3, 3], r @ i_c @ r.T


def lump(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Composite (mass, com, inertia about com) of parts given in one frame (zero mass: all zeros)."""
    parts = [p for p in parts if p[0] > 0]
    mass = sum(m for m, _, _ in parts)
    if mass == 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i_c in parts:
        d = c - com
        inertia += i_c + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _fixed_subtree(robot, link: str, on_chain: set, inertias: dict, where: str):
    """Parts (in ``link``'s frame) of the links hanging off ``link`` by fixed joints, not on the chain."""
    parts = []
    for joint in robot.joints:
        if joint.parent != link or joint.child in on_chain:
            continue
        if joint.type != "fixed":
            raise ModelError(
                f"{where}: joint {joint.name!r} ({joint.type}) moves link {joint.child!r} off the chain "
                f"arm.base_link -> arm.tip_link; only fixed joints may branch off it (remove the branch from the "
                "URDF or choose a tip_link beyond it)")
        child = _link(robot, joint.child)
        own = _link_part(child, inertias.get(child.name), where)
        sub = [own] if own is not None else []
        sub += _fixed_subtree(robot, child.name, on_chain, inertias, where)
        parts += [_moved(p, _origin(joint)) for p in sub]
    return parts


def _limits(joint, override: dict, where: str) -> dict:
    """The joint's lower/upper/velocity/effort: the URDF's ``<limit>`` with ``arm.limits.<joint>`` on top."""
    lim = joint.limit
    values = {k: (getattr(lim, k) if lim is not None else None) for k in _LIMIT_KEYS}
    values.update({k: float(v) for k, v in (override or {}).items()})
    unit = "N" if joint.type == "prismatic" else "N·m"
    speed_unit = "m/s" if joint.type == "prismatic" else "rad/s"
    for key, what, u in (("effort", "effort (torque) limit", unit), ("velocity", "velocity limit", speed_unit)):
        v = values[key]
        if v is None or not np.isfinite(v) or v <= 0:
            got = "missing" if v is None else f"{v:g}"
            raise ModelError(f"{where}: joint {joint.name!r} has no usable {what} (<limit {key}> {got}); "
                             f"give it as arm.limits.{joint.name}.{key} ({u}, > 0)")
    if joint.type == "continuous":
        values["lower"], values["upper"] = None, None
    else:
        for key in ("lower", "upper"):
            if values[key] is None:
                raise ModelError(f"{where}: {joint.type} joint {joint.name!r} has no <limit {key}>; "
                                 f"give it as arm.limits.{joint.name}.{key}")
        if not values["lower"] < values["upper"]:
            raise ModelError(f"{where}: joint {joint.name!r}: position limits [{values['lower']:g}, "
                             f"{values['upper']:g}] need lower < upper (arm.limits.{joint.name})")
    return values


def _body(part, link_name: str, where: str) -> dict:
    m, c, i_c = part
    if not m > 0:
        raise ModelError(f"{where}: link {link_name!r} is a body of the arm but has no mass (no <inertial>, or mass 0, "
                         f"also in the links fixed to it); give it as arm.inertias.{link_name} "
                         "{mass: kg, com: [x, y, z] m, inertia: [ixx, iyy, izz, ixy, ixz, iyz] kg*m^2}")
    return {"name": link_name, "mass": m, "com": tuple(c.tolist()),
            "inertia": (i_c[0, 0], i_c[1, 1], i_c[2, 2], i_c[0, 1], i_c[0, 2], i_c[1, 2])}


def read_urdf_chain(path: str | Path, base_link: str, tip_link: str, limits: dict | None = None,
                    inertias: dict | None = None) -> dict:
    """The arm between ``base_link`` and ``tip_link`` of the URDF at ``path`` as plain data.

    Returns a mapping with ``joints`` (one per moving joint, chain order: ``name``, ``kind``,
    ``origin`` (4x4 rows, in the parent body's frame), ``axis`` (unit, own frame), ``position_limits``
    ((lower, upper) or None when continuous), ``speed_limit``, ``torque_limit``, ``link`` (body of the
    child link with its fixed descendants, child frame)), ``base`` (the base link's body, base frame =
    mount frame) and ``tip_from_last`` (4x4: ``tip_link`` in the last moving joint's child frame).
    ``limits`` ({joint: {lower, upper, velocity, effort}}) and ``inertias`` ({link: {mass, com,
    inertia}}) override the file's.
    """
    path = Path(path)
    where = str(path)
    limits, inertias = dict(limits or {}), dict(inertias or {})
    robot = _parse(path).robot
    chain = _chain(robot, base_link, tip_link, where)
    on_chain = {base_link} | {j.child for j in chain}
    for name in limits:
        if name not in {j.name for j in chain if j.type in _MOVING}:
            raise ModelError(f"{where}: arm.limits.{name}: no moving joint {name!r} between base_link and tip_link")
    known_links = {link.name for link in robot.links}
    for name in inertias:
        if name not in known_links:
            raise ModelError(f"{where}: arm.inertias.{name}: no link {name!r} in the URDF")
    for joint in chain:
        if joint.type not in _MOVING + ("fixed",):
            raise ModelError(f"{where}: joint {joint.name!r} is {joint.type}; a serial arm's joints must be "
                             "revolute, continuous, prismatic or fixed")
        if joint.mimic is not None:
            raise ModelError(f"{where}: joint {joint.name!r} mimics {joint.mimic.joint!r}; mimic joints are not supported")

    def own_parts(link_name):
        own = _link_part(_link(robot, link_name), inertias.get(link_name), where)
        return ([own] if own is not None else []) + _fixed_subtree(robot, link_name, on_chain, inertias, where)

    body_name, parts, offset = base_link, own_parts(base_link), np.eye(4)
    base, joints = None, []
    for joint in chain:
        if joint.type == "fixed":
            offset = offset @ _origin(joint)
            parts += [_moved(p, offset) for p in own_parts(joint.child)]
            continue
        # the body so far is complete: the base (fixed to the deck) or the previous joint's link
        body = _body(lump(parts), body_name, where)
        if joints:
            joints[-1]["link"] = body
        else:
            base = body
        axis = np.asarray(joint.axis, float)
        if not np.linalg.norm(axis) > 0:
            raise ModelError(f"{where}: joint {joint.name!r} has a zero <axis>")
        lim = _limits(joint, limits.get(joint.name), where)
        joints.append({
            "name": joint.name, "kind": joint.type,
            "origin": tuple(tuple(row) for row in (offset @ _origin(joint)).tolist()),
            "axis": tuple((axis / np.linalg.norm(axis)).tolist()),
            "position_limits": None if lim["lower"] is None else (lim["lower"], lim["upper"]),
            "speed_limit": lim["velocity"], "torque_limit": lim["effort"],
        })
        body_name, parts, offset = joint.child, own_parts(joint.child), np.eye(4)
    if not joints:
        raise ModelError(f"{where}: no moving joint between arm.base_link {base_link!r} and arm.tip_link {tip_link!r}")
    joints[-1]["link"] = _body(lump(parts), body_name, where)
    return {"joints": tuple(joints), "base": base, "tip_from_last": tuple(tuple(r) for r in offset.tolist())}
