"""The SQ quality gate of the RGB-SQ Grasp paper (§III-D): keep grasps from well-fitted regions.

The SQ's surface samples t_i carry per-point scores C_i = exp(−d_i)/Z (computed by the fitting
stage, :class:`rgbsq.grasping.SurfaceQuality`). The samples are split into regions R_k by a
cubic grid of edge ``region_size`` (the paper's "N regions, N based on the size of the SQ"; the
region definition is not published, superquadrics.md §8), and each region gets the mean C̄_k.
A grasp's two contacts fall into the region of their nearest sample; the grasp passes when both
regions have C̄_k > sigma, and its ``quality`` is the smaller of the two means.

The gate asks whether the SQ's surface has cloud points on it. :func:`unexplained_share` asks
the converse, whether the cloud has the SQ around it: a thin plate fitted to one arm of an
L-bracket is all supported by points, yet leaves the other arm's points outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rgbsq.errors import InvalidInputError
from rgbsq.grasping.types import SurfaceQuality
from rgbsq.sq import Superquadric


@dataclass(frozen=True, eq=False)
class RegionQuality:
    """Regions of one SQ's quality samples.

    tree: KD-tree over the samples (M, 3) [m]; region_of_point: (M,) region index;
    region_mean: (N,) C̄_k of each region; region_size: [m].
    """

    tree: cKDTree
    region_of_point: np.ndarray
    region_mean: np.ndarray
    region_size: float

    @staticmethod
    def build(quality: SurfaceQuality, region_size: float) -> RegionQuality:
        if region_size <= 0:
            raise InvalidInputError(f"region_size must be > 0 m, got {region_size}")
        cells = np.floor(quality.points / region_size).astype(np.int64)
        _, region, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
        region = region.reshape(-1)
        sums = np.bincount(region, weights=quality.scores, minlength=len(counts))
        return RegionQuality(cKDTree(quality.points), region, sums / counts, float(region_size))

    def contact_quality(self, contacts: np.ndarray) -> np.ndarray:
        """Mean quality (K, 2) of the regions of contacts (K, 2, 3) [m]."""
        c = np.asarray(contacts, dtype=float)
        if c.ndim != 3 or c.shape[1:] != (2, 3):
            raise InvalidInputError(f"contacts must be (K, 2, 3), got {c.shape}")
        if len(c) == 0:
            return np.zeros((0, 2))
        _, idx = self.tree.query(c.reshape(-1, 3))
        return self.region_mean[self.region_of_point[idx]].reshape(-1, 2)


def gate(
    region_quality: RegionQuality | None, contacts: np.ndarray, sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """(passes (K,) bool, quality (K,)) for candidates with contacts (K, 2, 3).

    Without quality information every candidate passes with quality NaN.
    """
    k = len(contacts)
    if region_quality is None:
        return np.ones(k, dtype=bool), np.full(k, np.nan)
    q = region_quality.contact_quality(contacts).min(axis=1)
    return q > sigma, q


def unexplained_share(sq: Superquadric, cloud: np.ndarray, distance: float) -> float:
    """Share of the finite points of ``cloud`` (N, 3) [m, world] that lie more than ``distance``
    [m] outside ``sq`` (world frame), by radial distance (:meth:`Superquadric.radial_distance`,
    an upper bound on the Euclidean one); 0.0 without finite points."""
    if distance < 0:
        raise InvalidInputError(f"distance must be >= 0 m, got {distance}")
    pts = np.asarray(cloud, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return 0.0
    return float(np.mean(sq.radial_distance(pts) > distance))
