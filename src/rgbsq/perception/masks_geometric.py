"""Weight-free RGB-D instance segmentation for objects in a known bin.

Pipeline (all vectorised, a few tens of ms at 640x480):

1. back-project the depth, move it into the bin frame and keep the pixels inside the bin volume
   (above the floor, inside the walls): floor and walls are gone;
2. mark boundary pixels: depth jumps between neighbours, *concave* creases of the surface
   normals (where two touching objects meet; convex creases such as box edges stay joined), and
   strong colour edges (CIELAB difference);
3. 4-connected components of the remaining pixels, small ones dropped;
4. the boundary pixels are given to the nearest component when their depth agrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from rgbsq.errors import ConfigError
from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics, point_map
from rgbsq.perception.images import validate_depth, validate_rgb


@dataclass(frozen=True)
class GeometricMaskConfig:
    """Thresholds of :func:`geometric_instance_mask` (defaults tuned on cell scenes, 640x480).

    Attributes:
        floor_margin, wall_margin: pixels nearer the bin floor / a wall are dropped [m].
        depth_jump_abs, depth_jump_rel: a neighbour depth step above
            ``max(abs, rel * depth)`` is a boundary [m, fraction] ...
        jump_ratio: ... when it is also more than this many times each of the two steps
            beside it along the same image line. A steep but continuous surface (the side of an
            upright can or cup seen from 0.6 m: about 4 mm per pixel) changes depth in similar
            steps and stays one piece with the top it belongs to; an occluding edge is one
            step far larger than its neighbours. 0 = every large step is a boundary (before
            this rule, the sides of upright cans and cups were all boundary and dropped, so
            they were fitted as flat discs and grasped at the rim).
        concave_angle_deg: normal change above which a concave crease is a boundary [deg].
        normal_step_px: pixel distance of the differences the normals are computed from.
        smooth_sigma_px: Gaussian smoothing of the depth used for normals [px].
        median_px: median filter on the depth before everything (0 = off; 5 for noisy ToF).
        color_edge: CIELAB distance (8-bit scale) between neighbours that is a boundary; 0 = off.
        min_area_px: components smaller than this are dropped [px]. 120: with 40 px the top
            of an upright U-channel's 6 mm wall (~100 px between depth jumps) became its own
            instance and the channel was picked more often alone, but under ToF noise the
            many small pieces (a few depth pixels of a glass bottle, fragments of a spindle)
            were fitted and grasped with 6–13 mm openings: in-process ToF, seeds
            0–3, 42 picks in 56 attempts (41 in 42 at the previous session's code).
        grow_radius_px: boundary pixels at most this far from a component join it [px].
        grow_depth_tol: ... when their depth is within this of the nearest component pixel [m].
        fill_holes: inpaint invalid depth (ToF dropouts on shiny surfaces, edge holes) from its
            surroundings before segmenting, so holes do not split objects; the clouds still
            use only measured pixels.
    """

    floor_margin: float = 0.006
    wall_margin: float = 0.006
    depth_jump_abs: float = 0.004
    depth_jump_rel: float = 0.006
    jump_ratio: float = 2.0
    concave_angle_deg: float = 20.0
    normal_step_px: int = 2
    smooth_sigma_px: float = 1.0
    median_px: int = 0
    color_edge: float = 40.0
    min_area_px: int = 120
    grow_radius_px: float = 8.0
    grow_depth_tol: float = 0.012
    fill_holes: bool = True

    def __post_init__(self) -> None:
        if self.normal_step_px < 1 or self.min_area_px < 1:
            raise ConfigError("normal_step_px and min_area_px must be >= 1")
        if self.median_px not in (0, 3, 5):
            raise ConfigError(f"median_px must be 0, 3 or 5, got {self.median_px}")
        if self.depth_jump_abs <= 0 or self.grow_depth_tol <= 0:
            raise ConfigError("depth_jump_abs and grow_depth_tol must be > 0 m")
        if not 0.0 <= self.jump_ratio <= 100.0:
            raise ConfigError(f"jump_ratio must be in [0, 100], got {self.jump_ratio}")

    @classmethod
    def for_noisy_depth(cls) -> GeometricMaskConfig:
        """Settings for ToF-like depth noise (a few mm, flying pixels at edges)."""
        return cls(
            median_px=5,
            depth_jump_abs=0.008,
            smooth_sigma_px=2.0,
            concave_angle_deg=30.0,
            floor_margin=0.01,
            normal_step_px=3,
        )


def _mark_pairs(edge: np.ndarray, pair: np.ndarray, axis: int, step: int) -> None:
    """Mark both pixels of every flagged pair (p, p + step along ``axis``)."""
    if axis == 1:
        edge[:, :-step] |= pair
        edge[:, step:] |= pair
    else:
        edge[:-step, :] |= pair
        edge[step:, :] |= pair


def _depth_jumps(step: np.ndarray, thr: np.ndarray, axis: int, ratio: float) -> np.ndarray:
    """Bool, shaped like ``step``: neighbour depth steps (along ``axis``) above ``thr`` [m] and
    more than ``ratio`` times both steps beside them (NaN steps count as 0)."""
    a = np.nan_to_num(np.abs(step), nan=0.0)
    big = a > thr
    if ratio <= 0:
        return big
    before = np.zeros_like(a)
    after = np.zeros_like(a)
    if axis == 1:
        before[:, 1:], after[:, :-1] = a[:, :-1], a[:, 1:]
    else:
        before[1:, :], after[:-1, :] = a[:-1, :], a[1:, :]
    return big & (a > ratio * np.maximum(before, after))


def _smooth_depth(z: np.ndarray, valid: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing over valid pixels only (normalised convolution)."""
    if sigma <= 0:
        return z
    w = valid.astype(np.float32)
    num = cv2.GaussianBlur(np.where(valid, z, 0).astype(np.float32), (0, 0), sigma)
    den = cv2.GaussianBlur(w, (0, 0), sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    out[~valid] = np.nan
    return out


def _normals(P: np.ndarray, step: int) -> np.ndarray:
    """Unit normals (3, H, W) of a point map facing the camera; NaN near holes and borders."""
    X = np.moveaxis(P, -1, 0)  # (3, H, W) views
    du = np.full(X.shape, np.nan, np.float32)
    dv = np.full(X.shape, np.nan, np.float32)
    du[:, :, step:-step] = X[:, :, 2 * step :] - X[:, :, : -2 * step]
    dv[:, step:-step, :] = X[:, 2 * step :, :] - X[:, : -2 * step, :]
    n = np.empty_like(du)
    n[0] = du[1] * dv[2] - du[2] * dv[1]
    n[1] = du[2] * dv[0] - du[0] * dv[2]
    n[2] = du[0] * dv[1] - du[1] * dv[0]
    # make n point towards the camera (n . p < 0), then normalise
    sign = np.where(n[0] * X[0] + n[1] * X[1] + n[2] * X[2] > 0, -1.0, 1.0).astype(np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        n *= sign / np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    return n


def boundary_map(
    rgb: np.ndarray, depth: np.ndarray, intrinsics: CameraIntrinsics, cfg: GeometricMaskConfig
) -> np.ndarray:
    """Bool (H, W): pixels on a depth jump, a concave crease or a strong colour edge."""
    z = depth
    valid = np.isfinite(z)
    H, W = z.shape
    edge = np.zeros((H, W), dtype=bool)
    thr = np.maximum(cfg.depth_jump_abs, cfg.depth_jump_rel * np.nan_to_num(z, nan=0.0))
    with np.errstate(invalid="ignore"):
        r = cfg.jump_ratio
        _mark_pairs(edge, _depth_jumps(z[:, 1:] - z[:, :-1], thr[:, 1:], 1, r), 1, 1)
        _mark_pairs(edge, _depth_jumps(z[1:, :] - z[:-1, :], thr[1:, :], 0, r), 0, 1)
    zs = _smooth_depth(z, valid, cfg.smooth_sigma_px)
    P = point_map(zs, intrinsics)
    X = np.moveaxis(P, -1, 0)
    s = cfg.normal_step_px
    n = _normals(P, s)
    cos_thr = np.float32(np.cos(np.deg2rad(cfg.concave_angle_deg)))
    with np.errstate(invalid="ignore"):
        for axis in (1, 0):
            a = [slice(None), slice(None), slice(None)]
            b = [slice(None), slice(None), slice(None)]
            a[axis + 1], b[axis + 1] = slice(None, -s), slice(s, None)
            ni, nj = n[tuple(a)], n[tuple(b)]
            d = X[tuple(b)] - X[tuple(a)]
            cos = ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]
            dn = nj - ni
            concave = dn[0] * d[0] + dn[1] * d[1] + dn[2] * d[2] < 0
            _mark_pairs(edge, (cos < cos_thr) & concave, axis, s)
    if cfg.color_edge > 0:
        lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.int32)
        c2 = int(cfg.color_edge**2)
        dx = lab[:, 1:] - lab[:, :-1]
        dy = lab[1:, :] - lab[:-1, :]
        _mark_pairs(edge, np.einsum("ijk,ijk->ij", dx, dx) > c2, 1, 1)
        _mark_pairs(edge, np.einsum("ijk,ijk->ij", dy, dy) > c2, 0, 1)
    return edge


def foreground_mask(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray | None,
    bin_geometry: BinGeometry | None,
    floor_margin: float,
    wall_margin: float,
) -> np.ndarray:
    """Bool (H, W): valid depth inside the bin volume (all valid pixels when no bin is given)."""
    valid = np.isfinite(depth)
    if bin_geometry is None or T_world_camera is None:
        return valid
    P = point_map(depth, intrinsics).reshape(-1, 3)
    Pb = bin_geometry.to_bin(P, T_world_camera)
    inside = bin_geometry.interior(Pb, floor_margin, wall_margin).reshape(depth.shape)
    return valid & inside


def geometric_instance_mask(
    rgb: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray | None = None,
    bin_geometry: BinGeometry | None = None,
    cfg: GeometricMaskConfig | None = None,
) -> np.ndarray:
    """Instance-id mask (H, W) int32 (0 = background, 1..K by decreasing area).

    Args:
        rgb: (H, W, 3) uint8.
        depth: (H, W) float [m], NaN/<=0 invalid.
        intrinsics: camera of both images.
        T_world_camera: (4, 4) camera pose; with ``bin_geometry`` it removes floor and walls.
        bin_geometry: the bin the objects lie in.
    """
    cfg = cfg or GeometricMaskConfig()
    rgb = validate_rgb(rgb, intrinsics)
    z = validate_depth(depth, intrinsics)
    if cfg.fill_holes:
        z = _fill_holes(z)
    if cfg.median_px:
        valid0 = np.isfinite(z)
        zm = cv2.medianBlur(np.where(valid0, z, 0).astype(np.float32), cfg.median_px)
        z = np.where(valid0 & (zm > 0), zm, np.nan).astype(np.float32)
    fg = foreground_mask(
        z, intrinsics, T_world_camera, bin_geometry, cfg.floor_margin, cfg.wall_margin
    )
    core = fg & ~boundary_map(rgb, z, intrinsics, cfg)
    _, labels = cv2.connectedComponents(core.astype(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    areas = np.bincount(labels.ravel())
    areas[0] = 0
    keep = np.flatnonzero(areas >= cfg.min_area_px)
    lut = np.zeros(areas.size, dtype=np.int32)
    lut[keep] = np.arange(1, keep.size + 1, dtype=np.int32)
    labels = lut[labels]
    if keep.size == 0:
        return labels
    # give boundary pixels and dropped fragments to the nearest component with a similar depth
    dist, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    near = labels[iy, ix]
    with np.errstate(invalid="ignore"):
        ok = (
            fg
            & (labels == 0)
            & (dist <= cfg.grow_radius_px)
            & (np.abs(z - z[iy, ix]) < cfg.grow_depth_tol)
        )
    labels[ok] = near[ok]
    return _relabel_by_area(labels, cfg.min_area_px)


def _fill_holes(z: np.ndarray) -> np.ndarray:
    """Invalid pixels inpainted from valid neighbours, float32 (H, W) [m].

    OpenCV Navier-Stokes inpainting; its Telea variant gives wrong values on float32.
    """
    holes = ~np.isfinite(z)
    if not holes.any():
        return z
    filled = cv2.inpaint(
        np.where(holes, 0, z).astype(np.float32), holes.astype(np.uint8), 3, cv2.INPAINT_NS
    )
    return np.where(filled > 0, filled, np.nan).astype(np.float32)


def _relabel_by_area(labels: np.ndarray, min_area: int) -> np.ndarray:
    areas = np.bincount(labels.ravel())
    areas[0] = 0
    order = np.argsort(-areas, kind="stable")
    order = order[areas[order] >= min_area]
    lut = np.zeros(areas.size, dtype=np.int32)
    lut[order] = np.arange(1, order.size + 1, dtype=np.int32)
    return lut[labels]
