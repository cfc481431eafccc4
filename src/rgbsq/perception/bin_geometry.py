"""The known bin: pose and inner size, used to drop the floor and walls from the scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rgbsq.geometry import invert_transform
from rgbsq.perception.errors import PerceptionInputError


@dataclass(frozen=True)
class BinGeometry:
    """An open bin.

    Attributes:
        T_world_bin: (4, 4) pose of the bin frame: centre of the inner floor surface, z up
            (the cell's ``BinConfig.T_world_bin`` convention).
        inner_size: (3,) inner length (x), width (y) and wall height (z) [m].
    """

    T_world_bin: np.ndarray
    inner_size: np.ndarray

    def __post_init__(self) -> None:
        T = np.array(self.T_world_bin, dtype=float)
        size = np.array(self.inner_size, dtype=float).reshape(-1)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PerceptionInputError(f"T_world_bin must be a finite (4, 4), got {T.shape}")
        if size.shape != (3,) or np.any(~np.isfinite(size)) or np.any(size <= 0):
            raise PerceptionInputError(f"inner_size must be 3 positive lengths [m], got {size}")
        T.flags.writeable = False
        size.flags.writeable = False
        object.__setattr__(self, "T_world_bin", T)
        object.__setattr__(self, "inner_size", size)

    def to_bin(self, points_camera: npt.ArrayLike, T_world_camera: npt.ArrayLike) -> np.ndarray:
        """Points (N, 3) in the camera frame [m] -> (N, 3) float32 in the bin frame [m]."""
        T_bin_camera = invert_transform(self.T_world_bin) @ np.asarray(T_world_camera, float)
        p = np.asarray(points_camera, dtype=np.float32)
        if p.ndim != 2 or p.shape[1] != 3:
            raise PerceptionInputError(f"expected points (N, 3), got {p.shape}")
        R = T_bin_camera[:3, :3].astype(np.float32)
        t = T_bin_camera[:3, 3].astype(np.float32)
        # three broadcast multiply-adds: no BLAS call (slow on NaN rows and on busy cores)
        return p[:, 0:1] * R[:, 0] + p[:, 1:2] * R[:, 1] + p[:, 2:3] * R[:, 2] + t

    def over_footprint(self, points_bin: np.ndarray) -> np.ndarray:
        """Bool (N,) for points (N, 3) in the bin frame whose (x, y) lies over the inner floor."""
        p = np.asarray(points_bin)
        lx, ly, _ = (float(v) for v in self.inner_size)
        with np.errstate(invalid="ignore"):
            return (np.abs(p[..., 0]) < lx / 2) & (np.abs(p[..., 1]) < ly / 2)

    def interior(
        self,
        points_bin: np.ndarray,
        floor_margin: float = 0.004,
        wall_margin: float = 0.004,
        top_margin: float = 0.10,
        rim_overhang: float = 0.05,
    ) -> np.ndarray:
        """Bool (N,) for points (N, 3) in the bin frame that may belong to an object in the bin.

        A point counts when it is more than ``floor_margin`` above the floor and less than
        ``top_margin`` above the rim, and either more than ``wall_margin`` inside every wall
        or higher than ``wall_margin`` above the rim within ``rim_overhang`` of the inner
        footprint (objects leaning over the rim) [m]. NaN points are outside. ``top_margin``
        is 10 cm: higher points are not bin contents but e.g. the arm reaching over the bin's
        corner (with 25 cm a segment fitted 0.32 m above the floor at the corner, where the
        UR5e's upper arm passes in the transfer pose, was taken for an object and planned for).
        """
        p = np.asarray(points_bin)
        lx, ly, h = (float(v) for v in self.inner_size)
        ax, ay = np.abs(p[..., 0]), np.abs(p[..., 1])
        z = p[..., 2]
        with np.errstate(invalid="ignore"):
            inside = (ax < lx / 2 - wall_margin) & (ay < ly / 2 - wall_margin)
            over_rim = (
                (z > h + wall_margin) & (ax < lx / 2 + rim_overhang) & (ay < ly / 2 + rim_overhang)
            )
            return (inside | over_rim) & (z > floor_margin) & (z < h + top_margin)
