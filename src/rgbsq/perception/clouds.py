"""Per-instance partial point clouds from a depth map and an instance-id mask."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics, point_map
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.images import validate_depth


@dataclass(frozen=True)
class InstanceCloud:
    """The observed points of one object instance.

    Attributes:
        instance_id: the value of this object's pixels in the instance-id mask (>= 1).
        points_camera: (N, 3) float32 points in the camera optical frame [m].
        mask_area: number of mask pixels [px] (before dropping invalid depth and bin points).
        stamp: passed through from the source image (any type; e.g. a ROS Time or seconds).
    """

    instance_id: int
    points_camera: np.ndarray
    mask_area: int
    stamp: Any = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points_camera, dtype=np.float32)
        if p.ndim != 2 or p.shape[1] != 3:
            raise PerceptionInputError(f"points_camera must be (N, 3), got {p.shape}")
        if int(self.instance_id) < 1:
            raise PerceptionInputError(f"instance_id must be >= 1, got {self.instance_id}")
        p.flags.writeable = False
        object.__setattr__(self, "points_camera", p)
        object.__setattr__(self, "instance_id", int(self.instance_id))
        object.__setattr__(self, "mask_area", int(self.mask_area))

    @property
    def num_points(self) -> int:
        return int(self.points_camera.shape[0])


def validate_instance_mask(instance_mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Check an instance-id mask (H, W) of integers >= 0 and return it as int32."""
    m = np.asarray(instance_mask)
    if m.shape != tuple(shape):
        raise PerceptionInputError(f"instance mask shape {m.shape} does not match image {shape}")
    if not np.issubdtype(m.dtype, np.integer):
        raise PerceptionInputError(f"instance mask must be integers, got {m.dtype}")
    if m.size and m.min() < 0:
        raise PerceptionInputError(f"instance mask ids must be >= 0, got min {m.min()}")
    return m.astype(np.int32, copy=False)


def extract_instance_clouds(
    depth: np.ndarray,
    instance_mask: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray | None = None,
    bin_geometry: BinGeometry | None = None,
    min_points: int = 50,
    stamp: Any = None,
    floor_margin: float = 0.004,
    wall_margin: float = 0.0,
    min_footprint_fraction: float = 0.5,
) -> list[InstanceCloud]:
    """One :class:`InstanceCloud` per mask id with at least ``min_points`` usable points.

    Points with invalid depth are skipped; with ``bin_geometry`` and ``T_world_camera``, points
    within ``floor_margin`` of the bin floor or outside the walls (less ``wall_margin``) are
    removed too, and so is an instance with less than ``min_footprint_fraction`` of its points
    over the bin's inner floor: an object leaning over the rim still lies mostly over the
    floor, while what is only seen above the rim outside it (the UR5e's shoulder and upper arm
    beside the bin's corner while it places into the other bin) is not bin content and was
    planned for as an object. Sorted by instance id.

    Args:
        depth: (H, W) float [m], NaN/<=0 invalid.
        instance_mask: (H, W) int, 0 = background.
        intrinsics: camera of both images.
    """
    z = validate_depth(depth, intrinsics)
    ids = validate_instance_mask(instance_mask, intrinsics.shape)
    if min_points < 1:
        raise PerceptionInputError(f"min_points must be >= 1, got {min_points}")
    if not 0.0 <= min_footprint_fraction <= 1.0:
        raise PerceptionInputError(
            f"min_footprint_fraction must be in [0, 1], got {min_footprint_fraction}"
        )
    areas = np.bincount(ids.ravel())
    P = point_map(z, intrinsics).reshape(-1, 3)
    flat = ids.ravel()
    keep = (flat > 0) & np.isfinite(P[:, 2])
    over_floor = np.ones(flat.shape, dtype=bool)
    if bin_geometry is not None and T_world_camera is not None:
        sel = np.flatnonzero(keep)
        P_bin = bin_geometry.to_bin(P[sel], T_world_camera)
        inside = bin_geometry.interior(P_bin, floor_margin, wall_margin)
        keep[sel[~inside]] = False
        over_floor[sel] = bin_geometry.over_footprint(P_bin)
    idx = np.flatnonzero(keep)
    order = np.argsort(flat[idx], kind="stable")
    idx = idx[order]
    labels = flat[idx]
    bounds = np.searchsorted(labels, np.arange(1, areas.size + 1))
    clouds = []
    for k in range(1, areas.size):
        lo, hi = bounds[k - 1], bounds[k]
        if hi - lo >= min_points and over_floor[idx[lo:hi]].mean() >= min_footprint_fraction:
            clouds.append(InstanceCloud(k, P[idx[lo:hi]], int(areas[k]), stamp))
    return clouds
