"""URDF export of the robot model.

Tree: world -> ``x`` (prismatic, world X) -> ``y`` (prismatic, world Y) -> ``yaw`` (revolute, z) ->
``chassis`` (wheels lumped in as rigid masses) -> ``mount`` (fixed, at the mount offset) -> ``arm_base``
-> ``q1`` ... ``qn`` (positions exactly our q; revolute, continuous or prismatic along their frame's z)
-> ``link<n>`` (torch lumped in) -> ``flange`` (the DH arm's flange or a URDF arm's tip link), ``tcp``
(massless frames). A URDF arm's own joint names are kept in a comment beside each joint. The inertias are
those of :mod:`omniwmr_opt.dynamics.chain`, the ones the CasADi dynamics use, so Pinocchio or MuJoCo on this
file should reproduce our torques.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .dynamics.chain import Inertia, arm_chain, chassis_inertia, flange_placement, mount_translation
from .model import Arm, RobotModel

_PLATFORM_LIMIT = {"effort": 1.0e4, "velocity": 10.0}  # generous: the URDF has no traction model
_WORKSPACE = 1.0e3  # m, bound of the x/y prismatic joints (URDF needs one)
# The x/y carriages are massless (they only carry the planar coordinates), which MuJoCo refuses for
# moving bodies; its URDF extension bounds every mass at 1e-12 kg (massless frames too). Other
# parsers ignore the element.
_MUJOCO_HINTS = ('  <mujoco>\n    <compiler boundmass="1e-12" boundinertia="1e-14" discardvisual="false" '
                 'fusestatic="true"/>\n  </mujoco>\n')


def rpy_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix, rad."""
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0])))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: put everything in roll
        return float(np.arctan2(-r[1, 2], r[1, 1])), pitch, 0.0
    return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))


def _f(x: float) -> str:
    return repr(float(x)) if abs(x) > 1e-15 else "0"


def _origin(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{" ".join(_f(v) for v in xyz)}" rpy="{" ".join(_f(v) for v in rpy)}"/>'


def _inertial(body: Inertia | None) -> str:
    if body is None:
        return ""
    i = body.inertia
    return (
        f"    <inertial>\n      {_origin(body.com)}\n      <mass value=\"{_f(body.mass)}\"/>\n"
        f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
        f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>\n    </inertial>\n'
    )


def _visual(geometry: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return f"    <visual>\n      {_origin(xyz, rpy)}\n      <geometry>{geometry}</geometry>\n    </visual>\n"


def _link(name: str, body: Inertia | None = None, visuals: str = "") -> str:
    return f"  <link name={quoteattr(name)}>\n{_inertial(body)}{visuals}  </link>\n"


def _joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None) -> str:
    out = f"  <joint name={quoteattr(name)} type=\"{kind}\">\n"
    out += f"    <parent link={quoteattr(parent)}/>\n    <child link={quoteattr(child)}/>\n"
    out += f"    {_origin(xyz, rpy)}\n"
    if axis is not None:
        out += f'    <axis xyz="{" ".join(_f(v) for v in axis)}"/>\n'
    if limit is not None:
        attrs = " ".join(f'{k}="{_f(v)}"' for k, v in limit.items())
        out += f"    <limit {attrs}/>\n"
    return out + "  </joint>\n"


def _dh_visuals(model: RobotModel, i: int) -> str:
    """The DH arm's link i drawn as a cylinder to the next joint (and the torch on link 5)."""
    row = model.arm.dh[i - 1]
    seg = np.hypot(row.a, row.d)
    vis = ""
    if seg > 1e-9:
        # a cylinder from the joint origin to the next joint origin (DH frame i)
        direction = np.array([row.a, 0.0, row.d]) / seg
        pitch = float(np.arctan2(direction[0], direction[2]))
        vis = _visual(f'<cylinder radius="0.03" length="{_f(seg)}"/>', xyz=(row.a / 2, 0, row.d / 2),
                      rpy=(0, pitch, 0))
    if i == 5:
        # the torch; drawn on link5 because MuJoCo gives geometry on inertia-less links a mass
        flange = flange_placement(model)
        axis = flange.rotation[:, 2]
        vis += _visual(f'<cylinder radius="0.012" length="{_f(model.torch.tcp_from_flange)}"/>',
                       xyz=flange.translation + axis * model.torch.tcp_from_flange / 2,
                       rpy=rpy_from_rotation(flange.rotation))
    return vis


def robot_urdf(model: RobotModel, mount_offset=None) -> str:
    """The model as a URDF string; ``mount_offset`` (m, platform frame) defaults to the model's."""
    mount = np.asarray(model.mount_offset if mount_offset is None else mount_offset, float)
    p = model.platform
    arm = model.arm
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(model.name)}>\n', _MUJOCO_HINTS]
    parts.append(_link("world"))
    parts.append(_joint("x", "prismatic", "world", "x_carriage", axis=(1, 0, 0),
                        limit={"lower": -_WORKSPACE, "upper": _WORKSPACE, **_PLATFORM_LIMIT}))
    parts.append(_link("x_carriage"))
    parts.append(_joint("y", "prismatic", "x_carriage", "y_carriage", axis=(0, 1, 0),
                        limit={"lower": -_WORKSPACE, "upper": _WORKSPACE, **_PLATFORM_LIMIT}))
    parts.append(_link("y_carriage"))
    parts.append(_joint("yaw", "continuous", "y_carriage", "chassis", axis=(0, 0, 1),
                        limit=_PLATFORM_LIMIT))
    length, width = p.footprint
    vis = _visual(f'<box size="{_f(length)} {_f(width)} {_f(p.deck_height - p.wheel_radius)}"/>',
                  xyz=(0, 0, (p.deck_height + p.wheel_radius) / 2))
    for wx, wy in p.wheel_positions:
        vis += _visual(f'<cylinder radius="{_f(p.wheel_radius)}" length="{_f(p.wheel_width)}"/>',
                       xyz=(wx, wy, p.wheel_radius), rpy=(np.pi / 2, 0, 0))
    parts.append(_link("chassis", chassis_inertia(model), vis))
    chain = arm_chain(model)
    dh = isinstance(arm, Arm)
    parts.append(_joint("mount", "fixed", "chassis", "arm_base", xyz=mount_translation(model, mount)))
    parts.append(_link("arm_base", chain.base,
                       _visual('<cylinder radius="0.08" length="0.2"/>', xyz=(0, 0, 0.1)) if dh else ""))

    limits = arm.position_limits
    n = chain.n_joints
    parent = "arm_base"
    for i, (place, body, kind) in enumerate(zip(chain.placements, chain.links, chain.kinds), start=1):
        child = f"link{i}"
        limit = {"lower": limits[i - 1, 0], "upper": limits[i - 1, 1]} if kind != "continuous" else {}
        if not dh:
            parts.append(f"  <!-- q{i}: the arm's joint {chain.names[i - 1]!r} -->\n")
        parts.append(_joint(
            f"q{i}", kind, parent, child, xyz=place.translation, rpy=rpy_from_rotation(place.rotation),
            axis=(0, 0, 1),
            limit={**limit, "effort": arm.torque_limits[i - 1], "velocity": arm.speed_limits[i - 1]},
        ))
        parts.append(_link(child, body, _dh_visuals(model, i) if dh else ""))
        parent = child
    flange = chain.tip_link
    parts.append(_joint("flange_joint", "fixed", f"link{n}", "flange", xyz=flange.translation,
                        rpy=rpy_from_rotation(flange.rotation)))
    parts.append(_link("flange"))
    tool = chain.tool
    parts.append(_joint("tcp_joint", "fixed", f"link{n}", "tcp", xyz=tool.translation,
                        rpy=rpy_from_rotation(tool.rotation)))
    parts.append(_link("tcp"))
    parts.append("</robot>\n")
    return "".join(parts)


def write_urdf(model: RobotModel, path: str | Path, mount_offset=None) -> Path:
    """Write :func:`robot_urdf` to ``path`` and return it."""
    path = Path(path)
    path.write_text(robot_urdf(model, mount_offset))
    return path
