"""Foreground the masks left out: bin content in no instance, for the planning scene.

The mask backends drop what they cannot make an instance of: the geometric masks every
component under ``min_area_px`` (the 6 mm wall tops of a U-channel standing open side up), SAM 2
whatever it does not segment. Such surfaces are still there, and a gripper that comes down on
them collides. MoveIt plans against an occupancy map of the whole depth image for the same
reason; this module gives the grasp planner the part of the depth image that no instance
cloud carries, so it can check the fingers against it (:func:`rgbsq.grasping.planner.build_scene`).

What counts: pixels with measured depth inside the bin volume (above the floor, inside the
walls, as :func:`rgbsq.perception.masks_geometric.foreground_mask`) that belong to no instance
with a cloud. Depth noise puts isolated pixels there too: a ToF camera's flying pixels at
every occluding edge, one or two pixels wide. A morphological opening removes those thin runs
and a minimum area the specks that survive it. On the simulated cell's first frames under
``tof`` noise, the unsegmented pixels on no object (in the simulator's segmentation) and more
than 6 mm from every instance's points went from 294–641 per frame to 0–1; under ``ideal``
depth every kept pixel lies on an object (throwaway diagnostic of 2026-12-21, seeds 0–7;
see the README).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from rgbsq.errors import ConfigError
from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics, backproject
from rgbsq.perception.clouds import validate_instance_mask
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.images import validate_depth
from rgbsq.perception.masks_geometric import foreground_mask


@dataclass(frozen=True)
class UnsegmentedConfig:
    """Settings of :func:`unsegmented_points`.

    Attributes:
        floor_margin, wall_margin: pixels nearer the bin floor / inside a wall are not
            foreground [m] (the geometric masks' defaults).
        opening_px: side of the square kernel of the morphological opening [px]; runs thinner
            than this (flying pixels along edges) go. 1 = no opening.
        min_area_px: 8-connected groups smaller than this after the opening go [px].
    """

    floor_margin: float = 0.006
    wall_margin: float = 0.006
    opening_px: int = 3
    min_area_px: int = 20

    def __post_init__(self) -> None:
        if not (0.0 <= self.floor_margin <= 0.1 and 0.0 <= self.wall_margin <= 0.1):
            raise ConfigError(
                "floor_margin and wall_margin must be in [0, 0.1] m, got "
                f"{self.floor_margin}, {self.wall_margin}"
            )
        if not 1 <= self.opening_px <= 15:
            raise ConfigError(f"opening_px must be in [1, 15], got {self.opening_px}")
        if not 1 <= self.min_area_px <= 100000:
            raise ConfigError(f"min_area_px must be in [1, 100000], got {self.min_area_px}")


def unsegmented_pixels(
    depth: np.ndarray,
    instance_mask: np.ndarray,
    instance_ids: Iterable[int],
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray,
    bin_geometry: BinGeometry,
    cfg: UnsegmentedConfig | None = None,
) -> np.ndarray:
    """Bool (H, W): measured bin content in none of ``instance_ids``' mask pixels.

    Args:
        depth: (H, W) float [m], NaN / <= 0 invalid (measured depth, not filled in).
        instance_mask: (H, W) int ids, 0 = background.
        instance_ids: the ids whose pixels are accounted for (those with a cloud); the pixels
            of other ids (too few points) count as unsegmented.
        T_world_camera: (4, 4) camera pose; bin_geometry: the bin.
    """
    cfg = cfg or UnsegmentedConfig()
    z = validate_depth(depth, intrinsics)
    ids = validate_instance_mask(instance_mask, intrinsics.shape)
    T = np.asarray(T_world_camera, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise PerceptionInputError(f"T_world_camera must be a finite (4, 4), got {T.shape}")
    inside = foreground_mask(z, intrinsics, T, bin_geometry, cfg.floor_margin, cfg.wall_margin)
    accounted = np.isin(ids, np.fromiter((int(i) for i in instance_ids), dtype=np.int64))
    loose = (inside & ~accounted).astype(np.uint8)
    if cfg.opening_px > 1:
        kernel = np.ones((cfg.opening_px, cfg.opening_px), np.uint8)
        loose = cv2.morphologyEx(loose, cv2.MORPH_OPEN, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(loose, connectivity=8)
    big = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= cfg.min_area_px)
    big = big[big > 0]
    return np.isin(labels, big) if n > 1 else np.zeros(z.shape, dtype=bool)


def unsegmented_points(
    depth: np.ndarray,
    instance_mask: np.ndarray,
    instance_ids: Iterable[int],
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray | None,
    bin_geometry: BinGeometry | None,
    cfg: UnsegmentedConfig | None = None,
) -> np.ndarray:
    """(N, 3) float32 points in the camera optical frame [m] of :func:`unsegmented_pixels`.

    Without a bin or a camera pose nothing tells bin content from the floor and the walls,
    so the result is empty (0, 3).
    """
    if bin_geometry is None or T_world_camera is None:
        return np.zeros((0, 3), dtype=np.float32)
    pixels = unsegmented_pixels(
        depth, instance_mask, instance_ids, intrinsics, T_world_camera, bin_geometry, cfg
    )
    return backproject(depth, intrinsics, pixels)
