"""Join instances that are parts of one object: one instance's cloud inside another's SQ.

The geometric masks cut a non-convex object (a U-channel, an L-bracket, a mug's handle) along its
creases into several instances. Each gets its own SQ, and the pieces then block each other: the
grasps on the body collide with the SQ of its own side wall, and no push is free because every
drag moves one piece into the other. When most of one instance's measured points lie inside (or
within ``inside_tol`` of) the SQ of a larger instance, that instance is a part of it:
:func:`absorb_parts` drops its SQ and hands its points to the larger one, whose SQ already
covers them.

An open container standing upright is cut the other way: the camera sees its rim (fitted as a
disc floating at the rim's height) and, through the opening, its inner floor (a second
instance far below the disc). Nothing solid lies under a rim that the camera looks through, so
when most of an instance's points lie below another SQ and are seen through that SQ's
cross-section (the camera ray to each point crosses the SQ's centre height inside it), they are
the container's inside (:func:`seen_through_share`): the rim takes them, and the support step
(:mod:`rgbsq.grasping.support`) then completes the rim down to the floor. Measured in the graph
evaluation: the rim of an upright mug was grasped alone, by its top millimetres, and the mug
was flung off the table in the transfer. Objects stacked on each other do not join this way:
the camera does not see the lower one through the upper one's top.

A part may also hang from its host's edge: a U-channel lying on its side shows the U of its top
faces (fitted as one plate over the whole U) and, seen at an angle, the outer face of its base
(a second instance, a vertical sheet under the plate's edge). The two SQs interpenetrate, so
neither can be pushed (each drag moves one into the other) and every grasp of the plate is
judged against the sheet: in the graph evaluation that U-channel stayed in the bin with no grasp
and no push, seed 0, in every run. When most of an instance's points lie inside another SQ's
footprint and below its top, and they reach up to that top (:func:`hanging_share`), they are a
face continuing the SQ's top edge downward, and the host takes them: one object, which a push
can move (in the next graph run that U-channel was pushed off the corner and picked). An object
tucked under another ends at the upper one's bottom, below its top by the upper object's
thickness, and does not join.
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


def seen_through_share(sq: Superquadric, points: np.ndarray, camera_position: np.ndarray) -> float:
    """Share of ``points`` (N, 3) world [m] that lie below ``sq`` (under its lowest point) and
    that the camera at ``camera_position`` (3,) sees through it: the ray from the camera to
    the point crosses the SQ's centre height inside its cross-section. 0 for no points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return 0.0
    c = np.asarray(camera_position, dtype=float).reshape(3)
    R, scales = np.asarray(sq.rotation, dtype=float), np.asarray(sq.scales, dtype=float)
    z0 = float(sq.translation[2])
    bottom = z0 - float(np.abs(R[2, :]) @ scales)  # lowest z of the SQ's bounding box
    below = pts[:, 2] < bottom
    dz = pts[:, 2] - c[2]
    ok = below & (np.abs(dz) > 1e-9) & (c[2] > z0)
    if not np.any(ok):
        return 0.0
    t = (z0 - c[2]) / dz[ok]
    crossing = c + t[:, None] * (pts[ok] - c)
    return float(np.count_nonzero(sq.implicit(crossing) < 0.0)) / len(pts)


def z_extent(sq: Superquadric) -> tuple[float, float]:
    """(lowest, highest) z [m] of ``sq``'s surface (its 24-step mesh)."""
    z = sq.mesh(24)[0][:, 2]
    return float(z.min()), float(z.max())


def hanging_share(
    sq: Superquadric,
    points: np.ndarray,
    top_tol: float = 0.002,
    inside_tol: float = 0.004,
    sq_z_extent: tuple[float, float] | None = None,
) -> float:
    """Share of ``points`` (N, 3) world [m] that hang from ``sq``: inside its footprint (the
    point lowered or raised to the SQ's centre height lies within ``inside_tol`` [m] of it, or
    inside) and below its top. 0 unless the points reach up to within ``top_tol`` [m] of the
    SQ's top and below its bottom (a face of the same object, continuing the SQ's top edge
    down past it); 0 for no points. ``sq_z_extent``: :func:`z_extent` of ``sq`` when the caller
    has it (it costs a mesh)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return 0.0
    bottom, top = z_extent(sq) if sq_z_extent is None else sq_z_extent
    if pts[:, 2].max() < top - top_tol or pts[:, 2].min() >= bottom:
        return 0.0
    lifted = pts.copy()
    lifted[:, 2] = float(sq.translation[2])
    under = (sq.radial_distance(lifted) <= inside_tol) & (pts[:, 2] <= top + top_tol)
    return float(np.mean(under))


def absorb_parts(
    fits: Sequence[Fit],
    inside_tol: float = 0.004,
    min_share: float = 0.6,
    camera_position: np.ndarray | None = None,
) -> tuple[list[Fit], dict[int, int]]:
    """(fits with the parts joined to their hosts, {part id: host id}).

    fits: (instance_id, SQ world, measured cloud (N, 3) world [m]). An instance is a part when
    at least ``min_share`` of its points lie within ``inside_tol`` [m] of the SQ of an instance
    with a larger SQ volume, hang from another SQ's edge (:func:`hanging_share`: a side face
    cut off at the crease), or (with ``camera_position``, (3,) world [m]) lie below another
    SQ and are seen through it (:func:`seen_through_share`: the inside of an open container
    under its rim). The host with the largest share wins; a host that is itself a part passes
    its parts on. Hosts keep their SQ; their cloud gains the parts' points. Order is kept.
    """
    if not 0.0 < min_share <= 1.0 or inside_tol < 0.0:
        raise ValueError(
            f"need 0 < min_share <= 1 and inside_tol >= 0, got {min_share}, {inside_tol}"
        )
    fits = list(fits)
    volumes = [sq.volume() for _i, sq, _c in fits]
    extents = [z_extent(sq) for _i, sq, _c in fits]
    host_of: dict[int, int] = {}
    for j, (_id_j, _sq_j, cloud_j) in enumerate(fits):
        best, best_share = None, min_share
        for i, (_id_i, sq_i, _c) in enumerate(fits):
            if i == j:
                continue
            share = share_inside(sq_i, cloud_j, inside_tol) if volumes[i] > volumes[j] else 0.0
            hanging = hanging_share(sq_i, cloud_j, inside_tol=inside_tol, sq_z_extent=extents[i])
            share = max(share, hanging)
            if camera_position is not None:
                share = max(share, seen_through_share(sq_i, cloud_j, camera_position))
            if share >= best_share:
                best, best_share = i, share
        if best is not None:
            host_of[j] = best
    for j in list(host_of):  # follow chains to the outermost host; a cycle keeps its start
        seen = {j}
        while host_of.get(j) in host_of and host_of[host_of[j]] not in seen:
            seen.add(host_of[j])
            host_of[j] = host_of[host_of[j]]
        if host_of[j] in host_of and host_of[host_of[j]] in seen:
            del host_of[j]  # a cycle back to j: j stays a host and keeps the others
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
