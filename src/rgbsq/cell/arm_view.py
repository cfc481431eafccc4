"""Whether the arm hides part of the source bin from the fixed camera, from joint angles alone.

The planner's image must show the bin without the arm in it, nor the object it carries (either
in the masks becomes an "object" that is fitted and planned for, and what lies under it is not
seen). :class:`SourceBinView` projects the arm's surface points
(:func:`rgbsq.robot.surface.arm_surface_points`, the URDF's own shapes) and those of the carried
object (:class:`HeldObject`, points fixed to the TCP that bound the grasped object) into the
camera and tests them against the image region of the source bin: the convex hull of its inner
floor and of its opening 2 cm above the rim (objects piled a little higher still count as in the
bin), grown by ``margin_px``. Conservative by construction: the fingers are taken fully open, the
object fills its SQ's bounding sphere and the column below the grasp down to the bin floor, and
the pixel margin covers the gaps between sampled points. Geometry only, so a real cell can run
it on its measured joint states;
`test/unit/test_cell_arm_view.py` checks it against the simulator's rendered robot and object
pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull

from rgbsq.errors import InvalidInputError
from rgbsq.geometry import invert_transform
from rgbsq.geometry.transforms import transform_points
from rgbsq.robot.kinematics import fk_tcp
from rgbsq.robot.surface import arm_surface_points, cylinder_points
from rgbsq.sim.config import CellConfig
from rgbsq.sq.sampling import sample_surface_local

#: height above the rim up to which an object still counts as in the bin [m] (as the cell's own
#: in-bin test)
ABOVE_RIM_M = 0.02

#: radius of the sphere about the TCP taken for a carried object whose SQ is not known [m]
UNKNOWN_HELD_RADIUS_M = 0.15

#: least radius of the column a carried object may fill below the grasp [m] (a bottle fitted
#: by its cap is wider further down)
MIN_HANG_RADIUS_M = 0.04


def _sphere(centre: np.ndarray, radius: float, spacing: float) -> np.ndarray:
    """Points (n, 3) on a sphere, about ``spacing`` [m] apart (the SQ core's near-uniform
    sampling of an SQ with equal scales and unit shapes)."""
    n = max(16, int(np.ceil(4 * np.pi * radius**2 / spacing**2)))
    return centre + sample_surface_local(np.full(3, radius), np.ones(2), n)


@dataclass(frozen=True, eq=False)
class HeldObject:
    """A carried object as points fixed to the TCP, ``points_tcp`` (n, 3) in the TCP frame [m].

    :meth:`around` takes the union of two bounds, since a fit may show only the object's top (an
    upright bottle is fitted by its cap): the grasped SQ's bounding sphere, and the column the
    object may fill below the grasp down to the bin floor it was lifted from (as wide as the SQ's
    largest semi-axis, at least :data:`MIN_HANG_RADIUS_M`), both plus a margin.
    """

    points_tcp: np.ndarray

    @staticmethod
    def around(
        T_world_tcp: np.ndarray,
        centre_world: npt.ArrayLike | None,
        scales: npt.ArrayLike | None,
        floor_z: float,
        margin_m: float = 0.02,
        spacing: float = 0.015,
    ) -> HeldObject:
        """The object grasped with the TCP at ``T_world_tcp`` (4, 4) whose SQ has ``scales``
        (3,) [m] and centre ``centre_world`` (3,) [m] (both None: not known, then a sphere of
        :data:`UNKNOWN_HELD_RADIUS_M` about the TCP), lifted from a floor at world z
        ``floor_z`` [m]."""
        T = np.asarray(T_world_tcp, dtype=float)
        if scales is None or centre_world is None:
            centre, radius, width = T[:3, 3], UNKNOWN_HELD_RADIUS_M, UNKNOWN_HELD_RADIUS_M
        else:
            centre = np.asarray(centre_world, dtype=float)
            scales = np.asarray(scales, dtype=float)
            if centre.shape != (3,) or scales.shape != (3,) or not np.all(np.isfinite(scales)):
                raise InvalidInputError("a held object needs a centre (3,) and scales (3,) [m]")
            radius, width = float(np.linalg.norm(scales)), float(np.max(scales))
        parts = [_sphere(centre, radius + margin_m, spacing)]
        hang = float(T[2, 3]) - float(floor_z)
        if hang > 0.0:
            column_radius = max(width, MIN_HANG_RADIUS_M) + margin_m
            length = hang + margin_m
            column_centre = T[:3, 3] - np.array([0.0, 0.0, length / 2])  # hangs from the TCP
            parts.append(cylinder_points(column_radius, length, column_centre, "z", spacing))
        return HeldObject(transform_points(invert_transform(T), np.concatenate(parts)))


@dataclass(frozen=True, eq=False)
class SourceBinView:
    """The source bin's region in the fixed camera's image.

    K: (3, 3) intrinsics [px]; T_camera_world: (4, 4) world → optical frame; T_world_base:
    (4, 4) robot base in the world; edges: (m, 3) lines a·u + b·v + c >= 0 inside the region
    (unit normals, [px]); size: (width, height) [px]; margin_px: how far outside the region a
    point still counts [px]; near: points closer than this to the camera are ignored [m].
    """

    K: np.ndarray
    T_camera_world: np.ndarray
    T_world_base: np.ndarray
    edges: np.ndarray
    size: tuple[int, int]
    margin_px: float
    near: float

    @staticmethod
    def of(cell: CellConfig, margin_px: float = 25.0) -> SourceBinView:
        """The view of ``cell``'s camera on its source bin."""
        if not (np.isfinite(margin_px) and 0.0 <= margin_px <= 500.0):
            raise InvalidInputError(f"margin_px must be in [0, 500] px, got {margin_px}")
        cam = cell.camera
        b = cell.source_bin
        lx, ly, h = b.inner_size
        corners = np.array(
            [
                (sx * lx / 2, sy * ly / 2, z, 1.0)
                for z in (0.0, h + ABOVE_RIM_M)
                for sx in (-1, 1)
                for sy in (-1, 1)
            ]
        )
        T_camera_world = np.linalg.inv(cam.T_world_camera)
        p_cam = (corners @ (T_camera_world @ b.T_world_bin).T)[:, :3]
        if np.any(p_cam[:, 2] <= cam.near):
            raise InvalidInputError("the source bin is not in front of the camera")
        uv = (p_cam @ cam.K.T)[:, :2] / p_cam[:, 2:3]
        hull = ConvexHull(uv)
        # scipy's hull equations: n·x + d <= 0 inside; flip to >= 0 inside
        edges = -hull.equations
        return SourceBinView(
            K=cam.K,
            T_camera_world=T_camera_world,
            T_world_base=np.asarray(cell.T_world_base, dtype=float),
            edges=edges,
            size=(cam.width, cam.height),
            margin_px=float(margin_px),
            near=float(cam.near),
        )

    def pixels(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(uv (..., 2) [px], in front (...,) bool) of world points (..., 3) [m]."""
        R, t = self.T_camera_world[:3, :3], self.T_camera_world[:3, 3]
        p = points_world @ R.T + t
        z = p[..., 2]
        front = z > self.near
        uv = (p @ self.K.T)[..., :2] / np.where(front, z, 1.0)[..., None]
        return uv, front

    def covers(self, uv: np.ndarray) -> np.ndarray:
        """Whether pixels (..., 2) lie in the bin's region grown by margin_px, within the image."""
        inside = np.all(uv @ self.edges[:, :2].T + self.edges[:, 2] >= -self.margin_px, axis=-1)
        w, h = self.size
        m = self.margin_px
        in_image = (
            (uv[..., 0] >= -m)
            & (uv[..., 0] <= w - 1 + m)
            & (uv[..., 1] >= -m)
            & (uv[..., 1] <= h - 1 + m)
        )
        return inside & in_image

    def arm_hides_bin(self, q: npt.ArrayLike, held: HeldObject | None = None) -> np.ndarray | bool:
        """Whether any part of the arm or gripper at joints ``q`` (..., 6) [rad], or of the
        object it carries (``held``), shows in the bin's region: (...,) bool (a bool for one q)."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (6,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q must be (..., 6) finite joint angles, got shape {q.shape}")
        P = arm_surface_points(q)
        if held is not None:
            T = fk_tcp(q)
            H = held.points_tcp @ np.swapaxes(T[..., :3, :3], -1, -2) + T[..., None, :3, 3]
            P = np.concatenate([P, H], axis=-2)
        Pw = P @ self.T_world_base[:3, :3].T + self.T_world_base[:3, 3]
        uv, front = self.pixels(Pw)
        hidden = np.any(front & self.covers(uv), axis=-1)
        return bool(hidden) if hidden.ndim == 0 else hidden

    def clear_from(self, positions: npt.ArrayLike, held: HeldObject | None = None) -> int | None:
        """First index of the joint path ``positions`` (n, 6) [rad] from which the arm (and
        ``held``) stays out of the bin's region to the end; None when its last sample is still
        in it."""
        hides = np.asarray(self.arm_hides_bin(np.atleast_2d(positions), held))
        if hides[-1]:
            return None
        last_in = np.flatnonzero(hides)
        return int(last_in[-1]) + 1 if len(last_in) else 0
