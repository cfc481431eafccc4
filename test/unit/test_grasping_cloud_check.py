"""The observed-cloud check: a grasp must close on measured points, deep enough."""

from __future__ import annotations

from dataclasses import replace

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
    cfg = GraspPlannerConfig(
        exhaustive=True, max_tilt_deg=10.0, cloud_fallback=False, box_fallback=False
    )
    planner = GraspPlanner(cfg)
    good = planner.plan([SceneObject(1, true_sq, cloud)], None, None)
    bad = planner.plan([SceneObject(1, shifted_fit, cloud)], None, None)
    assert good.best is not None
    assert bad.best is None
    assert bad.rejections["cloud_mismatch"] > 0
    off = GraspPlanner(replace(cfg, cloud_check=False))
    assert off.plan([SceneObject(1, shifted_fit, cloud)], None, None).best is not None
    # with the cloud fallback the grasps come from the measured box, none from the fit
    fallback = GraspPlanner(replace(cfg, cloud_fallback=True))
    res = fallback.plan([SceneObject(1, shifted_fit, cloud)], None, None)
    assert res.ranked and all(c.source == "cloud" for c in res.ranked)
    for c in res.ranked:
        assert abs(c.T_world_tcp[0, 3] - 0.5) < 0.03 and abs(c.T_world_tcp[1, 3]) < 0.03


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


def test_fingers_open_wide_enough_to_come_down_beside_the_measured_points():
    from rgbsq.grasping.cloud_check import cloud_opening

    cloud = _top_cloud(_box())  # the top face spans y in [-0.02, 0.02]
    pose = _top_down(0.5, 0.0, 0.04)[None]
    c = CFG.finger_clearance
    # opened for a fit 10 mm narrower than the box: widened to clear the points by c
    wide = cloud_opening(pose, np.array([0.03]), cloud, CFG, c)
    assert 0.04 + 2 * c - 0.002 <= wide[0] <= 0.04 + 2 * c + 1e-9
    # an opening that already clears the box is kept
    assert cloud_opening(pose, np.array([0.06]), cloud, CFG, c)[0] == pytest.approx(0.06)
    # at most the stroke
    big_box = Superquadric(
        np.array([0.03, 0.045, 0.03]), np.array([0.1, 0.1]), np.eye(3), np.array([0.5, 0, 0.03])
    )
    big = cloud_opening(pose, np.array([0.05]), _top_cloud(big_box), CFG, c)
    assert big[0] == pytest.approx(CFG.gripper.stroke)
    # two stray points far out (flying pixels) do not widen it; points below the tips do not
    stray = np.array([[0.5, 0.038, 0.05], [0.5, -0.038, 0.05]])
    below = np.array([[0.5, 0.038, 0.0], [0.5, -0.038, 0.0], [0.5, 0.037, 0.0]])
    for extra in (stray, below):
        again = cloud_opening(pose, np.array([0.03]), np.vstack([cloud, extra]), CFG, c)
        assert again[0] == pytest.approx(wide[0])
    assert cloud_opening(pose, np.array([0.03]), np.zeros((0, 3)), CFG, c)[0] == 0.03


def test_planner_opens_for_the_measured_object_not_only_for_a_narrow_fit():
    cloud = _top_cloud(_box())  # 60 mm across world x, 40 mm across world y
    narrow_fit = Superquadric(
        np.array([0.025, 0.015, 0.03]), np.array([0.1, 0.1]), np.eye(3), np.array([0.5, 0, 0.03])
    )
    scene = [SceneObject(1, narrow_fit, cloud)]
    kw = {"exhaustive": True, "max_tilt_deg": 10.0}

    def clearance_to_the_box(result) -> list[float]:
        """Per ranked grasp closing along world x or y: half its opening minus the half extent
        of the box along the closing direction [m] (how far beside the box a finger lands)."""
        out = []
        for c in result.ranked:
            x = c.T_world_tcp[:3, 0]
            for axis, half in ((0, 0.03), (1, 0.02)):
                if abs(x[axis]) > 0.99:
                    out.append(0.5 * c.opening - half)
        return out

    fixed = GraspPlanner(GraspPlannerConfig(finger_clearance=0.0, **kw)).plan(scene, None, None)
    widened = GraspPlanner(GraspPlannerConfig(**kw)).plan(scene, None, None)
    # width + margin for a fit 10 mm narrow: the fingers come down right at the box's edges
    assert min(clearance_to_the_box(fixed)) < 0.001
    assert len(clearance_to_the_box(widened)) > 0
    assert min(clearance_to_the_box(widened)) >= CFG.finger_clearance - 0.002
