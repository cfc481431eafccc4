"""Baseline planners that ignore the superquadrics (same interface and checks as GraspPlanner).

* :class:`OBBPlanner`: the minimum-area rectangle of the cloud's horizontal projection (the
  oriented bounding box about world z); a top-down grasp at its centre, closing across its
  smaller side.
* :class:`CentroidPlanner`: a top-down grasp at the cloud's centroid, closing across the cloud's
  principal horizontal axis (i.e. along the minor axis of the xy covariance), with the cloud's
  extent along the closing axis as width.

Both place the TCP ``min(h / 2, palm_behind − palm_clearance)`` below the top of the cloud
(h: cloud top above the bin floor, or the cloud's height without a bin), keep the fingertips
``palm_clearance`` above the floor, and add ``n_depths − 1`` shallower variants. Their planning
scene holds the bin and every object's cloud voxels (no SQs), and no quality gate applies.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rgbsq.grasping.cloud_grasps import min_area_rectangle, top_down_stack
from rgbsq.grasping.planner import GraspPlanner
from rgbsq.grasping.sampling import CandidateSet
from rgbsq.grasping.types import BinGeometry, SceneObject


class _TopDownBaseline(GraspPlanner):
    uses_sq_obstacles = False
    offers_cloud_fallback = False
    ranks_square_first = False

    def _line(self, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(grasp centre xy (2,), closing direction xy (2,), width [m])."""
        raise NotImplementedError

    def generate(
        self, objects: Sequence[SceneObject], bin_geometry: BinGeometry | None
    ) -> CandidateSet:
        floor_z = None if bin_geometry is None else float(bin_geometry.T_world_bin[2, 3])
        sets = []
        for o in objects:
            if len(o.cloud) < 3:
                continue
            centre, d, width = self._line(o.cloud)
            bottom = float(o.cloud[:, 2].min()) if floor_z is None else floor_z
            sets.append(
                top_down_stack(
                    centre,
                    d,
                    width,
                    float(o.cloud[:, 2].max()),
                    bottom,
                    floor_z,
                    o.cloud.mean(axis=0),
                    o.instance_id,
                    self.config,
                )
            )
        return CandidateSet.concatenate(sets)

    def quality(
        self, objects: Sequence[SceneObject], cands: CandidateSet
    ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """No SQ, no quality gate: every candidate passes with quality NaN."""
        return np.ones(len(cands), dtype=bool), np.full(len(cands), np.nan), []


class OBBPlanner(_TopDownBaseline):
    """Top-down grasp across the smaller side of the cloud's horizontal oriented bounding box."""

    name = "obb"

    def _line(self, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        centre, axes, ext = min_area_rectangle(cloud[:, :2])
        k = int(np.argmin(ext))
        return centre, axes[k], float(ext[k])


class CentroidPlanner(_TopDownBaseline):
    """Top-down grasp at the cloud centroid, closing across its principal horizontal axis."""

    name = "centroid"

    def _line(self, cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        xy = cloud[:, :2]
        centre = xy.mean(axis=0)
        _, vecs = np.linalg.eigh(np.cov((xy - centre).T))
        d = vecs[:, 0]  # smallest variance: perpendicular to the principal axis
        proj = (xy - centre) @ d
        half = float(max(proj.max(), -proj.min()))
        return centre, d, 2.0 * half
