"""GraspPlanner end to end (bin, neighbours, IK) and the baseline planners."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rgbsq.errors import InvalidInputError
from rgbsq.grasping import REJECTION_REASONS, GraspPlanner, GraspPlannerConfig, SceneObject
from rgbsq.grasping.baselines import (
    CentroidPlanner,
    OBBPlanner,
    TopDownOBBPlanner,
    cloud_box,
    planner_class,
)
from rgbsq.grasping.cloud_box import boxed_objects
from rgbsq.grasping.demo_scene import demo_bin, demo_scene, observed_cloud
from rgbsq.grasping.planner import _top_settled, build_scene
from rgbsq.grasping.quality_gate import unexplained_share
from rgbsq.robot.gripper import T_TOOL0_TCP
from rgbsq.robot.kinematics import fk_tool0
from rgbsq.sq import Superquadric

BASE = np.eye(4)  # robot base at the world origin; the demo bin is centred at x = 0.5 m


def _obj(iid, centre, scales=(0.02, 0.03, 0.025), shapes=(0.2, 0.2), seed=0) -> SceneObject:
    sq = Superquadric(np.array(scales), np.array(shapes), np.eye(3), np.array(centre))
    return SceneObject(iid, sq, observed_cloud(sq, np.random.default_rng(seed)))


def _check_valid(result, objects, bin_geometry, cfg):
    scene = build_scene(objects, bin_geometry, cfg)
    for g in result.ranked:
        pre = f"obj/{g.instance_id}/"
        rep = scene.check(g.T_world_tcp, g.opening, width=g.width, touch=pre, attached=pre)
        assert not rep.in_collision, rep.contacts
        assert g.width + cfg.min_opening_margin <= cfg.gripper.stroke + 1e-9
        assert np.allclose(g.approach, g.T_world_tcp[:3, 2])
        if g.q_grasp is not None:
            T = BASE @ fk_tool0(g.q_grasp) @ T_TOOL0_TCP
            assert np.allclose(T, g.T_world_tcp, atol=1e-6)
            assert np.abs(g.q_pregrasp - g.q_grasp).max() <= cfg.branch_tol_rad
            assert np.abs(g.q_lift - g.q_grasp).max() <= cfg.branch_tol_rad


def test_demo_scene_plan_is_valid_and_ranked():
    objects, bin_geometry, T_base = demo_scene(10, seed=1)
    planner = GraspPlanner()
    res = planner.plan(objects, T_base, bin_geometry)
    assert res.best is not None and res.best is res.ranked[0]
    assert set(res.rejections) == set(REJECTION_REASONS)
    assert len(res.ranked) == planner.config.max_ranked
    _check_valid(res, objects, bin_geometry, planner.config)
    scores = np.array([g.top_down for g in res.ranked])
    assert scores[0] >= scores.max() - planner.config.top_down_tol  # top-down first
    for key in ("scene", "sampling", "quality", "collision", "ik", "ranking", "total"):
        assert key in res.timings_ms


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_early_stop_ranks_the_grasps_that_checking_all_would(seed):
    objects, bin_geometry, T_base = demo_scene(12, seed=seed)
    lazy = GraspPlanner().plan(objects, T_base, bin_geometry)
    full = GraspPlanner(GraspPlannerConfig(exhaustive=True)).plan(objects, T_base, bin_geometry)
    assert len(lazy.ranked) == len(full.ranked) == GraspPlannerConfig().max_ranked
    scores = [g.top_down for g in full.ranked]  # one tie group: the whole list is settled
    assert min(scores) >= max(scores) - GraspPlannerConfig().top_down_tol
    for a, b in zip(lazy.ranked, full.ranked, strict=True):
        assert a.instance_id == b.instance_id
        np.testing.assert_array_equal(a.T_world_tcp, b.T_world_tcp)
        assert a.opening == b.opening
    assert lazy.n_evaluated < full.n_evaluated  # it did stop early


def test_top_settled_waits_for_candidates_that_could_still_rank_first():
    def settled(scores, places, found, unchecked, limit=2):
        return _top_settled(
            np.array(scores),
            np.array(places),
            np.array(found, dtype=int),
            np.array(unchecked, dtype=int),
            limit,
            0.02,
        )

    # found: 1.00 (place 0) and 0.99 (place 2); the group runs down to 0.98
    scores, places = [1.00, 0.99, 0.985, 0.99, 0.95], [0, 2, 1, 3, 4]
    assert settled(scores, places, [0, 1], [3, 4])  # 0.99 at place 3 comes after; 0.95 is out
    assert not settled(scores, places, [0, 1], [2])  # 0.985 could take place 1
    assert not settled(scores, places, [0, 1], [3], limit=3)  # too few found
    # best found 0.99: the group starts at 0.97 unless the unchecked 1.00 (place 3, after the
    # second found one) is valid, which would lift it to 0.98 and leave out the found 0.975
    # at place 0: the first two are (0.975, 0.99) or (0.99, 0.99)
    scores, places = [0.975, 0.99, 0.99, 1.00], [0, 1, 3, 4]
    assert not settled(scores, places, [0, 1, 2], [3])
    assert settled(scores, places, [1, 2], [])
    assert settled([0.99, 0.99, 0.95], [1, 3, 0], [0, 1], [2])  # 0.95 cannot join 0.97..0.99


def test_grasp_against_bin_wall_is_rejected():
    bin_geometry = demo_bin()  # inner x half-length 0.20 m -> wall face at x = 0.70
    # a box touching the +x wall, long along y (a2 = 0.03), narrow along x (a1 = 0.02)
    obj = _obj(1, (0.70 - 0.021, 0.0, 0.025))
    cfg = GraspPlannerConfig(exhaustive=True)
    res = GraspPlanner(cfg).plan([obj], BASE, bin_geometry)
    assert res.rejections["collision_bin"] > 0
    assert res.best is not None
    _check_valid(res, [obj], bin_geometry, cfg)
    for g in res.ranked:  # the fingers never go between the box and the wall
        assert abs(g.T_world_tcp[0, 0]) < 0.5  # closing axis roughly along y
    # the same box in the middle of the bin may be closed along x
    free = GraspPlanner(cfg).plan([_obj(1, (0.5, 0.0, 0.025))], BASE, bin_geometry)
    assert any(abs(g.T_world_tcp[0, 0]) > 0.9 for g in free.ranked)


def test_neighbour_sq_collision_is_detected():
    bin_geometry = demo_bin()
    target = _obj(1, (0.5, 0.0, 0.025))
    # neighbours 4.5 cm away along +-x leave no room for a finger closing along x
    nb = [_obj(2, (0.5 + 0.045, 0.0, 0.025), seed=1), _obj(3, (0.5 - 0.045, 0.0, 0.025), seed=2)]
    cfg = GraspPlannerConfig(exhaustive=True)
    res = GraspPlanner(cfg).plan([target, *nb], BASE, bin_geometry, targets=[1])
    assert res.rejections["collision_object"] > 0
    assert all(g.instance_id == 1 for g in res.ranked)
    _check_valid(res, [target, *nb], bin_geometry, cfg)
    for g in res.ranked:
        assert abs(g.T_world_tcp[0, 0]) < 0.5  # fingers go in along y, away from the neighbours


def _patch(x: float, half_y: float = 0.03, top: float = 0.05, step: float = 0.002) -> np.ndarray:
    """Points (N, 3) of a vertical 6 mm thick slab at world x, as the masks might leave out."""
    xs = np.arange(x - 0.003, x + 0.003 + 1e-9, step)
    ys = np.arange(-half_y, half_y + 1e-9, step)
    zs = np.arange(0.004, top + 1e-9, step)
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)


def test_unsegmented_points_keep_the_fingers_off():
    bin_geometry = demo_bin()
    target = _obj(1, (0.5, 0.0, 0.025))
    cfg = GraspPlannerConfig(exhaustive=True)
    planner = GraspPlanner(cfg)
    free = planner.plan([target], BASE, bin_geometry)
    assert free.rejections["collision_unsegmented"] == 0
    assert any(abs(g.T_world_tcp[0, 0]) > 0.9 for g in free.ranked)  # closes along x
    # slabs 4.5 cm either side along x: no instance holds them, a finger closing along x
    # would come down on them
    slabs = np.concatenate([_patch(0.5 + 0.045), _patch(0.5 - 0.045)])
    res = planner.plan([target], BASE, bin_geometry, unsegmented=slabs)
    assert res.rejections["collision_unsegmented"] > 0
    assert res.best is not None
    scene = build_scene([target], bin_geometry, cfg, unsegmented=slabs)
    for g in res.ranked:
        assert abs(g.T_world_tcp[0, 0]) < 0.5  # fingers go in along y
        rep = scene.check(g.T_world_tcp, g.opening, width=g.width, touch="obj/1/")
        assert not rep.in_collision, rep.contacts
    # unsegmented points the target's SQ covers are the target itself: nothing changes
    own = planner.plan([target], BASE, bin_geometry, unsegmented=target.cloud)
    assert own.rejections == free.rejections
    assert [g.opening for g in own.ranked] == [g.opening for g in free.ranked]
    # NaN rows are dropped, not planned around
    nan = planner.plan([target], BASE, bin_geometry, unsegmented=np.full((5, 3), np.nan))
    assert nan.rejections == free.rejections


def test_unreachable_object_is_skipped():
    bin_geometry = demo_bin()
    near = _obj(1, (0.40, 0.0, 0.025))
    far = _obj(2, (0.65, 0.0, 0.025), seed=3)
    T_base = np.eye(4)
    T_base[:3, 3] = (-0.5, 0.0, 0.0)  # the far object is 1.15 m from the base: beyond reach
    res = GraspPlanner(GraspPlannerConfig(exhaustive=True)).plan([near, far], T_base, bin_geometry)
    assert res.rejections["unreachable"] > 0
    assert res.ranked and {g.instance_id for g in res.ranked} == {1}
    only_far = GraspPlanner().plan([near, far], T_base, bin_geometry, targets=[2])
    assert only_far.best is None and only_far.rejections["unreachable"] > 0


def test_top_down_preferred_and_com_tie_break():
    # a tilted long box: the most vertical approach wins; ties go to the closest to the COM
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("y", 10, degrees=True).as_matrix()
    sq = Superquadric(
        np.array([0.05, 0.02, 0.02]), np.array([0.1, 0.1]), R, np.array([0.5, 0.0, 0.03])
    )
    obj = SceneObject(1, sq, observed_cloud(sq, np.random.default_rng(0)))
    cfg = GraspPlannerConfig(exhaustive=True, max_ranked=10000)
    res = GraspPlanner(cfg).plan([obj], BASE, demo_bin())
    td = np.array([g.top_down for g in res.ranked])
    com = np.array([g.com_distance for g in res.ranked])
    assert res.best.top_down == pytest.approx(td.max(), abs=cfg.top_down_tol)
    assert res.best.top_down > 0.99
    tied = td >= td.max() - cfg.top_down_tol
    assert tied.sum() > 1 and res.best.com_distance == pytest.approx(com[tied].min())


def test_quality_gate_in_planner():
    from rgbsq.grasping import SurfaceQuality

    sq = Superquadric(
        np.array([0.06, 0.02, 0.025]), np.array([0.1, 0.1]), np.eye(3), np.array([0.5, 0, 0.025])
    )
    pts = sq.sample_surface(800)
    bad = np.where(pts[:, 0] > 0.5, 0.05, 0.9)
    cloud = observed_cloud(sq, np.random.default_rng(0))
    cfg = GraspPlannerConfig(exhaustive=True, max_ranked=10000)
    good_res = GraspPlanner(cfg).plan(
        [SceneObject(1, sq, cloud, SurfaceQuality(pts, np.full(len(pts), 0.9)))], BASE, demo_bin()
    )
    bad_res = GraspPlanner(cfg).plan(
        [SceneObject(1, sq, cloud, SurfaceQuality(pts, bad))], BASE, demo_bin()
    )
    assert good_res.rejections["low_quality"] == 0
    assert bad_res.rejections["low_quality"] > 0
    assert any(g.T_world_tcp[0, 3] > 0.52 for g in good_res.ranked)
    assert bad_res.ranked and all(
        g.T_world_tcp[0, 3] < 0.5 + cfg.region_size for g in bad_res.ranked
    )
    assert all(g.quality > cfg.sigma for g in bad_res.ranked)


@pytest.mark.parametrize("planner_cls", [OBBPlanner, TopDownOBBPlanner, CentroidPlanner])
def test_baselines_produce_valid_top_down_grasps(planner_cls):
    bin_geometry = demo_bin()
    obj = _obj(1, (0.5, 0.0, 0.025))  # 4 cm across x, 6 cm across y
    planner = planner_cls()
    res = planner.plan([obj], BASE, bin_geometry)
    assert res.best is not None and res.best.source == planner.name
    g = res.best
    assert g.top_down == pytest.approx(1.0)
    assert abs(g.T_world_tcp[0, 0]) > 0.95  # closes across the narrow (x) side
    assert g.width == pytest.approx(0.04, abs=0.006)
    assert np.allclose(g.T_world_tcp[:2, 3], (0.5, 0.0), atol=0.005)
    _check_valid(res, [obj], bin_geometry, planner.config)
    # a box wider than the stroke both ways is refused as too wide
    wide = _obj(2, (0.5, 0.0, 0.025), scales=(0.05, 0.05, 0.02))
    assert planner.plan([wide], BASE, bin_geometry).rejections["too_wide"] > 0


def test_cloud_box_holds_the_cloud_and_stands_on_the_floor():
    """A cylinder lying on the floor, turned 30° about z: its cloud's box has the cylinder's
    footprint (40 x 100 mm) and height, its long side along the axis, and holds every point."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("zy", [30, 90], degrees=True).as_matrix()
    floor_z = float(demo_bin().T_world_bin[2, 3])
    cyl = Superquadric(
        np.array([0.02, 0.02, 0.05]), np.array([0.1, 1.0]), R, np.array([0.5, 0.0, floor_z + 0.02])
    )
    cloud = observed_cloud(cyl, np.random.default_rng(0), n=3000, noise=0.0)
    box = cloud_box(cloud, demo_bin())
    assert box is not None and np.allclose(box.shapes, 0.1)
    assert np.sort(2.0 * box.scales[:2]) == pytest.approx([0.04, 0.10], abs=0.003)
    assert box.translation[2] - box.scales[2] == pytest.approx(floor_z, abs=1e-9)
    assert box.translation[2] + box.scales[2] == pytest.approx(floor_z + 0.04, abs=0.002)
    long_side = box.rotation[:, int(np.argmax(box.scales[:2]))]
    assert abs(long_side @ R[:, 2]) > 0.999
    local = (cloud - box.translation) @ box.rotation
    assert np.all(np.abs(local) <= box.scales + 1e-9)
    # on another object's points 5 cm up, the box goes down to them, not to the floor
    under = np.array([[0.5, 0.0, floor_z + 0.045], [0.9, 0.0, floor_z + 0.09]])  # 2nd: outside
    raised = cloud_box(cloud + np.array([0.0, 0.0, 0.05]), demo_bin(), others=under)
    assert raised.translation[2] - raised.scales[2] == pytest.approx(floor_z + 0.045)
    # without a bin: down to the cloud's lowest point; NaN rows are dropped; < 3 points: none
    free = cloud_box(np.vstack([cloud, np.full((4, 3), np.nan)]), None)
    assert free.translation[2] - free.scales[2] == pytest.approx(cloud[:, 2].min())
    assert cloud_box(cloud[:2], demo_bin()) is None


def test_the_obb_baseline_plans_on_the_box_of_the_cloud_not_on_the_fitted_sq():
    bin_geometry = demo_bin()
    cfg = GraspPlannerConfig(exhaustive=True)
    target = _obj(1, (0.5, 0.0, 0.025))
    wrong = SceneObject(
        1,
        Superquadric(np.full(3, 0.01), np.ones(2), np.eye(3), np.array([0.42, 0.08, 0.05])),
        target.cloud,
    )
    right_res = OBBPlanner(cfg).plan([target], BASE, bin_geometry)
    wrong_res = OBBPlanner(cfg).plan([wrong], BASE, bin_geometry)
    assert right_res.best is not None and len(right_res.ranked) == len(wrong_res.ranked)
    for a, b in zip(right_res.ranked, wrong_res.ranked, strict=True):
        np.testing.assert_allclose(a.T_world_tcp, b.T_world_tcp)
    assert all(np.isnan(g.quality) for g in right_res.ranked)  # no quality gate
    # an object with fewer than 3 cloud points has no box and gets no grasp
    bare = SceneObject(2, target.sq, target.cloud[:2] + np.array([0.1, 0.0, 0.0]))
    assert OBBPlanner(cfg).plan([bare], BASE, bin_geometry, targets=[2]).best is None


def test_box_fallback_grasps_an_object_its_fit_gives_no_grasp_after_every_sq_grasp():
    """A 40 x 60 mm box fitted 120 mm wide both ways: every SQ grasp is too wide for the
    stroke. With box_fallback (the default) its cloud's box gives grasps (source "box", no
    quality, as wide as the box), listed after the SQ grasps of a well fitted neighbour."""
    bin_geometry = demo_bin()
    target = _obj(1, (0.5, 0.0, 0.025))
    too_wide = Superquadric(
        np.array([0.06, 0.06, 0.025]), np.full(2, 0.2), np.eye(3), (0.5, 0, 0.025)
    )
    fitted = SceneObject(1, too_wide, target.cloud)
    neighbour = _obj(2, (0.42, -0.08, 0.025), seed=1)
    cfg_off = GraspPlannerConfig(exhaustive=True, box_fallback=False)
    off = GraspPlanner(cfg_off).plan([fitted], BASE, bin_geometry)
    assert off.best is None and off.rejections["too_wide"] > 0
    cfg = GraspPlannerConfig(exhaustive=True, box_fallback=True, max_ranked=200)
    alone = GraspPlanner(cfg).plan([fitted], BASE, bin_geometry)
    assert alone.best is not None and {g.source for g in alone.ranked} == {"box"}
    assert all(np.isnan(g.quality) for g in alone.ranked)
    assert all(g.width <= 0.065 for g in alone.ranked)  # the 40 x 60 mm box, noisy cloud
    _check_valid(alone, [fitted], bin_geometry, cfg)
    both = GraspPlanner(cfg).plan([fitted, neighbour], BASE, bin_geometry)
    sources = [(g.source, g.instance_id) for g in both.ranked]
    assert ("sq", 2) in sources and ("box", 1) in sources
    assert {s for s, _ in sources} == {"sq", "box"}
    assert max(i for i, s in enumerate(sources) if s[0] == "sq") < sources.index(("box", 1))
    # an object with an SQ grasp gets no box grasps; the baselines never fall back
    assert GraspPlannerConfig().box_fallback
    assert all(g.source == "sq" for g in both.ranked if g.instance_id == 2)
    assert OBBPlanner(cfg).plan([fitted], BASE, bin_geometry).ranked[0].source == "obb"


def _ball_on_the_floor(radius: float, seed: int = 0) -> SceneObject:
    floor_z = float(demo_bin().T_world_bin[2, 3])
    ball = Superquadric(
        np.full(3, radius), np.ones(2), np.eye(3), np.array([0.5, 0.0, floor_z + radius])
    )
    return SceneObject(1, ball, observed_cloud(ball, np.random.default_rng(seed), n=3000))


def _line_heights_on_box(candidates, box: Superquadric) -> np.ndarray:
    """Height of each candidate's grasp line above the box centre / the box's half height."""
    return (candidates.contacts[:, :, 2].mean(axis=1) - box.translation[2]) / box.scales[2]


def test_grasps_on_a_tall_box_keep_their_lines_off_its_top():
    """The box of a 60 mm ball's cloud says its sides are vertical, which near the top they
    are not: no grasp line lies above box_max_line_height (0.4) of the box's half height,
    those sampled there are counted as "box_top", and lines at 0.4 are kept. A 30 mm tall box
    (a puck's: at most shallow_max_height) keeps its lines at 0.7; so does the ball's box
    when the cap is lifted."""
    ball = _ball_on_the_floor(0.03)
    (boxed,) = boxed_objects([ball], demo_bin())
    assert 2.0 * boxed.sq.scales[2] == pytest.approx(0.06, abs=0.003)
    cfg = GraspPlannerConfig()
    for cands in (
        GraspPlanner(cfg).generate_on_boxes([boxed], demo_bin()),
        OBBPlanner(cfg).generate([boxed], demo_bin()),
    ):
        heights = _line_heights_on_box(cands, boxed.sq)
        assert len(heights) and heights.max() == pytest.approx(0.4, abs=0.01)
        assert cands.rejected["box_top"] > 0
    uncapped = OBBPlanner(GraspPlannerConfig(box_max_line_height=0.7)).generate(
        [boxed], demo_bin()
    )
    assert _line_heights_on_box(uncapped, boxed.sq).max() == pytest.approx(0.7, abs=0.01)
    floor_z = float(demo_bin().T_world_bin[2, 3])
    puck = Superquadric(
        np.array([0.03, 0.03, 0.015]), np.array([0.1, 1.0]), np.eye(3), (0.5, 0, floor_z + 0.015)
    )
    puck_obj = SceneObject(1, puck, observed_cloud(puck, np.random.default_rng(0)))
    (low,) = boxed_objects([puck_obj], demo_bin())
    low_cands = OBBPlanner(cfg).generate([low], demo_bin())
    assert _line_heights_on_box(low_cands, low.sq).max() == pytest.approx(0.7, abs=0.01)
    assert low_cands.rejected.get("box_top", 0) == 0


def test_the_box_fallback_keeps_its_grasps_off_the_top_of_a_tall_box():
    """A ball fitted far too wide (no SQ grasp): the fallback's grasps on its cloud's box put
    the TCP at most 0.4 of the box's half height plus the pads' reach above its centre; with
    the cap lifted some go higher."""
    ball = _ball_on_the_floor(0.03)
    fitted = SceneObject(1, dataclasses.replace(ball.sq, scales=np.full(3, 0.06)), ball.cloud)
    (boxed,) = boxed_objects([ball], demo_bin())
    cfg = GraspPlannerConfig()
    reach = cfg.gripper.tip_ahead - cfg.line_on_pad  # the TCP above the grasp line, at most
    highest = {}
    for cap in (0.4, 0.7):
        res = GraspPlanner(
            GraspPlannerConfig(exhaustive=True, max_ranked=500, box_max_line_height=cap)
        ).plan([fitted], BASE, demo_bin())
        assert res.ranked and {c.source for c in res.ranked} == {"box"}
        highest[cap] = max(c.T_world_tcp[2, 3] for c in res.ranked) - boxed.sq.translation[2]
    assert highest[0.4] <= 0.4 * boxed.sq.scales[2] + reach + 1e-6
    assert highest[0.7] > 0.4 * boxed.sq.scales[2] + reach + 0.005


def test_an_sq_that_leaves_much_of_its_cloud_outside_gives_way_to_the_box_of_the_cloud():
    """An L-bracket lying on its side, seen from above: a 70 x 8 mm arm along x and a 8 x 50 mm
    arm along y at its end, 30 mm tall, fitted as the first arm alone. The quality gate passes
    such a fit (every SQ surface point has the arm's points on it), but nearly half the cloud
    lies outside it. With unexplained_share (off by default) the object gets the grasps of
    its cloud's box instead of the SQ's."""
    bin_geometry = demo_bin()
    rng = np.random.default_rng(0)
    arm_x = Superquadric(
        np.array([0.035, 0.004, 0.015]), np.full(2, 0.1), np.eye(3), (0.5, 0, 0.015)
    )
    arm_y = Superquadric(
        np.array([0.004, 0.025, 0.015]), np.full(2, 0.1), np.eye(3), (0.531, 0.029, 0.015)
    )
    cloud = np.vstack([observed_cloud(arm_x, rng), observed_cloud(arm_y, rng)])
    cfg = GraspPlannerConfig(max_ranked=200, unexplained_share=0.30)
    share = unexplained_share(arm_x, cloud, cfg.unexplained_distance)
    assert cfg.unexplained_share < share < 0.6, share  # 0.45
    lying = SceneObject(1, arm_x, cloud)
    res = GraspPlanner(cfg).plan([lying], BASE, bin_geometry)
    assert res.ranked and {g.source for g in res.ranked} == {"box"}
    assert any("leaves" in n and "no SQ grasps" in n for n in res.notes)
    kept = GraspPlanner(GraspPlannerConfig(max_ranked=200)).plan([lying], BASE, bin_geometry)
    assert "sq" in {g.source for g in kept.ranked}  # off by default
    # a fit that covers its cloud keeps its SQ grasps
    whole = _obj(2, (0.42, -0.08, 0.025), seed=1)
    assert unexplained_share(whole.sq, whole.cloud, cfg.unexplained_distance) < 0.05
    both = GraspPlanner(cfg).plan([lying, whole], BASE, bin_geometry)
    assert {g.source for g in both.ranked if g.instance_id == 2} == {"sq"}
    assert {g.source for g in both.ranked if g.instance_id == 1} <= {"box"}


def test_unexplained_share_counts_the_points_outside_the_sq():
    sq = Superquadric(np.array([0.02, 0.02, 0.02]), np.ones(2), np.eye(3), (0.1, 0.0, 0.0))
    on_surface = np.array([[0.12, 0, 0], [0.1, 0.02, 0], [0.1, 0, -0.02]])
    outside = np.array([[0.2, 0, 0], [np.nan, 0, 0]])
    assert unexplained_share(sq, on_surface, 0.001) == 0.0
    assert unexplained_share(sq, np.vstack([on_surface, outside]), 0.001) == pytest.approx(0.25)
    assert unexplained_share(sq, np.zeros((0, 3)), 0.005) == 0.0
    with pytest.raises(InvalidInputError):
        unexplained_share(sq, on_surface, -0.001)


def test_the_obb_baseline_closes_along_the_free_side_where_one_top_down_grasp_cannot():
    """Slabs (instances) 4.5 cm either side of a 40 x 60 mm box along x: the one top-down
    grasp of obb_top closes across the narrow x side and is blocked; the OBB planner samples
    the box's other axis too and closes along y; the centroid planner turns its line off x."""
    bin_geometry = demo_bin()
    cfg = GraspPlannerConfig(exhaustive=True)
    target = _obj(1, (0.5, 0.0, 0.025))
    slabs = [
        SceneObject(
            k,
            Superquadric(
                np.array([0.003, 0.03, 0.023]), np.full(2, 0.1), np.eye(3), np.array([x, 0, 0.027])
            ),
            _patch(x),
        )
        for k, x in ((2, 0.545), (3, 0.455))
    ]
    objects = [target, *slabs]
    res = OBBPlanner(cfg).plan(objects, BASE, bin_geometry, targets=[1])
    assert res.best is not None and abs(res.best.T_world_tcp[1, 0]) > 0.95  # closes along y
    _check_valid(res, objects, bin_geometry, cfg)  # against the true SQs too
    top = TopDownOBBPlanner(cfg).plan(objects, BASE, bin_geometry, targets=[1])
    assert top.best is None and top.rejections["collision_object"] > 0
    turned = CentroidPlanner(cfg).plan(objects, BASE, bin_geometry, targets=[1])
    assert turned.best is not None and abs(turned.best.T_world_tcp[0, 0]) < 0.9  # turned off x
    assert turned.rejections["collision_object"] > 0
    _check_valid(turned, objects, bin_geometry, cfg)
    assert planner_class("obb") is OBBPlanner and planner_class("sq") is GraspPlanner
    with pytest.raises(ValueError, match="planner must be one of"):
        planner_class("mvbb")


def test_the_centroid_baseline_ranks_by_its_own_turns_not_by_the_fitted_sq():
    """A 40 x 60 mm box whose fitted SQ is turned 45° (a bad fit): the centroid planner still
    closes across the cloud's principal axis first. Ranked by the SQ's faces, the line 45° off
    it (square to the wrong SQ) came first."""
    from scipy.spatial.transform import Rotation

    target = _obj(1, (0.5, 0.0, 0.025))
    R = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    wrong = SceneObject(
        1, Superquadric(target.sq.scales, target.sq.shapes, R, target.sq.translation), target.cloud
    )
    res = CentroidPlanner(GraspPlannerConfig(exhaustive=True)).plan([wrong], BASE, demo_bin())
    assert res.best is not None and abs(res.best.T_world_tcp[0, 0]) > 0.99  # across x


def test_grasps_that_open_the_fingers_fully_come_after_those_with_margin():
    """A lying box 78 x 50 mm: closing across its 78 mm (within opening_margin of the stroke,
    the fingers open fully) is valid but ranked after every grasp across its 50 mm."""
    cfg = GraspPlannerConfig(exhaustive=True)
    obj = _obj(1, (0.5, 0.0, 0.02), scales=(0.039, 0.025, 0.02), shapes=(0.2, 0.2))
    res = GraspPlanner(cfg).plan([obj], BASE, demo_bin())
    widths = np.array([g.width for g in res.ranked])
    tight = widths + cfg.opening_margin > cfg.gripper.stroke
    assert not tight[0] and widths[0] == pytest.approx(0.05, abs=2e-3)
    wide = GraspPlanner(cfg).plan(
        [_obj(1, (0.5, 0.0, 0.02), scales=(0.039, 0.039, 0.02), shapes=(0.2, 0.2))],
        BASE,
        demo_bin(),
    )
    # a box that is 78 mm both ways keeps its only grasps: tight ones are ranked, not dropped
    assert wide.best is not None and wide.best.width + cfg.opening_margin > cfg.gripper.stroke


def test_a_cube_is_closed_square_to_its_faces():
    """A cube turned 25° about z is closed square to two faces, although the sampling also
    offers straight-down grasps turned onto its edges (the tie-break itself: the rank test)."""
    from scipy.spatial.transform import Rotation

    from rgbsq.grasping.planner import contact_misalignment_deg

    R = Rotation.from_euler("z", 25, degrees=True).as_matrix()
    sq = Superquadric(np.full(3, 0.0225), np.array([0.1, 0.1]), R, np.array([0.5, 0.0, 0.0225]))
    cube = SceneObject(1, sq, observed_cloud(sq, np.random.default_rng(0)))
    cfg = GraspPlannerConfig(exhaustive=True)
    best = GraspPlanner(cfg).plan([cube], BASE, demo_bin()).best
    x = best.T_world_tcp[:3, 0]
    assert max(abs(x @ R[:, 0]), abs(x @ R[:, 1])) > np.cos(np.radians(1.0))
    # the planner's sampling does offer turned lines at the same height
    cands = GraspPlanner(cfg).generate([cube], demo_bin())
    turn = contact_misalignment_deg(cands, {1: sq})
    assert turn.min() < 1.0 and np.any((turn > 5.0) & (cands.top_down > 0.999))


def test_a_cube_fitted_as_a_diamond_section_is_closed_across_its_faces():
    """The fitter may give a cube's section as a rhombus (ε2 near 2, its x and y axes on the
    corners: the cube turned 45° in the SQ frame). Closing along those axes meets two vertical
    edges (in the graph evaluation such a cube slipped out of the pads in the lift); the
    sampling also closes along the faces' normals, and those square grasps rank first. With
    ``pointy_eps`` 2 (never pointed) every top-down grasp closes corner to corner."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("z", 25, degrees=True).as_matrix()
    cube = Superquadric(np.full(3, 0.0225), np.array([0.1, 0.1]), R, np.array([0.5, 0.0, 0.0225]))
    R_fit = R @ Rotation.from_euler("z", 45, degrees=True).as_matrix()
    fit = Superquadric(
        np.array([0.0314, 0.0314, 0.022]), np.array([0.16, 1.97]), R_fit, cube.translation
    )
    obj = SceneObject(1, fit, observed_cloud(cube, np.random.default_rng(0)))

    def off_faces_deg(g) -> float:
        x = g.T_world_tcp[:3, 0]
        return float(np.degrees(np.arccos(min(1.0, max(abs(x @ R[:, 0]), abs(x @ R[:, 1]))))))

    best = GraspPlanner(GraspPlannerConfig(exhaustive=True)).plan([obj], BASE, demo_bin()).best
    assert off_faces_deg(best) < 1.0 and best.width == pytest.approx(0.045, abs=0.002)
    cfg = GraspPlannerConfig(exhaustive=True, pointy_eps=2.0)
    ranked = GraspPlanner(cfg).plan([obj], BASE, demo_bin()).ranked
    assert ranked and all(off_faces_deg(g) > 44.0 for g in ranked if g.top_down > 0.999)


def _turns_of_ranked(planner, objects, ranked) -> np.ndarray:
    """(K,) [deg] the planner's contact misalignment of each ranked grasp, looked up among its
    sampled candidates by pose."""
    from rgbsq.grasping.planner import contact_misalignment_deg

    cands = planner.generate(objects, demo_bin())
    turn = contact_misalignment_deg(cands, {o.instance_id: o.sq for o in objects})
    flat = cands.T_world_tcp.reshape(len(cands), -1)
    return np.array(
        [turn[np.argmin(np.abs(flat - g.T_world_tcp.reshape(1, -1)).max(axis=1))] for g in ranked]
    )


def test_grasps_turned_onto_a_box_s_edges_rank_after_the_square_ones():
    """A lying box 80 x 30 mm turned 25° about z: the sampling offers straight-down lines turned
    11° off its faces, nearer its centre of mass than some square ones. With square_tol_deg
    (default 5°) every square grasp of the top-down tie group comes before every turned one;
    with 0 the centre of mass orders them and a turned one comes second."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("z", 25, degrees=True).as_matrix()
    sq = Superquadric(np.array([0.04, 0.015, 0.01]), np.array([0.1, 0.1]), R, [0.5, 0.0, 0.01])
    box = SceneObject(1, sq, observed_cloud(sq, np.random.default_rng(0)))
    cfg = GraspPlannerConfig(exhaustive=True, max_ranked=10000)
    assert cfg.square_tol_deg == 5.0
    planner = GraspPlanner(cfg)
    ranked = planner.plan([box], BASE, demo_bin()).ranked
    s0 = max(g.top_down for g in ranked)  # the first tie group: scores within tol of the best
    top = [g for g in ranked if g.top_down >= s0 - cfg.top_down_tol]
    turned = _turns_of_ranked(planner, [box], top) > cfg.square_tol_deg
    assert turned.any() and not turned.all()
    # square ones first; a grasp that opens the fingers fully (across 80 mm) is one tier down
    # as well, level with a turned one
    tight = np.array([g.width + cfg.opening_margin > cfg.gripper.stroke for g in top])
    tier = turned.astype(int) + tight
    assert tight.any() and not np.any(np.diff(tier) < 0), tier
    off = GraspPlanner(GraspPlannerConfig(exhaustive=True, max_ranked=10000, square_tol_deg=0.0))
    first = off.plan([box], BASE, demo_bin()).ranked[:2]
    turned_off = _turns_of_ranked(off, [box], first) > 5.0
    assert turned_off[1] and not turned_off[0]
    with pytest.raises(ValueError, match="square_tol_deg"):
        GraspPlannerConfig(square_tol_deg=-1.0)


def test_baselines_rank_as_before_the_square_tier():
    """The baselines ignore the SQs: the square tier (measured on the SQ) is not theirs."""
    assert GraspPlanner.ranks_square_first
    assert not TopDownOBBPlanner.ranks_square_first and not CentroidPlanner.ranks_square_first
    planner = TopDownOBBPlanner(GraspPlannerConfig())
    np.testing.assert_array_equal(
        planner._tier(np.array([0.03, 0.08]), np.array([30.0, 0.0])), [0, 1]
    )
