"""Per-instance point-cloud preprocessing before SQ fitting (paper §III-C "Pre-processing Stage").

Pipeline (:func:`preprocess_cloud`): validate → drop non-finite rows → optional support-plane
removal (RANSAC plane, only if it lies *below* the object along ``up``) → statistical outlier
removal → keep the largest DBSCAN cluster (RANSAC / consistency step against stray segments)
→ farthest-point sampling to exactly ``n_points`` (2000), padding by repetition if fewer.

Every failure raises :class:`BadCloudError` with a machine-readable ``reason`` so callers can
report per instance and carry on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from rgbsq.errors import InvalidInputError

MIN_POINTS = 50
MAX_EXTENT_M = 1.0
N_POINTS = 2000


class BadCloudError(InvalidInputError):
    """An instance cloud that cannot be fitted; ``reason`` is one of ``REASONS``."""

    REASONS = ("bad_shape", "empty", "too_few_points", "non_finite", "too_large")

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(f"{reason}: {message}")
        self.reason = reason


def validate_cloud(
    points: npt.ArrayLike,
    min_points: int = MIN_POINTS,
    max_extent: float = MAX_EXTENT_M,
    allow_non_finite: bool = False,
) -> np.ndarray:
    """Return the cloud as float64 (N, 3) [m] or raise :class:`BadCloudError`.

    With ``allow_non_finite`` rows containing NaN/inf are dropped instead of rejected.
    ``max_extent`` bounds the largest bounding-box side [m] (a bin object is < 1 m).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise BadCloudError("bad_shape", f"expected points (N, 3), got shape {p.shape}")
    if len(p) == 0:
        raise BadCloudError("empty", "the cloud has no points")
    finite = np.all(np.isfinite(p), axis=1)
    if not finite.all():
        if not allow_non_finite:
            raise BadCloudError(
                "non_finite", f"{int((~finite).sum())} of {len(p)} rows are NaN/inf"
            )
        p = p[finite]
    if len(p) < min_points:
        raise BadCloudError(
            "too_few_points", f"{len(p)} valid points, at least {min_points} needed"
        )
    extent = float((p.max(axis=0) - p.min(axis=0)).max())
    if extent > max_extent:
        raise BadCloudError("too_large", f"extent {extent:.3f} m exceeds {max_extent} m")
    return p


def _o3d_cloud(points: np.ndarray):
    import open3d as o3d

    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(points)
    return pc


def remove_support_plane(
    points: np.ndarray,
    up: npt.ArrayLike,
    distance: float = 0.003,
    max_tilt_deg: float = 25.0,
    min_fraction: float = 0.1,
    seed: int = 0,
    max_fraction: float = 0.75,
) -> np.ndarray:
    """Drop a residual support plane (bin floor / neighbour top) under the object.

    A RANSAC plane (open3d ``segment_plane``, threshold ``distance`` [m]) is removed only if its
    normal is within ``max_tilt_deg`` of ``up`` (3,), it holds ≥ ``min_fraction`` and at most
    ``max_fraction`` of the points, and ≥ 90 % of the other points lie above it — so the flat
    top face of a box seen from above is kept, and so is the inner floor of an upright
    U-channel whose walls show only as a few points above it (removing that floor, 95 % of
    the cloud, left 48 points and no fit: ``rgbsq eval pick-physics --perception pipeline
    --only u_channel``). Returns the remaining points (M, 3).
    """
    import open3d as o3d

    up_v = np.asarray(up, dtype=float)
    up_v = up_v / np.linalg.norm(up_v)
    o3d.utility.random.seed(seed)
    model, idx = _o3d_cloud(points).segment_plane(distance, 3, 200)
    normal = np.asarray(model[:3], dtype=float)
    norm = np.linalg.norm(normal)
    if not min_fraction * len(points) <= len(idx) <= max_fraction * len(points) or norm == 0:
        return points
    normal, offset = normal / norm, model[3] / norm
    if normal @ up_v < 0:
        normal, offset = -normal, -offset
    if np.degrees(np.arccos(min(1.0, normal @ up_v))) > max_tilt_deg:
        return points
    mask = np.ones(len(points), bool)
    mask[idx] = False
    rest = points[mask]
    if len(rest) < MIN_POINTS or np.mean(rest @ normal + offset > 0) < 0.9:
        return points
    return rest


def remove_outliers(
    points: np.ndarray, nb_neighbors: int = 20, std_ratio: float = 2.0, cluster_factor: float = 4.0
) -> np.ndarray:
    """Statistical outlier removal, then keep the largest DBSCAN cluster.

    DBSCAN ``eps`` = ``cluster_factor`` × the median nearest-neighbour spacing, so it adapts
    to the cloud density. Returns the kept points (M, 3).
    """
    pc = _o3d_cloud(points)
    _, keep = pc.remove_statistical_outlier(
        nb_neighbors=min(nb_neighbors, len(points) - 1), std_ratio=std_ratio
    )
    p = points[np.asarray(keep, dtype=int)]
    if len(p) < MIN_POINTS:
        return p
    spacing = float(np.median(cKDTree(p).query(p, k=2)[0][:, 1]))
    labels = np.asarray(
        _o3d_cloud(p).cluster_dbscan(eps=max(cluster_factor * spacing, 1e-4), min_points=5)
    )
    if labels.max() < 0:
        return p
    largest = np.bincount(labels[labels >= 0]).argmax()
    return p[labels == largest]


def farthest_point_sample(points: np.ndarray, n: int = N_POINTS) -> np.ndarray:
    """Exactly ``n`` points (n, 3): open3d FPS (start index 0) or repetition padding if fewer."""
    if len(points) >= n:
        out = _o3d_cloud(points).farthest_point_down_sample(n)
        return np.asarray(out.points)
    reps = np.resize(np.arange(len(points)), n)
    return points[reps]


@dataclass(frozen=True)
class PreprocessResult:
    """points: (n_points, 3) [m] same frame as the input; counts after each stage."""

    points: np.ndarray
    n_input: int
    n_valid: int
    n_inliers: int


def preprocess_cloud(
    points: npt.ArrayLike,
    n_points: int = N_POINTS,
    up: npt.ArrayLike | None = None,
    min_points: int = MIN_POINTS,
    max_extent: float = MAX_EXTENT_M,
    std_ratio: float = 2.0,
) -> PreprocessResult:
    """Full preprocessing of one instance cloud (N, 3) [m]; raises :class:`BadCloudError`.

    up: (3,) "up" direction in the cloud's frame to enable support-plane removal (e.g. the world
    z axis expressed in the camera frame); None skips that step. std_ratio: of the statistical
    outlier removal (:func:`remove_outliers`).
    """
    raw = np.asarray(points, dtype=float)
    n_input = len(raw) if raw.ndim == 2 else 0
    p = validate_cloud(raw, min_points, max_extent, allow_non_finite=True)
    n_valid = len(p)
    if up is not None:
        p = remove_support_plane(p, up)
    p = remove_outliers(p, std_ratio=std_ratio)
    if len(p) < min_points:
        raise BadCloudError("too_few_points", f"{len(p)} points left after outlier removal")
    return PreprocessResult(farthest_point_sample(p, n_points), n_input, n_valid, len(p))
