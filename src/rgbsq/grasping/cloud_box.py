"""The gravity-aligned box of an object's measured cloud, as a box-shaped superquadric.

The ``obb`` baseline (:class:`rgbsq.grasping.baselines.OBBPlanner`) plans on these boxes instead
of the fitted SQs, and the SQ planner falls back to them for an object its SQ gives no grasp
(``GraspPlannerConfig.box_fallback``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Sequence

import numpy as np

from rgbsq.grasping.cloud_grasps import min_area_rectangle
from rgbsq.grasping.config import GraspPlannerConfig
from rgbsq.grasping.sampling import CandidateSet
from rgbsq.grasping.types import BinGeometry, SceneObject
from rgbsq.sq import Superquadric
from rgbsq.sq.superquadric import SCALE_MIN, SHAPE_MIN


def cloud_box(
    cloud: np.ndarray, bin_geometry: BinGeometry | None, others: np.ndarray | None = None
) -> Superquadric | None:
    """The gravity-aligned oriented bounding box of an object's cloud (N, 3) [m, world], as a
    box-shaped SQ (both exponents 0.1), or None for fewer than 3 finite points.

    Footprint: the minimum-area rectangle of the cloud's horizontal projection. Height: from
    the cloud's highest point down to what supports it, as a height map assumes (the camera
    sees only the top; what lies under it is taken as solid): the highest of the ``others``
    points (M, 3) [m, world; the other objects' clouds] inside the footprint and below the
    cloud, else the bin floor, else (no bin) the cloud's lowest point. Each semi-axis is at
    least ``SCALE_MIN``.
    """
    pts = np.asarray(cloud, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        return None
    centre, sides, ext = min_area_rectangle(pts[:, :2])
    top, lowest = float(pts[:, 2].max()), float(pts[:, 2].min())
    bottom = lowest if bin_geometry is None else float(bin_geometry.T_world_bin[2, 3])
    if others is not None and len(others):
        below = np.asarray(others, dtype=float).reshape(-1, 3)
        below = below[np.all(np.isfinite(below), axis=1) & (below[:, 2] < lowest)]
        local = (below[:, :2] - centre) @ sides.T
        inside = np.all(np.abs(local) <= 0.5 * ext, axis=1)
        if np.any(inside):
            bottom = max(bottom, float(below[inside, 2].max()))
    bottom = min(bottom, lowest)
    x, y = np.append(sides[0], 0.0), np.append(sides[1], 0.0)
    R = np.column_stack([x, y, np.cross(x, y)])
    scales = np.maximum(0.5 * np.array([ext[0], ext[1], top - bottom]), SCALE_MIN)
    t = np.array([centre[0], centre[1], 0.5 * (top + bottom)])
    return Superquadric(scales, np.full(2, SHAPE_MIN), R, t)


def below_box_top(cands: CandidateSet, box: Superquadric, cfg: GraspPlannerConfig) -> CandidateSet:
    """``cands`` sampled on ``box`` (a :func:`cloud_box`) without those whose grasp line (the
    contacts' mean height) lies above ``cfg.box_max_line_height`` of the box's half height
    over its centre, when the box is taller than ``cfg.shallow_max_height``; they are counted
    under ``"box_top"``. The box's vertical sides are a guess, true only of a boxy object."""
    if 2.0 * float(box.scales[2]) <= cfg.shallow_max_height or not len(cands):
        return cands
    top = float(box.translation[2]) + cfg.box_max_line_height * float(box.scales[2])
    keep = cands.contacts[:, :, 2].mean(axis=1) <= top + 1e-9
    out = cands.take(np.flatnonzero(keep))
    rejected = {**out.rejected, "box_top": out.rejected.get("box_top", 0) + int((~keep).sum())}
    return dataclasses.replace(out, rejected=rejected)


def boxed_objects(
    objects: Sequence[SceneObject],
    bin_geometry: BinGeometry | None,
    only: Collection[int] | None = None,
) -> list[SceneObject]:
    """The objects (those whose instance id is in ``only``, default all) with each SQ replaced
    by its cloud's :func:`cloud_box` (supported by the other objects' clouds) and no quality;
    objects with fewer than 3 finite cloud points have no box and are left out."""
    points = np.concatenate([np.zeros((0, 3)), *(o.cloud for o in objects)])
    owner = np.repeat(np.arange(len(objects)), [len(o.cloud) for o in objects])
    boxed = []
    for k, o in enumerate(objects):
        if only is not None and o.instance_id not in only:
            continue
        box = cloud_box(o.cloud, bin_geometry, points[owner != k])
        if box is not None:
            boxed.append(dataclasses.replace(o, sq=box, quality=None))
    return boxed
