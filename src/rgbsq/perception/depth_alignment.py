"""Align a monocular depth estimate to the known fixtures of the cell (bin, rim, walls, table).

A metric monocular estimate (Depth Pro, or the simulator's ``mono`` model) is off by a
per-image scale (≈5 %: 3 cm at 0.6 m), a shift and a smooth warp. The cell knows its bin (pose,
inner size) and its camera, so every image carries a free calibration target: each pixel ray
is cast against the bin's inner floor, its four inner walls, the rim top (and the outer wall
faces) and the table plane around the bin, which predicts the depth there were nothing in the
bin. The estimate is then fitted to that prediction by

    d_true(u, v) ≈ d_est(u, v) · P(u, v) + c,

P a smooth multiplicative field (a tensor-product cubic B-spline on a coarse grid of control
points over the image, penalised on its second differences: a P-spline) and c a shift [m]. The
constant field is the per-image scale and shift; the grid absorbs the low-frequency warp (the
grid size is chosen in :class:`AlignmentConfig`).

Objects lie on the floor or lean on the walls, so where they cover a fixture the estimate is
nearer than the fixture: the fit is a trimmed least squares (fit, drop pixels whose residual is
over a threshold, refit) whose threshold shrinks from 4 cm to a few robust standard deviations
of the residual. It starts from the median depth ratio of the pixels whose ratio is a plausible
correction (within ``max_correction``): an arm passing under the camera is nearer than the
fixtures by far more, so it may cover more than half of them without moving the start. Only
grid pixels whose ray hits the same fixture ``edge_margin_px`` around them are used (blur
smears depth edges). Where a cover leaves control points of the field with too few pixels and
the field runs off there, the fit keeps the per-image scale and shift (model ``global``).

Refusal: :class:`DepthAlignmentError` (a :class:`PerceptionInputError`) when too few fixture
pixels are usable or the fit is degenerate or implausible even as scale and shift; the
pipeline turns it into a warning and keeps the unaligned depth.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rgbsq.geometry import invert_transform
from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.errors import PerceptionInputError

#: fixture label of each pixel ray's first hit (0 = none)
FIXTURES = ("none", "floor", "inner_wall", "rim", "outer_wall", "table")


class DepthAlignmentError(PerceptionInputError):
    """The depth cannot be aligned to the fixtures (too few visible, or a degenerate fit)."""


@dataclass(frozen=True)
class AlignmentConfig:
    """Settings of :func:`align_depth_to_bin`.

    Attributes:
        grid: (nx, ny) control points of the cubic B-spline field P over the image. (9, 7)
            was chosen on seeded cell frames with the ``mono`` model (median depth error over
            the object pixels, 15-object scenes): a global scale + shift left 2.5-8 mm, a
            quadratic polynomial field 2.7-6.3 mm, a 7 × 5 spline 1.0-2.2 mm and 9 × 7
            0.7-1.5 mm; with 30 objects 9 × 7 stays at 0.8-1.5 mm and 11 × 9 gains nothing.
            The fixtures (table around the bin, rim, walls, the floor between the objects)
            cover the image densely enough for that many control points.
        smoothing: weight of the second-difference penalty on the control grid, per fit pixel
            (a P-spline). Only a regulariser for control points that see few pixels: 1e-4
            already raised the object error 2-3 × (it flattens the warp).
        step_px: grid spacing of the fit pixels [px] (6: 8 560 rays at 640×480; 4 and 8 gave
            the same object error within 0.4 mm, the fit's time scales with the count).
        edge_margin_px: a grid pixel is used only when the rays this far left, right, above
            and below hit the same fixture [px] (depth edges are blurred).
        rim_width: the rim's (wall's) thickness [m] (the sim's tote: 1 cm).
        min_pixels: fewer usable fixture grid pixels (or final inliers) raise.
        max_condition: condition number limit of the scaled normal equations.
        final_threshold_min: floor of the last trimming threshold [m].
        max_correction: refuse when the fitted field P departs from 1 by more than this
            anywhere in the image (a fit that implausible is not a calibration).
    """

    grid: tuple[int, int] = (9, 7)
    smoothing: float = 1e-6
    step_px: int = 6
    edge_margin_px: int = 4
    rim_width: float = 0.01
    min_pixels: int = 400
    max_condition: float = 1e6
    final_threshold_min: float = 0.003
    max_correction: float = 0.3

    def __post_init__(self) -> None:
        grid = tuple(int(g) for g in self.grid)
        if len(grid) != 2 or min(grid) < 1 or max(grid) > 32:
            raise PerceptionInputError(f"grid must be 2 counts in 1..32, got {self.grid}")
        object.__setattr__(self, "grid", grid)
        if self.step_px < 1 or self.edge_margin_px < 0 or self.min_pixels < 10:
            raise PerceptionInputError(
                f"need step_px >= 1, edge_margin_px >= 0, min_pixels >= 10; got "
                f"{self.step_px}, {self.edge_margin_px}, {self.min_pixels}"
            )
        if not (self.rim_width >= 0 and self.smoothing >= 0):
            raise PerceptionInputError(
                f"rim_width and smoothing must be >= 0, got {self.rim_width}, {self.smoothing}"
            )


@dataclass(frozen=True, eq=False)
class DepthAlignment:
    """Result of :func:`align_depth_to_bin`.

    Attributes:
        depth: (H, W) float32 aligned depth [m] = input · field + shift, NaN where the input was.
        field: (H, W) float32 multiplicative correction P.
        coefficients: (nx, ny) B-spline control values of P.
        shift: c [m].
        n_inliers: fixture grid pixels of the final fit.
        n_candidates: usable fixture grid pixels before trimming.
        rms_before, rms_after: RMS of (fixture depth − depth) on the final inliers before and
            after the alignment [m].
        median_scale: median of P over the image.
        model: "field" (the B-spline grid) or "global" (scale + shift only: the fallback when
            the fixture pixels leave the grid's normal equations ill-conditioned, or the
            field departs from 1 by more than ``max_correction`` somewhere).
    """

    depth: np.ndarray
    field: np.ndarray
    coefficients: np.ndarray
    shift: float
    n_inliers: int
    n_candidates: int
    rms_before: float
    rms_after: float
    median_scale: float
    model: str


def _rays_bin(u: np.ndarray, v: np.ndarray, K: CameraIntrinsics, T_bin_camera: np.ndarray):
    """Camera origin (3,) and ray directions (N, 3) in the bin frame, scaled so t = z-depth."""
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=1)
    return T_bin_camera[:3, 3], d_cam @ T_bin_camera[:3, :3].T


def fixture_depth(
    u: np.ndarray,
    v: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray,
    bin_geometry: BinGeometry,
    table_z: float | None = 0.0,
    rim_width: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted z-depth [m] and fixture label (index into :data:`FIXTURES`) of pixels (N,).

    The first hit of each pixel ray among the bin's inner floor rectangle, its inner wall
    faces, the rim top (``rim_width`` wide), its outer wall faces and the table plane
    z = ``table_z`` in the world (None: no table). Depth NaN and label 0 where nothing is hit.
    """
    u = np.asarray(u, dtype=float).ravel()
    v = np.asarray(v, dtype=float).ravel()
    T_bin_camera = invert_transform(bin_geometry.T_world_bin) @ np.asarray(T_world_camera, float)
    o, d = _rays_bin(u, v, intrinsics, T_bin_camera)
    lx, ly, h = (float(s) / 2 for s in bin_geometry.inner_size)
    h *= 2
    w = float(rim_width)
    best = np.full(u.shape, np.inf)
    label = np.zeros(u.shape, np.int8)

    def plane(axis: int, value: float, bounds: dict[int, tuple[float, float]], lab: int, keep):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (value - o[axis]) / d[:, axis]
            p = o + t[:, None] * d
            ok = (t > 1e-6) & (t < best)
            for ax, (lo, hi) in bounds.items():
                ok &= (p[:, ax] >= lo) & (p[:, ax] <= hi)
            if keep is not None:
                ok &= keep(p)
        best[ok] = t[ok]
        label[ok] = lab

    fl, iw, rim, ow = (FIXTURES.index(n) for n in ("floor", "inner_wall", "rim", "outer_wall"))
    plane(2, 0.0, {0: (-lx, lx), 1: (-ly, ly)}, fl, None)
    for s in (-1.0, 1.0):
        plane(0, s * lx, {1: (-ly, ly), 2: (0.0, h)}, iw, None)
        plane(1, s * ly, {0: (-lx, lx), 2: (0.0, h)}, iw, None)
        plane(0, s * (lx + w), {1: (-ly - w, ly + w), 2: (-w, h)}, ow, None)
        plane(1, s * (ly + w), {0: (-lx - w, lx + w), 2: (-w, h)}, ow, None)
    inner = lambda p: (np.abs(p[:, 0]) > lx) | (np.abs(p[:, 1]) > ly)  # noqa: E731
    plane(2, h, {0: (-lx - w, lx + w), 1: (-ly - w, ly + w)}, rim, inner)
    if table_z is not None:
        # the table plane in the bin frame: n·p = c with n the world z axis
        n = bin_geometry.T_world_bin[2, :3]
        c = float(table_z) - bin_geometry.T_world_bin[2, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c - o @ n) / (d @ n)
            ok = (t > 1e-6) & (t < best)
        best[ok] = t[ok]
        label[ok] = FIXTURES.index("table")
    depth = np.where(np.isfinite(best), best, np.nan)
    return depth, label


@functools.lru_cache(maxsize=8)
def _fixture_grid(key: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Grid pixels (u, v) (N,) away from fixture edges, their fixture depth (N,) [m] and the
    field's basis (N, nx·ny) there; cached per camera and bin."""
    K, T_bytes, bin_bytes, size_bytes, table_z, rim_width, step, margin, grid = key
    T_world_camera = np.frombuffer(T_bytes).reshape(4, 4)
    bin_geometry = BinGeometry(
        np.frombuffer(bin_bytes).reshape(4, 4), np.frombuffer(size_bytes).copy()
    )
    us = np.arange(step // 2, K.width, step, dtype=float)
    vs = np.arange(step // 2, K.height, step, dtype=float)
    uu, vv = (a.ravel() for a in np.meshgrid(us, vs))
    args = (K, T_world_camera, bin_geometry, table_z, rim_width)
    z, lab = fixture_depth(uu, vv, *args)
    keep = lab > 0
    for du, dv in ((margin, 0), (-margin, 0), (0, margin), (0, -margin)):
        if margin:
            keep &= fixture_depth(uu + du, vv + dv, *args)[1] == lab
    uu, vv = uu[keep], vv[keep]
    basis = _tensor_basis(uu, vv, K, grid) if uu.size else np.zeros((0, grid[0] * grid[1]))
    out = (uu, vv, z[keep], basis)
    for a in out:
        a.flags.writeable = False
    return out


def _bspline_basis(x: np.ndarray, n: int) -> np.ndarray:
    """(N, n) clamped uniform B-spline basis (cubic, or degree n − 1 when n < 4) on x ∈ [0, 1]."""
    from scipy.interpolate import BSpline

    k = min(3, n - 1)
    knots = np.r_[np.zeros(k), np.linspace(0.0, 1.0, n - k + 1), np.ones(k)]
    return BSpline.design_matrix(np.clip(x, 0.0, 1.0), knots, k).toarray()


def _second_difference_penalty(nx: int, ny: int) -> np.ndarray:
    """(nx·ny, nx·ny) sum of squared second differences of the control grid along x and y."""

    def d2(n: int) -> np.ndarray:
        return np.diff(np.eye(n), 2, axis=0) if n >= 3 else np.zeros((0, n))

    Dx = np.kron(d2(nx), np.eye(ny))  # coefficient index = ix * ny + iy
    Dy = np.kron(np.eye(nx), d2(ny))
    return Dx.T @ Dx + Dy.T @ Dy


@functools.lru_cache(maxsize=8)
def _image_bases(width: int, height: int, nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """float32 (W, nx) and (H, ny) bases of every image column and row."""
    Bx = _bspline_basis(np.arange(width) / max(width - 1, 1), nx).astype(np.float32)
    By = _bspline_basis(np.arange(height) / max(height - 1, 1), ny).astype(np.float32)
    return Bx, By


def _tensor_basis(u: np.ndarray, v: np.ndarray, K: CameraIntrinsics, grid) -> np.ndarray:
    nx, ny = grid
    Bx = _bspline_basis(u / max(K.width - 1, 1), nx)
    By = _bspline_basis(v / max(K.height - 1, 1), ny)
    return (Bx[:, :, None] * By[:, None, :]).reshape(u.size, nx * ny)


def align_depth_to_bin(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    T_world_camera: np.ndarray,
    bin_geometry: BinGeometry,
    table_z: float | None = 0.0,
    config: AlignmentConfig | None = None,
) -> DepthAlignment:
    """Fit and apply d_true ≈ d_est · P(u, v) + c on the fixtures seen in ``depth``.

    Args:
        depth: (H, W) estimated depth [m], NaN invalid, H × W the intrinsics' image size.
        intrinsics, T_world_camera: the camera ((4, 4) pose of the optical frame in the world).
        bin_geometry: the bin in the world.
        table_z: world z of the table top around the bin [m] (the project's world frame sits
            on the table top, so 0); None: use the bin alone.
        config: fit settings.

    Raises:
        PerceptionInputError: a depth of the wrong shape.
        DepthAlignmentError: too few fixture pixels, a degenerate or implausible fit.
    """
    cfg = config or AlignmentConfig()
    K = intrinsics
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != (K.height, K.width):
        raise PerceptionInputError(
            f"depth must be (H, W) = ({K.height}, {K.width}) to match the intrinsics, "
            f"got {depth.shape}"
        )
    T = np.ascontiguousarray(np.asarray(T_world_camera, dtype=float))
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise PerceptionInputError(f"T_world_camera must be a finite (4, 4), got {T.shape}")
    key = (
        K,
        T.tobytes(),
        np.ascontiguousarray(bin_geometry.T_world_bin).tobytes(),
        np.ascontiguousarray(bin_geometry.inner_size).tobytes(),
        None if table_z is None else float(table_z),
        float(cfg.rim_width),
        int(cfg.step_px),
        int(cfg.edge_margin_px),
        tuple(int(g) for g in cfg.grid),
    )
    uu, vv, z_fix, B_all = _fixture_grid(key)
    est = depth[vv.astype(int), uu.astype(int)].astype(float)
    ok = np.isfinite(est) & (est > 0)
    n_cand = int(ok.sum())
    if n_cand < cfg.min_pixels:
        raise DepthAlignmentError(
            f"only {n_cand} usable fixture pixels (bin floor, walls, rim, table) on the "
            f"{cfg.step_px}-px grid with a valid depth; need {cfg.min_pixels}"
        )
    e, z, B = est[ok], z_fix[ok], B_all[ok]
    nx, ny = cfg.grid
    fit = _trimmed_fit(e, z, B, cfg, allow_field=True)
    field = _field_image(fit.coef, K, cfg.grid)
    dev = float(np.max(np.abs(field - 1.0)))
    if dev > cfg.max_correction and fit.model == "field":
        # Part of the image holds too few fixture pixels for its control points (something
        # large in front of the table, an arm over the bin): the field runs off there. The
        # per-image scale and shift, fitted on all fixtures, still holds.
        fit = _trimmed_fit(e, z, B, cfg, allow_field=False)
        field = _field_image(fit.coef, K, cfg.grid)
        dev = float(np.max(np.abs(field - 1.0)))
    if dev > cfg.max_correction:
        raise DepthAlignmentError(
            f"the fitted correction departs from 1 by {dev:.2f} somewhere in the image (allowed "
            f"{cfg.max_correction}): the fixtures do not constrain the whole image"
        )
    inl, shift = fit.inliers, fit.shift
    rms_before = float(np.sqrt(np.mean((z[inl] - e[inl]) ** 2)))
    rms_after = float(np.sqrt(np.mean((z[inl] - fit.prediction[inl]) ** 2)))
    aligned = (depth * field + np.float32(shift)).astype(np.float32)
    return DepthAlignment(
        depth=aligned,
        field=field,
        coefficients=fit.coef.reshape(nx, ny),
        shift=float(shift),
        n_inliers=int(inl.sum()),
        n_candidates=n_cand,
        rms_before=rms_before,
        rms_after=rms_after,
        median_scale=float(np.median(field)),
        model=fit.model,
    )


@dataclass(frozen=True, eq=False)
class _TrimmedFit:
    """coef (nx·ny,) control values, shift [m], inliers (N,) bool, prediction (N,) [m] of the
    fixture pixels, model "field" or "global"."""

    coef: np.ndarray
    shift: float
    inliers: np.ndarray
    prediction: np.ndarray
    model: str


def _trimmed_fit(e, z, B, cfg: AlignmentConfig, allow_field: bool) -> _TrimmedFit:
    """Trimmed least squares of z ≈ e·(B c) + shift over the fixture pixels (N,): started from
    the median depth ratio, then fits with a shrinking residual threshold; scale and shift
    only (a constant field) when ``allow_field`` is off or the grid is not supported."""
    nx, ny = cfg.grid
    penalty = _second_difference_penalty(nx, ny)
    # start: the median depth ratio over the pixels whose ratio is a plausible correction
    # (objects, and an arm or a person, are nearer than the fixtures, often by far: they may
    # cover more than half of the fixtures without moving the start)
    ratio = z / e
    plausible = np.abs(ratio - 1.0) <= cfg.max_correction
    if int(plausible.sum()) < cfg.min_pixels:
        raise DepthAlignmentError(
            f"only {int(plausible.sum())} of {e.size} fixture pixels are within "
            f"{cfg.max_correction:.0%} of the fixtures' depth; need {cfg.min_pixels} (the "
            "estimate does not match the bin, or something covers the fixtures)"
        )
    pred = float(np.median(ratio[plausible])) * e
    inl = plausible
    used = "field" if allow_field else "global"
    schedule = [("global", 0.04), ("global", 0.02), ("field", 0.01), ("field", None)]
    schedule += [("field", None)]
    n_cand = e.size
    for model, thr in schedule:
        r = z - pred
        if thr is None:
            mad = 1.4826 * float(np.median(np.abs(r[inl] - np.median(r[inl]))))
            thr = max(cfg.final_threshold_min, 3.0 * mad)
        inl = np.abs(r) < thr
        if int(inl.sum()) < cfg.min_pixels:
            raise DepthAlignmentError(
                f"only {int(inl.sum())} of {n_cand} fixture pixels within {thr * 1e3:.1f} mm "
                f"of the fixtures; need {cfg.min_pixels} (the estimate does not match the bin)"
            )
        if model == "global" or used == "global":
            scale, shift = _fit_global(e[inl], z[inl], cfg.max_condition)
            coef = np.full(nx * ny, scale)  # B-spline bases sum to 1: a constant field
        else:
            try:
                coef, shift = _fit_field(
                    e[inl], B[inl], z[inl], penalty, cfg.smoothing, cfg.max_condition
                )
            except DepthAlignmentError:
                used = "global"  # the grid is not supported here: keep scale + shift
        pred = e * (B @ coef) + shift
    return _TrimmedFit(coef, float(shift), inl, pred, used)


def _field_image(coef: np.ndarray, K: CameraIntrinsics, grid: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 field P of control values ``coef`` (nx·ny,)."""
    nx, ny = grid
    Bx, By = _image_bases(K.width, K.height, nx, ny)
    return By @ coef.reshape(nx, ny).T.astype(np.float32) @ Bx.T


def _fit_global(e: np.ndarray, z: np.ndarray, max_condition: float) -> tuple[float, float]:
    """Least squares of z ≈ s·e + c."""
    X = np.column_stack([e, np.ones_like(e)])
    norm = np.linalg.norm(X, axis=0)
    sv = np.linalg.svd(X / norm, compute_uv=False)
    if sv[-1] <= 0 or sv[0] / sv[-1] > max_condition:
        raise DepthAlignmentError(
            f"degenerate fit: scale and shift are not separable on {e.size} fixture pixels "
            f"(their depths span {np.ptp(e) * 1e3:.1f} mm; fixtures at several depths needed)"
        )
    sol = np.linalg.lstsq(X / norm, z, rcond=None)[0] / norm
    return float(sol[0]), float(sol[1])


def _fit_field(e, B, z, penalty, smoothing: float, max_condition: float):
    """Penalised least squares of z ≈ e·(B c) + shift (P-spline: λ‖D² c‖², λ = smoothing·N)."""
    X = np.column_stack([e[:, None] * B, np.ones_like(e)])
    A = X.T @ X
    n = penalty.shape[0]
    A[:n, :n] += smoothing * e.size * penalty
    d = np.sqrt(np.diag(A))
    if np.any(d <= 0):
        raise DepthAlignmentError("degenerate fit: a control point of the field sees no pixel")
    An = A / np.outer(d, d)
    cond = np.linalg.cond(An)
    if not np.isfinite(cond) or cond > max_condition:
        raise DepthAlignmentError(
            f"degenerate fit: the field's normal equations have condition {cond:.3g} > "
            f"{max_condition:.3g} on {e.size} fixture pixels"
        )
    sol = np.linalg.solve(An, (X.T @ z) / d) / d
    return sol[:n], float(sol[n])
