"""Keep the last fit of an object whose view has not changed since it was fitted.

In the cell a pick takes one object out of the bin; most of the others lie where they were and
look the same in the next image. Refitting them repeats the same work (with noise-free depth it
gives the same SQ, bit for bit): the refinement is most of a round's fitting time. A
:class:`FitMemory` remembers, for each fitted instance, what the camera saw of it and around it,
and hands its SQ back when a later request shows the same.

What has to be the same (a view is compared in angular cells of ``cell_rad`` around the
viewing axis, on each cell's mean depth along it; one cell of slack everywhere, for the
jitter of edge pixels under sensor noise):

* the object's own footprint: :func:`overlap` of its occupied cells at least
  ``min_overlap``;
* the scene in the object's window: the cells of its footprint and of its fitted SQ's
  silhouette, grown by ``margin_cells``. There, at least ``min_agreement`` of the cells
  occupied by any instance (or context cloud) in either view must be confirmed by the other
  view at a depth within ``depth_tol_m`` (:func:`agreement`). The window holds every camera
  ray on which another object can hide part of this one (the fitter's occluders, see
  :mod:`rgbsq.fitting.pipeline`): a neighbour taken away, pushed or put on top changes it,
  and the object is refitted.

Each later view is compared with the view the fit was made on, not with the last view that
reused it, so small changes cannot add up unnoticed; ``max_reuses`` bounds how many requests
in a row one fit may serve. A new viewpoint clears the memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from rgbsq.errors import ConfigError
from rgbsq.sq import Superquadric


@dataclass(frozen=True)
class ReuseConfig:
    """Tolerances of :class:`FitMemory`.

    cell_rad: angular size of a comparison cell [rad] (0.004: 2.8 mm at 0.7 m).
    half_fov: the cells cover tangents of the viewing angle in [-half_fov, half_fov] (tan units).
    min_overlap: footprint overlap (:func:`overlap`) needed to call two instances one object.
    depth_tol_m: a cell's mean depth may move this much [m] and still agree.
    min_agreement: share of the window's occupied cells that must agree (:func:`agreement`).
    margin_cells: the window is the footprint and the SQ silhouette grown by this many cells.
    max_reuses: one fit serves at most this many later requests, then the object is refitted.
    silhouette_resolution: SQ mesh resolution whose vertices mark the silhouette.
    """

    cell_rad: float = 0.004
    half_fov: float = 1.0
    min_overlap: float = 0.95
    depth_tol_m: float = 0.004
    min_agreement: float = 0.95
    margin_cells: int = 4
    max_reuses: int = 10
    silhouette_resolution: int = 32

    def __post_init__(self) -> None:
        checks = {
            "cell_rad": 1e-4 <= self.cell_rad <= 0.1,
            "half_fov": 0.1 <= self.half_fov <= 3.0,
            "min_overlap": 0.0 < self.min_overlap <= 1.0,
            "depth_tol_m": 0.0 <= self.depth_tol_m <= 0.1,
            "min_agreement": 0.0 < self.min_agreement <= 1.0,
            "margin_cells": isinstance(self.margin_cells, int) and 0 <= self.margin_cells <= 100,
            "max_reuses": isinstance(self.max_reuses, int) and self.max_reuses >= 1,
            "silhouette_resolution": self.silhouette_resolution >= 8,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(
                "ReuseConfig out of range: " + ", ".join(f"{n}={getattr(self, n)!r}" for n in bad)
            )


class ViewCells:
    """Angular cells of one viewpoint: points (N, 3) [m, input frame] -> flat cell indices and
    depths along the viewing axis.

    R_frame_view (3, 3): columns x, y, z of the view frame (z: the viewing axis) in the input
    frame; the view frame's origin is ``viewpoint``.
    """

    def __init__(self, viewpoint: np.ndarray, R_frame_view: np.ndarray, cfg: ReuseConfig):
        self.viewpoint = np.asarray(viewpoint, dtype=float).reshape(3)
        self.R_frame_view = np.asarray(R_frame_view, dtype=float).reshape(3, 3)
        self.cell = cfg.cell_rad
        self.half = cfg.half_fov
        self.side = int(np.ceil(2.0 * cfg.half_fov / cfg.cell_rad))

    @classmethod
    def facing(cls, points: np.ndarray, viewpoint: np.ndarray, cfg: ReuseConfig) -> ViewCells:
        """Cells whose axis points from ``viewpoint`` to the centroid of ``points`` (N, 3)."""
        from rgbsq.fitting.pipeline import view_frame

        return cls(viewpoint, view_frame(points, viewpoint)[:3, :3], cfg)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell index (K,) and depth (K,) [m] of the finite points in front of the camera
        and inside the cells (the others are left out)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        local = (p - self.viewpoint) @ self.R_frame_view
        z = local[:, 2]
        front = z > 1e-6
        local, z = local[front], z[front]
        uv = local[:, :2] / z[:, None]
        ij = np.floor((uv + self.half) / self.cell).astype(np.int64)
        inside = np.all((ij >= 0) & (ij < self.side), axis=1)
        ij, z = ij[inside], z[inside]
        return ij[:, 1] * self.side + ij[:, 0], z

    def depth_image(self, clouds: Sequence[np.ndarray]) -> np.ndarray:
        """Mean depth per cell (side * side,) [m] of all ``clouds``; NaN where no point falls."""
        flat = [self.project(c) for c in clouds]
        idx = np.concatenate([f[0] for f in flat]) if flat else np.zeros(0, dtype=np.int64)
        z = np.concatenate([f[1] for f in flat]) if flat else np.zeros(0)
        n = self.side * self.side
        counts = np.bincount(idx, minlength=n)
        sums = np.bincount(idx, weights=z, minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)

    def footprint(self, points: np.ndarray) -> np.ndarray:
        """Sorted unique flat cells (K,) that ``points`` (N, 3) fall in."""
        return np.unique(self.project(points)[0])

    def crop_of(self, cells: np.ndarray, margin: int) -> tuple[slice, slice]:
        """(rows, cols) slices of the cell image around ``cells`` (non-empty) grown by
        ``margin`` and one more cell (room for the neighbour comparisons)."""
        rows, cols = np.divmod(np.asarray(cells), self.side)
        m = margin + 1
        return (
            slice(max(int(rows.min()) - m, 0), min(int(rows.max()) + m + 1, self.side)),
            slice(max(int(cols.min()) - m, 0), min(int(cols.max()) + m + 1, self.side)),
        )

    def mask(self, cells: np.ndarray, crop: tuple[slice, slice]) -> np.ndarray:
        """Boolean image of ``crop``'s shape, True at ``cells`` (flat) inside it."""
        rows, cols = np.divmod(np.asarray(cells), self.side)
        out = np.zeros((crop[0].stop - crop[0].start, crop[1].stop - crop[1].start), dtype=bool)
        keep = (
            (rows >= crop[0].start)
            & (rows < crop[0].stop)
            & (cols >= crop[1].start)
            & (cols < crop[1].stop)
        )
        out[rows[keep] - crop[0].start, cols[keep] - crop[1].start] = True
        return out

    def image(self, depth: np.ndarray) -> np.ndarray:
        """The flat depth array (side * side,) of :meth:`depth_image` as a (side, side) image."""
        return depth.reshape(self.side, self.side)


def _neighbour_stack(image: np.ndarray) -> np.ndarray:
    """(9, H, W): ``image`` (H, W) and its 8 one-cell shifts, NaN where shifted in from outside
    (for bool images: False)."""
    fill = False if image.dtype == bool else np.nan
    padded = np.pad(image, 1, constant_values=fill)
    h, w = image.shape
    return np.stack([padded[i : i + h, j : j + w] for i in range(3) for j in range(3)])


def overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric overlap of two boolean cell images (H, W): the smaller of the share of
    ``a``'s cells with a cell of ``b`` within one cell and the converse (1 cell of slack for
    the jitter of edge pixels); 0 when either is empty."""
    if not a.any() or not b.any():
        return 0.0
    near_b = _neighbour_stack(b).any(axis=0)
    near_a = _neighbour_stack(a).any(axis=0)
    return min(
        np.count_nonzero(a & near_b) / np.count_nonzero(a),
        np.count_nonzero(b & near_a) / np.count_nonzero(b),
    )


def agreement(before: np.ndarray, after: np.ndarray, window: np.ndarray, tol: float) -> float:
    """Share of the occupied cells of two depth images (H, W) inside ``window`` (H, W, bool)
    that the other image confirms: a cell holding depth z agrees when the other image holds a
    depth within ``tol`` of z in it or in one of its 8 neighbours. 1.0 when neither image has
    an occupied cell in the window."""

    def confirmed(x: np.ndarray, y: np.ndarray) -> tuple[int, int]:
        seen = np.isfinite(x) & window
        with np.errstate(invalid="ignore"):
            close = np.abs(_neighbour_stack(y) - x[None]) <= tol
        return int(np.count_nonzero(close.any(axis=0) & seen)), int(np.count_nonzero(seen))

    ok_b, n_b = confirmed(before, after)
    ok_a, n_a = confirmed(after, before)
    return (ok_a + ok_b) / (n_a + n_b) if n_a + n_b else 1.0


@dataclass(frozen=True)
class _Remembered:
    """One fitted object: its SQ (input frame), the crop of the cell image around it, its
    footprint and window in that crop, the scene's depths there when it was fitted, and how
    often it was reused."""

    superquadric: Superquadric
    crop: tuple[slice, slice]
    footprint: np.ndarray
    window: np.ndarray
    depth: np.ndarray
    reuses: int = 0


class FitMemory:
    """Fits of the last request and the views they were made on (see the module docstring).

    Use per request: :meth:`begin` with every cloud of the view, :meth:`match` per instance,
    then :meth:`remember` with each instance's SQ (new or reused) in the same order.
    """

    def __init__(self, config: ReuseConfig | None = None) -> None:
        self.config = config or ReuseConfig()
        self._cells: ViewCells | None = None
        self._entries: list[_Remembered] = []
        self._pending: list[tuple[np.ndarray, _Remembered | None]] = []
        self._depth: np.ndarray | None = None

    def clear(self) -> None:
        self._cells, self._entries, self._pending, self._depth = None, [], [], None

    def begin(self, clouds: Sequence[np.ndarray], viewpoint: np.ndarray) -> None:
        """Start a request whose view holds ``clouds`` (each (N, 3) [m], the instances to fit
        and any context), seen from ``viewpoint`` (3,)."""
        vp = np.asarray(viewpoint, dtype=float).reshape(3)
        if self._cells is None or not np.allclose(self._cells.viewpoint, vp, atol=1e-3):
            finite = [c[np.all(np.isfinite(c), axis=1)] for c in clouds]
            finite = [c for c in finite if len(c)]
            self.clear()
            if not finite:
                return
            self._cells = ViewCells.facing(np.concatenate(finite), vp, self.config)
        self._depth = self._cells.depth_image(clouds)
        self._pending = []

    def match(self, points: np.ndarray) -> Superquadric | None:
        """The remembered SQ (input frame) of the object whose cloud is ``points`` (N, 3), if
        its view is unchanged; None otherwise. Call once per instance, in the order of
        :meth:`remember`."""
        cells, cfg = self._cells, self.config
        if cells is None or self._depth is None:
            return None
        footprint = cells.footprint(points)
        best, best_overlap = None, 0.0
        for entry in self._entries:
            inside = cells.mask(footprint, entry.crop)
            if np.count_nonzero(inside) < len(footprint):  # it reaches out of the old crop
                continue
            share = overlap(inside, entry.footprint)
            if share > best_overlap:
                best, best_overlap = entry, share
        if (
            best is None
            or best_overlap < cfg.min_overlap
            or best.reuses >= cfg.max_reuses
            or agreement(
                best.depth, cells.image(self._depth)[best.crop], best.window, cfg.depth_tol_m
            )
            < cfg.min_agreement
        ):
            best = None
        self._pending.append((footprint, best))
        return None if best is None else best.superquadric

    def remember(self, superquadrics: Sequence[Superquadric | None]) -> None:
        """End the request: ``superquadrics`` (one per :meth:`match` call, None where the
        instance was not fitted) replace what was remembered. Without a view (no :meth:`begin`
        with points since the last :meth:`clear`) there is nothing to remember."""
        cells, cfg = self._cells, self.config
        if cells is None or self._depth is None:
            self._entries, self._pending = [], []
            return
        if len(superquadrics) != len(self._pending):
            raise ValueError(
                f"remember() got {len(superquadrics)} SQs for {len(self._pending)} matches"
            )
        entries = []
        image = cells.image(self._depth)
        for sq, (footprint, reused) in zip(superquadrics, self._pending, strict=True):
            if sq is None or len(footprint) == 0:
                continue
            if reused is not None:  # keep the view it was fitted on
                entries.append(replace(reused, reuses=reused.reuses + 1))
                continue
            silhouette = cells.footprint(sq.mesh(cfg.silhouette_resolution)[0])
            around = np.union1d(footprint, silhouette)
            crop = cells.crop_of(around, cfg.margin_cells)
            window = cells.mask(around, crop)
            if cfg.margin_cells:
                size = 2 * cfg.margin_cells + 1
                window = ndimage.binary_dilation(window, np.ones((size, size), dtype=bool))
            entries.append(
                _Remembered(sq, crop, cells.mask(footprint, crop), window, image[crop].copy())
            )
        self._entries, self._pending = entries, []
