"""Grasp planning on the ground-truth SQs of the simulator (an "oracle perception" stand-in).

Used while the perception nodes of the graph are missing, and as an upper-bound ablation: the
planner core (:class:`rgbsq.grasping.GraspPlanner` or a baseline) runs on the true SQs, with the
camera-facing half of each true surface as the "observed" cloud (no quality gate: no fit), or,
when given, the clouds actually seen by the camera (:func:`clouds_from_depth`: rendered depth
back-projected per instance), which show the parts a single SQ leaves out (a bottle's neck, a
bracket's flange) so the planner keeps the gripper off them.
Results of this mode are not results of the RGB-SQ pipeline and are labelled as such.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rgbsq.errors import InvalidInputError
from rgbsq.grasping import BinGeometry, GraspPlanner, PlanResult, SceneObject
from rgbsq.planners import PLANNER_KINDS
from rgbsq.sim.config import CellConfig
from rgbsq.sq import Superquadric

PLANNERS = PLANNER_KINDS


def make_planner(
    kind: str = "sq",
    standoff: float = 0.10,
    lift: float = 0.10,
    finger_clearance: float | None = None,
    cloud_fallback: bool = True,
) -> GraspPlanner:
    """The planner core of ``kind`` (one of :data:`rgbsq.planners.PLANNER_KINDS`) with the
    given standoff and lift [m]; ``finger_clearance`` [m]: the config's (None = its default,
    0 = no widening); ``cloud_fallback``: the SQ planner's grasps read off the cloud of
    objects no SQ grasp serves and that the fit makes a plate on the floor
    (:mod:`rgbsq.grasping.cloud_grasps`)."""
    from rgbsq.grasping import GraspPlannerConfig
    from rgbsq.grasping.baselines import planner_class

    cls = planner_class(kind)
    extra = {} if finger_clearance is None else {"finger_clearance": float(finger_clearance)}
    config = GraspPlannerConfig(
        standoff=standoff, lift=lift, cloud_fallback=bool(cloud_fallback), **extra
    )
    return cls(config)


def source_bin_geometry(cell: CellConfig) -> BinGeometry:
    b = cell.source_bin
    return BinGeometry(b.T_world_bin, inner_size=b.inner_size, wall_thickness=b.wall)


def visible_cloud(sq: Superquadric, camera_position: np.ndarray, n: int = 400) -> np.ndarray:
    """Surface samples (M, 3) [m] of ``sq`` whose normals face ``camera_position`` (3,)."""
    pts = sq.sample_surface(n, rng=np.random.default_rng(0))
    view = np.asarray(camera_position, dtype=float) - pts
    facing = np.einsum("ij,ij->i", sq.normals(pts), view) > 0.0
    return pts[facing]


def clouds_from_depth(
    depth: np.ndarray,
    segmentation: np.ndarray,
    K: np.ndarray,
    T_world_camera: np.ndarray,
    min_points: int = 20,
) -> dict[int, np.ndarray]:
    """Instance id -> its observed points (N, 3) in the world [m].

    depth: (H, W) [m], NaN where invalid; segmentation: (H, W) int32 (k > 0 = instance k);
    K: (3, 3) [px]; T_world_camera: (4, 4) of the optical frame. Instances with fewer than
    ``min_points`` valid pixels are left out.
    """
    depth = np.asarray(depth, dtype=float)
    seg = np.asarray(segmentation)
    if depth.shape != seg.shape or depth.ndim != 2:
        raise InvalidInputError(
            f"depth and segmentation must be the same (H, W), got {depth.shape}, {seg.shape}"
        )
    v, u = np.nonzero((seg > 0) & np.isfinite(depth))
    z = depth[v, u]
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    T = np.asarray(T_world_camera, dtype=float)
    pts = np.stack([x, y, z], axis=1) @ T[:3, :3].T + T[:3, 3]
    ids = seg[v, u]
    out = {}
    for i in np.unique(ids):
        sel = ids == i
        if np.count_nonzero(sel) >= min_points:
            out[int(i)] = pts[sel]
    return out


def ground_truth_objects(
    gt: Mapping[int, Superquadric],
    cell: CellConfig,
    clouds: Mapping[int, np.ndarray] | None = None,
) -> list[SceneObject]:
    """The planner's scene of true SQs: each with its observed cloud from ``clouds`` when
    given, else the camera-facing half of its surface (:func:`visible_cloud`)."""
    camera = np.asarray(cell.camera.position, dtype=float)
    clouds = clouds or {}
    return [
        SceneObject(int(i), sq, clouds[i] if i in clouds else visible_cloud(sq, camera))
        for i, sq in gt.items()
    ]


def plan_on_ground_truth(
    gt: Mapping[int, Superquadric],
    cell: CellConfig,
    q_seed: np.ndarray | None,
    planner: GraspPlanner,
    target: int = 0,
    clouds: Mapping[int, np.ndarray] | None = None,
) -> PlanResult:
    """Plan grasps on the true SQs ``gt`` (instance id -> SQ in the world) of the source bin.

    clouds: instance id -> observed points (N, 3) in the world [m] (e.g. from
    :func:`clouds_from_depth`); instances without one get the camera-facing half of their SQ.
    """
    return planner.plan(
        ground_truth_objects(gt, cell, clouds),
        np.asarray(cell.T_world_base, dtype=float),
        source_bin_geometry(cell),
        q_seed=q_seed,
        targets=[target] if target else None,
    )
