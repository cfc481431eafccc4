"""The observed-cloud check: a grasp must close on measured points, deep enough."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.grasping import GraspPlanner, GraspPlannerConfig, SceneObject
from rgbsq.grasping.cloud_check import closing_region_agreement
from rgbsq.sq import Superquadric

CFG = GraspPlannerConfig()


def _box(centre=(0.5, 0.0, 0.03)) -> Superquadric:
    return Superquadric(
        np.array([0.03, 0.02, 0.03]), np.array([0.1, 0.1]), np.eye(3), np.array(centre)
    )


def _top_cloud(sq: Superquadric, n: int = 3000) -> np.ndarray:
    """Points of the SQ surface facing up (what a camera above sees)."""
    pts = sq.sample_surface(n, rng=np.random.default_rng(0))
    return pts[sq.normals(pts)[:, 2] > 0.3]


def _top_down(x: float, y: float, tip_z: float) -> np.ndarray:
    """TCP pose closing along world y, approach straight down, fingertips at ``tip_z``."""
    T = np.eye(4)
    T[:3, :3] = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    T[:3, 3] = [x, y, tip_z + CFG.gripper.tip_ahead]
    return T


def test_grasp_on_the_object_is_supported_and_off_or_shallow_ones_are_not():
    sq = _box()
    cloud = _top_cloud(sq)
    top = 0.06
    poses = np.stack(
        [
            _top_down(0.5, 0.0, top - 0.02),  # centred, tips 20 mm below the top
            _top_down(0.56, 0.0, top - 0.02),  # 6 cm beside the box: nothing between the pads
            _top_down(0.5, 0.0, top - 0.004),  # tips only 4 mm below the top (< 10 mm overlap)
            _top_down(0.5, 0.042, top - 0.02),  # closing centre beyond the box's edge (y 0.02)
        ]
    )
    ok = closing_region_agreement(poses, np.full(4, 0.05), cloud, CFG)
    assert ok.tolist() == [True, False, False, False]


def test_empty_cloud_cannot_veto():
    poses = _top_down(0.5, 0.0, 0.04)[None]
    assert closing_region_agreement(poses, np.array([0.05]), np.zeros((0, 3)), CFG).tolist() == [
        True
    ]


def test_planner_rejects_grasps_of_a_fit_that_misses_the_observed_object():
    true_sq = _box()
    cloud = _top_cloud(true_sq)
    shifted_fit = _box(centre=(0.58, 0.0, 0.03))  # the fit is 8 cm off the measured points
    # near top-down grasps only: a steeply tilted finger can still reach over to the real box
    planner = GraspPlanner(GraspPlannerConfig(exhaustive=True, max_tilt_deg=10.0))
    good = planner.plan([SceneObject(1, true_sq, cloud)], None, None)
    bad = planner.plan([SceneObject(1, shifted_fit, cloud)], None, None)
    assert good.best is not None
    assert bad.best is None
    assert bad.rejections["cloud_mismatch"] > 0
    off = GraspPlanner(GraspPlannerConfig(exhaustive=True, max_tilt_deg=10.0, cloud_check=False))
    assert off.plan([SceneObject(1, shifted_fit, cloud)], None, None).best is not None


def test_open_fingers_may_not_come_down_through_the_measured_object():
    cloud = _top_cloud(_box())  # 40 mm across the closing direction (world y)
    pose = _top_down(0.5, 0.0, 0.04)[None]
    assert closing_region_agreement(pose, np.array([0.05]), cloud, CFG).tolist() == [True]
    # opened for 20 mm (a fit half the object's size): both fingers land on the box's top
    assert closing_region_agreement(pose, np.array([0.02]), cloud, CFG).tolist() == [False]
    # a few stray points in a finger (noise, a flying pixel) do not veto
    stray = np.array([[0.5, 0.03, 0.05], [0.5, -0.03, 0.05]])
    assert closing_region_agreement(
        pose, np.array([0.05]), np.vstack([cloud, stray]), CFG
    ).tolist() == [True]


def test_poorly_measured_instances_are_not_targets():
    from rgbsq.grasping.scene_assembly import well_measured

    counts = {1: (950, 1000), 2: (120, 1000), 3: (300, 1000), 4: (0, 0)}
    assert well_measured(counts) == [1, 3, 4]
    assert well_measured(counts, 0.0) == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="min_coverage"):
        well_measured(counts, 1.5)
