"""Baseline planners that ignore the fitted superquadrics (same interface and checks as
GraspPlanner).

* :class:`OBBPlanner`: each object is its cloud's oriented bounding box
  (:func:`cloud_box`: the minimum-area rectangle of the cloud's horizontal projection, from the
  cloud's top down to what supports it: the bin floor or another object's cloud), and the SQ
  planner's pipeline runs on those boxes instead of the fitted SQs: grasps sampled across the
  box's axes (:func:`rgbsq.grasping.sampling.sample_sq_grasps`), every box and cloud an
  obstacle, the same ranking, cloud check and reach. What it leaves out is what the SQ adds:
  the shape (round sections, fitted extents, the hidden side of a lying object), the quality
  gate (no fit quality exists for a box) and the cloud fallback.
* :class:`TopDownOBBPlanner` (``obb_top``, the ``obb`` baseline before 2026-12-21): one
  top-down grasp at the centre of that rectangle, closing across its smaller side.
* :class:`CentroidPlanner`: top-down grasps at the cloud's centroid, closing across the cloud's
  principal horizontal axis (i.e. along the minor axis of the xy covariance) first, then turned
  from it in 15° steps (12 directions; before 2026-12-21 the first one only), each with the
  cloud's extent along its closing axis as width.

The two top-down planners rank their lines by how far they turn from the first one (after the
top-down score and the centre distance), and place the TCP ``min(h / 2, palm_behind −
palm_clearance)`` below the top of the cloud (h: cloud top above the bin floor, or the cloud's
height without a bin), keep the fingertips ``palm_clearance`` above the floor, and add
``n_depths − 1`` shallower variants. Their planning scene holds the bin and every object's
cloud voxels (no SQs). No baseline has a quality gate.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from rgbsq.errors import InvalidInputError
from rgbsq.grasping.cloud_box import boxed_objects, cloud_box
from rgbsq.grasping.cloud_grasps import min_area_rectangle, top_down_stack
from rgbsq.grasping.planner import GraspPlanner, as_scene_objects
from rgbsq.grasping.sampling import CandidateSet
from rgbsq.grasping.types import BinGeometry, PlanResult, SceneObject
from rgbsq.planners import PLANNER_KINDS

__all__ = [
    "CentroidPlanner",
    "OBBPlanner",
    "TopDownOBBPlanner",
    "cloud_box",
    "planner_class",
]


def _no_quality_gate(cands: CandidateSet) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Every candidate passes with quality NaN."""
    return np.ones(len(cands), dtype=bool), np.full(len(cands), np.nan), []


class OBBPlanner(GraspPlanner):
    """The SQ planner's pipeline on each cloud's bounding box (:func:`cloud_box`) instead of
    the fitted SQ; no quality gate, no cloud fallback."""

    name = "obb"
    offers_cloud_fallback = False

    def quality(
        self, objects: Sequence[SceneObject], cands: CandidateSet
    ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """No fit quality exists for a box: every candidate passes with quality NaN."""
        return _no_quality_gate(cands)

    def generate(
        self, objects: Sequence[SceneObject], bin_geometry: BinGeometry | None
    ) -> CandidateSet:
        """The objects' SQs are their cloud boxes here (:meth:`plan`)."""
        return self.generate_on_boxes(objects, bin_geometry)

    def plan(
        self,
        scene: Sequence[SceneObject | tuple],
        T_world_base: np.ndarray | None,
        bin_geometry: BinGeometry | None,
        q_seed: np.ndarray | None = None,
        targets: Iterable[int] | None = None,
        unsegmented: np.ndarray | None = None,
    ) -> PlanResult:
        """:meth:`GraspPlanner.plan` with each object's SQ replaced by its cloud's box; an
        object with fewer than 3 cloud points has no box and is left out of the scene."""
        if bin_geometry is not None and not isinstance(bin_geometry, BinGeometry):
            raise InvalidInputError(
                f"bin_geometry must be a BinGeometry or None, got {type(bin_geometry).__name__}"
            )
        boxed = boxed_objects(as_scene_objects(scene), bin_geometry)
        return super().plan(boxed, T_world_base, bin_geometry, q_seed, targets, unsegmented)


class _TopDownBaseline(GraspPlanner):
    uses_sq_obstacles = False
    offers_cloud_fallback = False
    ranks_square_first = False

    def _lines(self, cloud: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        """Closing lines, best first: (grasp centre xy (2,), closing direction xy (2,),
        width [m], turn from the first line [deg])."""
        raise NotImplementedError

    def generate(
        self, objects: Sequence[SceneObject], bin_geometry: BinGeometry | None
    ) -> CandidateSet:
        floor_z = None if bin_geometry is None else float(bin_geometry.T_world_bin[2, 3])
        sets = []
        for o in objects:
            if len(o.cloud) < 3:
                continue
            bottom = float(o.cloud[:, 2].min()) if floor_z is None else floor_z
            sets += [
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
                    turn,
                )
                for centre, d, width, turn in self._lines(o.cloud)
            ]
        return CandidateSet.concatenate(sets)

    def quality(
        self, objects: Sequence[SceneObject], cands: CandidateSet
    ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """No SQ, no quality gate: every candidate passes with quality NaN."""
        return _no_quality_gate(cands)


class TopDownOBBPlanner(_TopDownBaseline):
    """Top-down grasp across the smaller side of the cloud's horizontal oriented bounding box."""

    name = "obb_top"

    def _lines(self, cloud: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        centre, axes, ext = min_area_rectangle(cloud[:, :2])
        k = int(np.argmin(ext))
        return [(centre, axes[k], float(ext[k]), 0.0)]


class CentroidPlanner(_TopDownBaseline):
    """Top-down grasps at the cloud centroid: closing across its principal horizontal axis
    first, then turned from it by ``turns_deg`` (``±15°`` steps up to along the axis, 12
    directions), each opening twice as wide as the cloud reaches from the centroid along it.
    Among grasps of equal score and centre distance, the less turned ones rank first (the
    misalignment tie-break); a pick blocked across the axis can still close another way."""

    name = "centroid"
    turns_deg: tuple[float, ...] = (0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90)

    def _lines(self, cloud: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        xy = cloud[:, :2]
        centre = xy.mean(axis=0)
        _, vecs = np.linalg.eigh(np.cov((xy - centre).T))
        d0 = vecs[:, 0]  # smallest variance: perpendicular to the principal axis
        out = []
        for turn in self.turns_deg:
            c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))
            d = np.array([c * d0[0] - s * d0[1], s * d0[0] + c * d0[1]])
            proj = (xy - centre) @ d
            out.append((centre, d, 2.0 * float(max(proj.max(), -proj.min())), float(turn)))
        return out


def planner_class(kind: str) -> type[GraspPlanner]:
    """The planner class named ``kind`` (one of :data:`rgbsq.planners.PLANNER_KINDS`)."""
    classes: dict[str, type[GraspPlanner]] = {
        "sq": GraspPlanner,
        "obb": OBBPlanner,
        "obb_top": TopDownOBBPlanner,
        "centroid": CentroidPlanner,
    }
    if kind not in classes:
        raise InvalidInputError(f"planner must be one of {PLANNER_KINDS}, got {kind!r}")
    return classes[kind]
