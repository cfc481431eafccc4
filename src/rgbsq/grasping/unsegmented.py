"""Which fitted object, if any, the unsegmented bin content belongs to.

The unsegmented points (:mod:`rgbsq.perception.unsegmented`) are pieces of the scene no instance
cloud carries. Some are parts of a fitted object the masks did not take: the steep sides of a
box, or the wall tops and faces of a U-channel standing open side up, whose instance is only
its inner floor (fitted as a plate; the fingers close on those walls). Others are objects the
masks missed, which no grasp may touch. :func:`unsegmented_owners` tells them apart:

- a point within ``attach`` (radial distance) of an SQ is that object's fringe;
- a connected piece (26-connected voxels) of the rest belongs to the SQ over whose horizontal
  section (grown by ``over_margin``) and above whose centre at least half its points stand:
  the walls of that U-channel stand on its floor's rim; an object the masks missed beside the
  target stands mostly beside it and stays an obstacle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from rgbsq.sq import Superquadric


def _over(sq: Superquadric, points: np.ndarray, margin: float) -> np.ndarray:
    """Bool (N,): points above the SQ's centre whose (x, y) lies within ``margin`` [m] of its
    section at the centre's height (radial distance, world z up)."""
    level = points.copy()
    level[:, 2] = sq.translation[2]
    return (points[:, 2] > sq.translation[2]) & (sq.radial_distance(level) < margin)


def unsegmented_owners(
    points: np.ndarray,
    sqs: Sequence[Superquadric],
    voxel_size: float,
    attach: float,
    over_margin: float,
    min_share: float = 0.5,
) -> np.ndarray:
    """Index into ``sqs`` of the object each point (N, 3) world [m] belongs to, -1 for none.

    voxel_size: cell of the connectivity grid [m]; attach, over_margin: see the module [m];
    min_share: share of a piece's points that must stand over one SQ for it to join that SQ.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    owner = np.full(len(points), -1)
    if not len(points) or not len(sqs):
        return owner
    d = np.stack([sq.radial_distance(points) for sq in sqs])  # (objects, N)
    nearest = np.argmin(d, axis=0)
    near = d[nearest, np.arange(len(points))] < attach
    owner[near] = nearest[near]
    rest = np.flatnonzero(~near)
    if not len(rest):
        return owner
    cells = np.floor(points[rest] / voxel_size).astype(np.int64)
    cells -= cells.min(axis=0)
    grid = np.zeros(cells.max(axis=0) + 1, dtype=bool)
    grid[tuple(cells.T)] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    piece = labels[tuple(cells.T)] - 1  # (len(rest),) in [0, n)
    over = np.stack([_over(sq, points[rest], over_margin) for sq in sqs])  # (objects, R)
    counts = np.bincount(piece, minlength=n)
    for k in range(len(sqs)):
        share = np.bincount(piece, weights=over[k], minlength=n) / counts
        joins = share >= min_share
        unowned = owner[rest] < 0
        owner[rest[joins[piece] & unowned]] = k
    return owner


def finite_points(points: np.ndarray | None) -> np.ndarray:
    """The finite rows (N, 3) float of ``points`` (M, 3) [m]; (0, 3) for None."""
    if points is None:
        return np.zeros((0, 3))
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return pts[np.all(np.isfinite(pts), axis=1)]
