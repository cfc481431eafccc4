"""Points on the arm's and the gripper's surfaces for joint angles: the URDF's own shapes.

The shapes are those of :mod:`rgbsq.robot.urdf` (the cylinders of each arm link, the 2F-85's
coupling, housing and fingers), placed by the analytic forward kinematics, so no simulator is
needed: a real cell can ask what the arm covers from its measured joint states. The fingers are
taken fully open (the widest the gripper can be), so the points cover the gripper at any width.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from rgbsq.errors import InvalidInputError
from rgbsq.robot import gripper as grp
from rgbsq.robot import urdf
from rgbsq.robot.kinematics import link_frames
from rgbsq.robot.ur5e import LINK_NAMES

_AXES = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}  # (u, v, along) index per axis


def cylinder_points(radius: float, length: float, centre, axis: str, spacing: float) -> np.ndarray:
    """Points (n, 3) on a closed cylinder's side and caps [m], about ``spacing`` apart; its axis
    along ``axis`` ("x", "y" or "z") through ``centre`` (3,)."""
    n_around = max(8, int(np.ceil(2 * np.pi * radius / spacing)))
    n_along = max(2, int(np.ceil(length / spacing)) + 1)
    a = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    h = np.linspace(-length / 2, length / 2, n_along)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    side = np.concatenate([np.column_stack([radius * ring, np.full(n_around, z)]) for z in h])
    caps = [np.zeros((1, 3))]
    for r in np.arange(spacing, radius, spacing):
        caps.append(np.column_stack([r * ring, np.zeros(n_around)]))
    disc = np.concatenate(caps)
    cap_offset = np.array([0.0, 0.0, length / 2])
    local = np.concatenate([side, disc - cap_offset, disc + cap_offset])
    u, v, w = _AXES[axis]
    out = np.empty_like(local)
    out[:, u], out[:, v], out[:, w] = local[:, 0], local[:, 1], local[:, 2]
    return out + np.asarray(centre, dtype=float)


def _box(size, centre, spacing: float) -> np.ndarray:
    """Points (n, 3) on a box's faces (a grid of about ``spacing``) [m]."""
    axes = [np.linspace(-s / 2, s / 2, max(2, int(np.ceil(s / spacing)) + 1)) for s in size]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    on_face = np.any(np.isclose(np.abs(grid), np.asarray(size) / 2), axis=1)
    return grid[on_face] + np.asarray(centre, dtype=float)


@functools.lru_cache(maxsize=4)
def _gripper_points(spacing: float) -> np.ndarray:
    """Points (n, 3) of the 2F-85 in the tool0 frame, fingers fully open [m]; cached and
    read-only (shared by every call)."""
    z_body = urdf.COUPLING_HEIGHT + urdf.BODY_HEIGHT / 2
    parts = [
        cylinder_points(
            urdf.COUPLING_RADIUS,
            urdf.COUPLING_HEIGHT,
            (0, 0, urdf.COUPLING_HEIGHT / 2),
            "z",
            spacing,
        ),
        _box((*urdf.BODY_SIZE_XY, urdf.BODY_HEIGHT), (0, 0, z_body), spacing),
    ]
    z_tcp = grp.TCP_OFFSET_M
    z_base = urdf.COUPLING_HEIGHT + urdf.BODY_HEIGHT
    length = z_tcp + urdf.PAD_LENGTH / 2 - z_base
    thickness = urdf.PAD_THICKNESS + urdf.BAR_THICKNESS
    for sign in (1.0, -1.0):
        x = sign * (grp.GAP_MAX_M / 2 + thickness / 2)
        size = (thickness, max(urdf.PAD_WIDTH, urdf.BAR_WIDTH), length)
        parts.append(_box(size, (x, 0.0, z_base + length / 2), spacing))
    points = np.concatenate(parts)
    points.flags.writeable = False
    return points


@functools.lru_cache(maxsize=4)
def _link_points(spacing: float) -> tuple[np.ndarray, ...]:
    """Points of base_link, then of each LINK_NAMES link, in their link frames [m]."""
    names = ("base_link", *LINK_NAMES)
    links = tuple(
        np.concatenate([cylinder_points(*shape, spacing) for shape in urdf.ARM_CYLINDERS[name]])
        for name in names
    )
    for points in links:  # cached: shared by every call
        points.flags.writeable = False
    return links


def _moving_link_frames(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(URDF frames (..., 6, 4, 4) of the six moving links, tool0 (..., 4, 4)) in base_link."""
    F = link_frames(q)  # (..., 7, 4, 4)
    c, s = np.cos(q), np.sin(q)
    Rz = np.zeros((*q.shape, 4, 4))
    Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1] = c, -s, s, c
    Rz[..., 2, 2] = Rz[..., 3, 3] = 1.0
    return F[..., :6, :, :] @ Rz, F[..., 6, :, :]


def per_link_surface_points(
    q: npt.ArrayLike, links: tuple[str, ...], spacing: float = 0.015
) -> list[np.ndarray]:
    """Points on the surface of each arm link named in ``links`` (of LINK_NAMES) in
    ``base_link``, one (..., n_k, 3) array [m] per link in the order of ``links``, for joints
    ``q`` (..., 6) [rad] (one forward kinematics for all of them)."""
    q = np.asarray(q, dtype=float)
    unknown = [n for n in links if n not in LINK_NAMES]
    if unknown:
        raise InvalidInputError(f"unknown arm links {unknown}; known: {LINK_NAMES}")
    frames, _ = _moving_link_frames(q)
    points = _link_points(spacing)[1:]
    out = []
    for name in links:
        k = LINK_NAMES.index(name)
        T = frames[..., k, :, :]
        out.append(points[k] @ np.swapaxes(T[..., :3, :3], -1, -2) + T[..., None, :3, 3])
    return out


def link_surface_points(
    q: npt.ArrayLike, links: tuple[str, ...], spacing: float = 0.015
) -> np.ndarray:
    """:func:`per_link_surface_points` concatenated: (..., N, 3) [m] in ``base_link``."""
    return np.concatenate(per_link_surface_points(q, links, spacing), axis=-2)


def arm_surface_points(q: npt.ArrayLike, spacing: float = 0.015) -> np.ndarray:
    """Points on the arm and gripper surfaces in ``base_link``, (..., N, 3) [m], for joints
    ``q`` (..., 6) [rad]; neighbouring points lie about ``spacing`` [m] apart.

    URDF link ``k`` (shoulder .. wrist 3) turns with joint ``k`` about the z of DH frame ``k``,
    so its frame is ``link_frames(q)[k] @ Rz(q_k)``; the gripper is fixed to tool0.
    """
    q = np.asarray(q, dtype=float)
    links = _link_points(spacing)
    out = [np.broadcast_to(links[0], (*q.shape[:-1], *links[0].shape))]
    out.append(link_surface_points(q, LINK_NAMES, spacing))
    _, T = _moving_link_frames(q)
    g = _gripper_points(spacing)
    out.append(g @ np.swapaxes(T[..., :3, :3], -1, -2) + T[..., None, :3, 3])
    return np.concatenate(out, axis=-2)
