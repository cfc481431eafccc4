"""Join instances that are parts of one object: one instance's cloud inside another's SQ.

The geometric masks cut a non-convex object (a U-channel, an L-bracket, a mug's handle) along its
creases into several instances. Each gets its own SQ, and the pieces then block each other: the
grasps on the body collide with the SQ of its own side wall, and no push is free because every
drag moves one piece into the other. When most of one instance's measured points lie inside (or
within ``inside_tol`` of) the SQ of a larger instance, that instance is a part of it:
:func:`absorb_parts` drops its SQ and hands its points to the larger one, whose SQ already
covers them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rgbsq.sq import Superquadric

Fit = tuple[int, Superquadric, np.ndarray]


def share_inside(sq: Superquadric, points: np.ndarray, inside_tol: float) -> float:
    """Share of ``points`` (N, 3) whose signed radial distance to ``sq`` is at most
    ``inside_tol`` [m] (inside, or that near outside); 0 for no points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return 0.0
    return float(np.mean(sq.radial_distance(pts) <= inside_tol))


def absorb_parts(
    fits: Sequence[Fit], inside_tol: float = 0.004, min_share: float = 0.6
) -> tuple[list[Fit], dict[int, int]]:
    """(fits with the parts joined to their hosts, {part id: host id}).

    fits: (instance_id, SQ world, measured cloud (N, 3) world [m]). An instance is a part when
    at least ``min_share`` of its points lie within ``inside_tol`` [m] of the SQ of an instance
    with a larger SQ volume (the host with the largest share wins; a host that is itself a part
    passes its parts on). Hosts keep their SQ; their cloud gains the parts' points. Order is
    kept.
    """
    if not 0.0 < min_share <= 1.0 or inside_tol < 0.0:
        raise ValueError(
            f"need 0 < min_share <= 1 and inside_tol >= 0, got {min_share}, {inside_tol}"
        )
    fits = list(fits)
    volumes = [sq.volume() for _i, sq, _c in fits]
    host_of: dict[int, int] = {}
    for j, (_id_j, _sq_j, cloud_j) in enumerate(fits):
        best, best_share = None, min_share
        for i, (_id_i, sq_i, _c) in enumerate(fits):
            if i == j or volumes[i] <= volumes[j]:
                continue
            share = share_inside(sq_i, cloud_j, inside_tol)
            if share >= best_share:
                best, best_share = i, share
        if best is not None:
            host_of[j] = best
    for j in list(host_of):  # follow chains to the outermost host (volumes strictly grow)
        while host_of[j] in host_of:
            host_of[j] = host_of[host_of[j]]
    extra: dict[int, list[np.ndarray]] = {}
    for j, i in host_of.items():
        extra.setdefault(i, []).append(np.asarray(fits[j][2], dtype=float).reshape(-1, 3))
    joined = []
    for k, (instance_id, sq, cloud) in enumerate(fits):
        if k in host_of:
            continue
        clouds = [np.asarray(cloud, dtype=float).reshape(-1, 3), *extra.get(k, [])]
        joined.append((instance_id, sq, np.vstack(clouds)))
    return joined, {int(fits[j][0]): int(fits[i][0]) for j, i in host_of.items()}


def joined_counts(
    counts: dict[int, tuple[int, int]], absorbed: dict[int, int]
) -> dict[int, tuple[int, int]]:
    """Per-instance (measured points, mask area [px]) with each part's added to its host's."""
    out = {i: (int(n), int(a)) for i, (n, a) in counts.items() if i not in absorbed}
    for part, host in absorbed.items():
        if part in counts and host in out:
            n, a = counts[part]
            out[host] = (out[host][0] + int(n), out[host][1] + int(a))
    return out
