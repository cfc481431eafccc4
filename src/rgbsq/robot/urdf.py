"""Generate the UR5e + Robotiq 2F-85 URDF (XML string) from the DH table, at runtime.

Link frames follow the DH convention rather than the ROS description's mesh frames: link ``k``
sits on joint ``k``'s axis (z = axis), so joint ``k+1``'s origin is ``Tz(d_k) Tx(a_k) Rx(alpha_k)``
and FK of this URDF equals :func:`rgbsq.robot.kinematics.fk_tool0` exactly. Joint names, limits,
``base_link`` and ``tool0`` match the UR ROS 2 driver. Collision shapes are cylinders and boxes of
the real outer size (UR5e tubes and joint housings: approximate public dimensions); inertias are
those of uniform cylinders carrying the FAQ 45257 link masses.

The gripper is modelled with two prismatic pads (``robotiq_85_left_pad_joint``,
``robotiq_85_right_pad_joint``, 0..42.5 mm each from the TCP plane) driven symmetrically; the
knuckle angle of the real gripper is computed from their gap (see :mod:`rgbsq.robot.gripper`).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rgbsq.robot import gripper as grp
from rgbsq.robot.ur5e import (
    DH_A,
    DH_ALPHA,
    DH_D,
    EFFORT_MAX,
    JOINT_NAMES,
    LINK_MASSES,
    LINK_NAMES,
    POSITION_LOWER,
    POSITION_UPPER,
    VELOCITY_MAX,
)

# Pad and finger geometry [m] (pad: 22 mm wide like the Robotiq flat silicone pads).
PAD_THICKNESS = 0.007
PAD_WIDTH = 0.022
PAD_LENGTH = 0.036
FINGER_MASS = 0.08
COUPLING_HEIGHT = 0.014
COUPLING_RADIUS = 0.0375
BODY_HEIGHT = 0.090  # coupling top -> finger base
BODY_SIZE_XY = (0.085, 0.065)  # housing box (closing direction x, pad width y)
BAR_THICKNESS = 0.010  # finger bar behind each pad (outside the pad along x)
BAR_WIDTH = 0.026
LEFT_PAD_JOINT = "robotiq_85_left_pad_joint"
RIGHT_PAD_JOINT = "robotiq_85_right_pad_joint"


def _f(x: float) -> str:
    return f"{x:.9g}"


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>'


def _cyl_inertia(m: float, r: float, h: float) -> tuple[float, float, float]:
    """Principal inertia (ixx, iyy, izz) [kg m^2] of a solid cylinder along z."""
    i_xx = m * (3 * r * r + h * h) / 12.0
    return i_xx, i_xx, 0.5 * m * r * r


def _inertial(m: float, xyz, ixx_iyy_izz) -> str:
    ixx, iyy, izz = ixx_iyy_izz
    return (
        f"<inertial>{_origin(xyz)}<mass value='{_f(m)}'/>"
        f"<inertia ixx='{_f(ixx)}' ixy='0' ixz='0' iyy='{_f(iyy)}' iyz='0' izz='{_f(izz)}'/>"
        "</inertial>"
    )


def _mat(rgba: str) -> str:
    return "c_" + rgba.replace(" ", "_").replace(".", "p")


def _rpy_z_to(axis: str) -> tuple[float, float, float]:
    return {"x": (0.0, np.pi / 2, 0.0), "y": (np.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}[axis]


def _cyl(r: float, length: float, centre, axis: str, rgba: str) -> str:
    geo = f"<geometry><cylinder radius='{_f(r)}' length='{_f(length)}'/></geometry>"
    o = _origin(centre, _rpy_z_to(axis))
    return (
        f"<visual>{o}{geo}<material name='{_mat(rgba)}'><color rgba='{rgba}'/></material></visual>"
        f"<collision>{o}{geo}</collision>"
    )


def _box(size, centre, rgba: str) -> str:
    geo = f"<geometry><box size='{' '.join(map(_f, size))}'/></geometry>"
    o = _origin(centre)
    return (
        f"<visual>{o}{geo}<material name='{_mat(rgba)}'><color rgba='{rgba}'/></material></visual>"
        f"<collision>{o}{geo}</collision>"
    )


_GREY, _BLUE, _DARK = "0.7 0.7 0.72 1", "0.35 0.55 0.8 1", "0.15 0.15 0.15 1"

#: Per link: list of (radius, length, centre, axis) cylinders in the link frame (joint k on z),
#: the arm's visual and collision geometry (also sampled by :mod:`rgbsq.robot.surface`).
# Upper arm / forearm tubes sit 138 mm / 7 mm along the joint-2 axis (UR5e shoulder and elbow
# offsets; d4 = 0.1333 is their difference plus the wrist-1 housing).
ARM_CYLINDERS: dict[str, list[tuple[float, float, tuple[float, float, float], str]]] = {
    "base_link": [(0.075, 0.09, (0.0, 0.0, 0.045), "z")],
    "shoulder_link": [
        (0.060, 0.10, (0.0, 0.0, 0.1), "z"),
        (0.060, 0.13, (0.0, -0.01, 0.1625), "y"),
    ],
    "upper_arm_link": [
        (0.054, 0.425, (-0.2125, 0.0, 0.138), "x"),
        (0.060, 0.13, (0.0, 0.0, 0.138), "z"),
        (0.050, 0.14, (-0.425, 0.0, 0.085), "z"),
    ],
    "forearm_link": [
        (0.040, 0.3922, (-0.1961, 0.0, 0.007), "x"),
        (0.045, 0.12, (-0.3922, 0, 0.07), "z"),
    ],
    "wrist_1_link": [(0.045, 0.10, (0.0, 0.0, 0.10), "z"), (0.045, 0.11, (0.0, 0.0, 0.1333), "y")],
    "wrist_2_link": [(0.045, 0.09, (0.0, 0.0, 0.05), "z"), (0.045, 0.10, (0.0, 0.0, 0.0997), "y")],
    "wrist_3_link": [(0.0375, 0.045, (0.0, 0.0, 0.075), "z")],
}


def _arm_link(name: str, mass: float, com=None) -> str:
    shapes = ARM_CYLINDERS[name]
    r, h, c, axis = shapes[0]
    c = c if com is None else com
    i3 = _cyl_inertia(mass, r, h)
    inertia = {"z": i3, "x": (i3[2], i3[0], i3[1]), "y": (i3[0], i3[2], i3[1])}[axis]
    body = "".join(
        _cyl(r_, h_, c_, a_, _GREY if k else _BLUE) for k, (r_, h_, c_, a_) in enumerate(shapes)
    )
    return f"<link name='{name}'>{_inertial(mass, c, inertia)}{body}</link>"


def _tiny_link(name: str) -> str:
    return f"<link name='{name}'>{_inertial(1e-3, (0, 0, 0), (1e-7, 1e-7, 1e-7))}</link>"


def _joint(
    name,
    jtype,
    parent,
    child,
    origin: str,
    axis=(0, 0, 1),
    lower=0.0,
    upper=0.0,
    effort=0.0,
    velocity=0.0,
) -> str:
    limit = (
        f"<limit lower='{_f(lower)}' upper='{_f(upper)}' effort='{_f(effort)}' "
        f"velocity='{_f(velocity)}'/>"
        if jtype != "fixed"
        else ""
    )
    ax = f"<axis xyz='{' '.join(map(_f, axis))}'/>" if jtype != "fixed" else ""
    return (
        f"<joint name='{name}' type='{jtype}'><parent link='{parent}'/><child link='{child}'/>"
        f"{origin}{ax}{limit}</joint>"
    )


def _gripper() -> str:
    body_mass = grp.MASS_KG - 2 * FINGER_MASS
    z_body = COUPLING_HEIGHT + BODY_HEIGHT / 2
    base = (
        f"<link name='robotiq_85_base_link'>"
        f"{_inertial(body_mass, (0, 0, z_body), _cyl_inertia(body_mass, 0.045, BODY_HEIGHT))}"
        f"{_cyl(COUPLING_RADIUS, COUPLING_HEIGHT, (0, 0, COUPLING_HEIGHT / 2), 'z', _DARK)}"
        f"{_box((*BODY_SIZE_XY, BODY_HEIGHT), (0, 0, z_body), _DARK)}</link>"
    )
    z_tcp = grp.TCP_OFFSET_M
    z_finger_base = COUPLING_HEIGHT + BODY_HEIGHT  # finger bar starts at the body's face
    out = [base, _tiny_link("tcp")]
    out.append(_joint("tcp_joint", "fixed", "robotiq_85_base_link", "tcp", _origin((0, 0, z_tcp))))
    for side, sign, jname in (("left", 1.0, LEFT_PAD_JOINT), ("right", -1.0, RIGHT_PAD_JOINT)):
        link = f"robotiq_85_{side}_finger_link"
        # Link frame: on the TCP plane, at the inner pad face; +x (sign) points outwards.
        bar_len = z_tcp + PAD_LENGTH / 2 - z_finger_base
        bar_c = (
            sign * (PAD_THICKNESS + BAR_THICKNESS / 2),
            0.0,
            z_finger_base + bar_len / 2 - z_tcp,
        )
        pad_c = (sign * PAD_THICKNESS / 2, 0.0, 0.0)
        i_pad = _cyl_inertia(FINGER_MASS, 0.012, bar_len)
        out.append(
            f"<link name='{link}'>{_inertial(FINGER_MASS, pad_c, i_pad)}"
            f"{_box((PAD_THICKNESS, PAD_WIDTH, PAD_LENGTH), pad_c, _DARK)}"
            f"{_box((BAR_THICKNESS, BAR_WIDTH, bar_len), bar_c, _GREY)}</link>"
        )
        out.append(
            _joint(
                jname,
                "prismatic",
                "robotiq_85_base_link",
                link,
                _origin((0, 0, z_tcp)),
                axis=(sign, 0, 0),
                lower=0.0,
                upper=grp.GAP_MAX_M / 2,
                effort=grp.FORCE_MAX_N,
                velocity=grp.SPEED_MAX_MPS,
            )
        )
    return "".join(out)


def ur5e_2f85_urdf() -> str:
    """The URDF XML of the UR5e arm with the 2F-85 on its flange (base_link .. tool0 .. tcp)."""
    parts = ["<?xml version='1.0'?>", "<robot name='ur5e_robotiq_2f85'>"]
    # Base inertial origin at the link frame: PyBullet then places base_link exactly at the pose
    # given to loadURDF (the base is fixed, so its mass does not matter).
    parts.append(_arm_link("base_link", 4.0, com=(0.0, 0.0, 0.0)))
    parent = "base_link"
    origin = _origin(rpy=(0.0, 0.0, np.pi))  # base_link -> DH frame 0 (controller "base")
    for k, (jname, lname) in enumerate(zip(JOINT_NAMES, LINK_NAMES, strict=True)):
        parts.append(_arm_link(lname, float(LINK_MASSES[k])))
        parts.append(
            _joint(
                jname,
                "revolute",
                parent,
                lname,
                origin,
                lower=POSITION_LOWER[k],
                upper=POSITION_UPPER[k],
                effort=EFFORT_MAX[k],
                velocity=VELOCITY_MAX[k],
            )
        )
        parent = lname
        rpy = Rotation.from_euler("x", DH_ALPHA[k]).as_euler("xyz")
        origin = _origin((DH_A[k], 0.0, DH_D[k]), rpy)  # Tz(d) Tx(a) Rx(alpha): a along new x
    parts.append(_tiny_link("tool0"))
    parts.append(_joint("wrist_3-tool0", "fixed", "wrist_3_link", "tool0", origin))
    parts.append(_joint("tool0-robotiq", "fixed", "tool0", "robotiq_85_base_link", _origin()))
    parts.append(_gripper())
    parts.append("</robot>")
    return "\n".join(parts)


def write_urdf(directory: str | os.PathLike[str] | None = None) -> Path:
    """Write the URDF to ``directory`` (default: a per-user temp cache) and return its path.

    The file name carries a content hash, so concurrent processes never see a half-written or
    stale file (written to a temp name, then ``os.replace``).
    """
    text = ur5e_2f85_urdf()
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    root = Path(directory) if directory is not None else Path(tempfile.gettempdir()) / "rgbsq_urdf"
    root.mkdir(parents=True, exist_ok=True)
    path = root / f"ur5e_2f85_{digest}.urdf"
    if not path.exists():
        fd, tmp = tempfile.mkstemp(dir=root, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return path
