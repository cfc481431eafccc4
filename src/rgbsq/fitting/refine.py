"""Post-fit refinement of an SQ against its observed cloud, and per-surface quality scores.

* :func:`icp_refine` – the paper's "Registration Refinement": rigid ICP (open3d) of the SQ's
  surface samples to the cloud; only the samples facing the camera are used for partial clouds
  so that the unseen back does not pull the pose. Shape and scales are kept.
* :func:`refine_superquadric` – all 11 parameters re-optimised from the given SQ with the
  partial-aware objective of :mod:`rgbsq.fitting.optim_fitter` (observed points on the surface,
  camera-facing samples near observed points, unseen sides only held by a prior towards the start).
* :func:`quality_per_point` – the paper's C_i = exp(−d_i)/Z on SQ surface samples, with d_i the
  distance [m] from sample i to its nearest cloud point divided by ``scale`` [m] (default 5 mm,
  so C = e⁻¹ at 5 mm deviation), and Z = 1 so C ∈ (0, 1] is comparable across objects.
  Unseen parts of the SQ get low quality: nothing confirms them.
* :func:`region_quality` – mean C over k-means regions of the surface samples (for the grasp
  planner's threshold σ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.cluster.vq import kmeans2
from scipy.spatial import cKDTree

from rgbsq.errors import InvalidInputError
from rgbsq.fitting.optim_fitter import FitResult, fit_superquadric
from rgbsq.sq import Superquadric

QUALITY_SCALE_M = 0.005


def _check_cloud(cloud: npt.ArrayLike) -> np.ndarray:
    c = np.asarray(cloud, dtype=float)
    if c.ndim != 2 or c.shape[1] != 3 or len(c) < 3 or not np.all(np.isfinite(c)):
        raise InvalidInputError(f"expected a finite cloud (N >= 3, 3), got {c.shape}")
    return c


def visible_samples(sq: Superquadric, n: int, viewpoint: npt.ArrayLike | None) -> np.ndarray:
    """Surface samples (M, 3) facing ``viewpoint`` (3,) (all of the n samples when None)."""
    s = sq.sample_surface(n)
    if viewpoint is None:
        return s
    to_cam = np.asarray(viewpoint, dtype=float) - s
    return s[np.einsum("ij,ij->i", sq.normals(s), to_cam) > 0.0]


@dataclass(frozen=True)
class IcpResult:
    """superquadric: moved SQ; T_delta (4, 4): rigid motion applied in the parent frame
    (new = T_delta @ old); fitness: share of SQ samples with a cloud point within the max
    distance; inlier_rmse [m]."""

    superquadric: Superquadric
    T_delta: np.ndarray
    fitness: float
    inlier_rmse: float


def icp_refine(
    sq: Superquadric,
    cloud: npt.ArrayLike,
    *,
    viewpoint: npt.ArrayLike | None = (0.0, 0.0, 0.0),
    max_distance: float = 0.01,
    point_to_plane: bool = True,
    n_samples: int = 2000,
    max_iterations: int = 30,
) -> IcpResult:
    """Rigid ICP of the SQ surface to ``cloud`` (N, 3) [m] (same frame as ``sq``).

    viewpoint: camera centre in that frame (default origin = camera frame); None uses every
    sample (complete clouds). point_to_plane uses the analytic SQ normals of the source.
    """
    import open3d as o3d

    c = _check_cloud(cloud)
    src_pts = visible_samples(sq, n_samples, viewpoint)
    if len(src_pts) < 3:
        raise InvalidInputError("no SQ surface sample faces the viewpoint; check the frame")
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src_pts))
    tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(c))
    reg = o3d.pipelines.registration
    if point_to_plane:
        # open3d's point-to-plane needs target normals; estimate them on the cloud and orient
        # them towards the camera (or outwards from the SQ centre)
        tgt.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=20))
        if viewpoint is not None:
            tgt.orient_normals_towards_camera_location(np.asarray(viewpoint, dtype=float))
        method = reg.TransformationEstimationPointToPlane()
    else:
        method = reg.TransformationEstimationPointToPoint()
    res = reg.registration_icp(
        src,
        tgt,
        max_distance,
        np.eye(4),
        method,
        reg.ICPConvergenceCriteria(max_iteration=max_iterations),
    )
    T = np.array(res.transformation)
    return IcpResult(sq.transformed(T), T, float(res.fitness), float(res.inlier_rmse))


def refine_superquadric(
    sq: Superquadric,
    cloud: npt.ArrayLike,
    *,
    viewpoint: npt.ArrayLike | None = (0.0, 0.0, 0.0),
    prior_weight: float = 0.002,
    coverage_weight: float = 1.0,
    max_nfev: int = 30,
) -> FitResult:
    """Re-optimise all 11 parameters of ``sq`` against a partial ``cloud`` (N, 3) [m].

    viewpoint None treats the cloud as complete. ``prior_weight`` holds log-scales and exponents
    near the start (the only constraint on the unseen side); it is weak (0.002) because a
    stronger one keeps a wrong start's thickness where the visible side faces say otherwise.
    ``coverage_weight`` (camera-facing SQ samples must be near observed points) is higher than
    the from-scratch fitter's default: starting from a network guess it is what pulls a
    too-thick SQ back onto the visible surface.
    """
    c = _check_cloud(cloud)
    return fit_superquadric(
        c,
        partial=viewpoint is not None,
        init=sq,
        viewpoint=viewpoint,
        prior_weight=prior_weight,
        coverage_weight=coverage_weight,
        max_nfev=max_nfev,
    )


def quality_per_point(
    sq: Superquadric,
    cloud: npt.ArrayLike,
    *,
    n_samples: int = 2000,
    scale: float = QUALITY_SCALE_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples (n, 3) [m] and their quality C (n,) ∈ (0, 1] = exp(−d / scale)."""
    if scale <= 0:
        raise InvalidInputError(f"scale must be > 0 m, got {scale}")
    c = _check_cloud(cloud)
    pts = sq.sample_surface(n_samples)
    d = cKDTree(c).query(pts, k=1)[0]
    return pts, np.exp(-d / scale)


@dataclass(frozen=True)
class RegionQuality:
    """labels (n,) region of each sample; centres (k, 3) [m]; mean_quality (k,); sizes (k,)."""

    labels: np.ndarray
    centres: np.ndarray
    mean_quality: np.ndarray
    sizes: np.ndarray

    def region_of(self, points: npt.ArrayLike) -> np.ndarray:
        """Region index (M,) of arbitrary points (M, 3): the nearest region centre."""
        return cKDTree(self.centres).query(np.asarray(points, dtype=float), k=1)[1]


def region_quality(
    points: npt.ArrayLike, quality: npt.ArrayLike, n_regions: int = 16, seed: int = 0
) -> RegionQuality:
    """Average quality over ``n_regions`` k-means regions of surface samples (n, 3)."""
    p = np.asarray(points, dtype=float)
    q = np.asarray(quality, dtype=float)
    if len(p) != len(q) or len(p) < n_regions:
        raise InvalidInputError(
            f"need >= {n_regions} samples with one quality each, got {p.shape}, {q.shape}"
        )
    centres, labels = kmeans2(p, n_regions, minit="++", seed=seed)
    sizes = np.bincount(labels, minlength=n_regions)
    sums = np.bincount(labels, weights=q, minlength=n_regions)
    mean = np.where(sizes > 0, sums / np.maximum(sizes, 1), 0.0)
    return RegionQuality(labels, centres, mean, sizes)
