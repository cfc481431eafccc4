"""Grasps read off the measured cloud, for objects no SQ grasp serves (an upright U-channel)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.grasping import GraspPlanner, GraspPlannerConfig, SceneObject
from rgbsq.grasping.cloud_check import check_grasps
from rgbsq.grasping.cloud_grasps import (
    CloudGraspConfig,
    cloud_grasps,
    top_down_stack,
    wants_cloud_grasps,
)
from rgbsq.grasping.types import BinGeometry
from rgbsq.sq import Superquadric

CFG = GraspPlannerConfig(cloud_fallback=True, box_fallback=False)  # the cloud fallback alone
BIN = BinGeometry(np.eye(4), inner_size=(0.40, 0.30, 0.15))  # floor at z = 0


def _grid(x0, x1, y0, y1, z, step=0.002):
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def _upright_u_cloud():
    """What a camera above sees of an upright U-channel on the floor: its 6 mm base's top
    (z = 6 mm, between the walls) and the tops of its two walls (6 mm thick, 36 mm high),
    60 mm across (x) and 30 mm long (y)."""
    floor = _grid(-0.022, 0.022, -0.015, 0.015, 0.006)
    left = _grid(-0.030, -0.024, -0.015, 0.015, 0.036)
    right = _grid(0.024, 0.030, -0.015, 0.015, 0.036)
    return np.vstack([floor, left, right])


def _plate_fit():
    """The SQ such a cloud gets: a thin plate at the inner floor."""
    return Superquadric(
        scales=np.array([0.024, 0.016, 0.003]),
        shapes=np.array([0.1, 0.1]),
        rotation=np.eye(3),
        translation=np.array([0.0, 0.0, 0.003]),
    )


def test_top_down_stack_depths_and_width_limit():
    g = CFG.gripper
    stack = top_down_stack(
        np.zeros(2), np.array([1.0, 0.0]), 0.03, 0.08, 0.0, 0.0, np.zeros(3), 7, CFG
    )
    assert len(stack) == CFG.n_depths
    depth = min(0.04, g.palm_behind - CFG.palm_clearance)
    np.testing.assert_allclose(stack.T_world_tcp[0, 2, 3], 0.08 - depth)
    np.testing.assert_allclose(np.diff(stack.T_world_tcp[:, 2, 3]), CFG.depth_step)
    np.testing.assert_allclose(stack.T_world_tcp[:, :3, 2], [[0, 0, -1]] * len(stack))
    np.testing.assert_allclose(stack.T_world_tcp[:, :3, 0], [[1, 0, 0]] * len(stack))
    assert (stack.instance_id == 7).all()
    np.testing.assert_allclose(stack.opening, 0.03 + CFG.opening_margin)
    # a low object: the fingertips stop palm_clearance above the floor
    low = top_down_stack(
        np.zeros(2), np.array([1.0, 0.0]), 0.03, 0.004, 0.0, 0.0, np.zeros(3), 1, CFG
    )
    assert low.T_world_tcp[:, 2, 3].min() == pytest.approx(g.tip_ahead + CFG.palm_clearance)
    wide = top_down_stack(
        np.zeros(2), np.array([1.0, 0.0]), 0.08, 0.05, 0.0, 0.0, np.zeros(3), 1, CFG
    )
    assert len(wide) == 0 and wide.rejected["too_wide"] > 0


def test_cloud_grasps_of_an_upright_u_channel_hold_a_wall():
    cloud = _upright_u_cloud()
    cands = cloud_grasps(cloud, 3, CFG, BIN)
    assert len(cands) > 0 and (cands.instance_id == 3).all()
    assert np.allclose(cands.top_down, 1.0)
    opening, ok = check_grasps(cands.T_world_tcp, cands.opening, cloud, CFG)
    assert ok.any()
    # every grasp the measured cloud supports holds the walls: across both (60 mm) or on one
    # of them; the 6 mm plate between them is too low for the pads
    x, width = cands.T_world_tcp[ok, 0, 3], cands.width[ok]
    assert np.all((width > 0.05) | (np.abs(x) > 0.012)), (x, width)
    assert np.all(opening[ok] <= CFG.gripper.stroke + 1e-12)
    # a wall's length is 30 mm: some supported grasp closes along it
    along_y = np.abs(cands.T_world_tcp[ok, 1, 0]) > 0.999
    assert along_y.any()
    np.testing.assert_allclose(cands.width[ok][along_y], 0.030, atol=0.003)


def test_cloud_grasps_close_along_the_footprint_sides_or_15_degrees_off_them():
    yaw = np.deg2rad(30.0)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    cands = cloud_grasps(_upright_u_cloud() @ Rz.T, 1, CFG, BIN)
    assert len(cands) > 0
    x = cands.T_world_tcp[:, :3, 0]
    closing_deg = np.degrees(np.arctan2(x[:, 1], x[:, 0]))
    off_side = (closing_deg - 30.0 + 45.0) % 90.0 - 45.0  # signed angle to the nearest side
    np.testing.assert_allclose(np.abs(off_side)[np.abs(off_side) > 1.0], 15.0, atol=1e-6)
    assert (np.abs(off_side) < 1e-6).any()
    # each grasp knows its turn off the sides (the planner's square tier)
    np.testing.assert_allclose(cands.turn_deg, np.abs(off_side), atol=1e-6)


def test_planner_ranks_cloud_grasps_along_the_sides_before_the_turned_ones():
    """On the turned upright U-channel every fallback grasp along a footprint side comes before
    every grasp 15° off the sides (the pads of those meet the walls' corners at an angle);
    without the tier the centre-of-mass order mixes them."""
    yaw = np.deg2rad(30.0)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    u = SceneObject(1, _plate_fit().replace(rotation=Rz), _upright_u_cloud() @ Rz.T)

    def off_side_deg(ranked):
        x = np.array([c.T_world_tcp[:3, 0] for c in ranked])
        closing = np.degrees(np.arctan2(x[:, 1], x[:, 0]))
        return np.abs((closing - 30.0 + 45.0) % 90.0 - 45.0)

    cfg = replace(CFG, exhaustive=True, max_ranked=10000)
    ranked = GraspPlanner(cfg).plan([u], None, BIN).ranked
    assert ranked and all(c.source == "cloud" for c in ranked)
    tier = (off_side_deg(ranked) > 1.0).astype(int)
    tier += np.array([c.width + CFG.opening_margin > CFG.gripper.stroke for c in ranked])
    assert 0 < np.count_nonzero(off_side_deg(ranked) > 1.0) < len(ranked)
    assert not np.any(np.diff(tier) < 0), tier
    mixed = GraspPlanner(replace(cfg, square_tol_deg=0.0)).plan([u], None, BIN).ranked
    assert np.any(np.diff((off_side_deg(mixed) > 1.0).astype(int)) < 0)


def test_cloud_grasps_only_for_objects_reaching_down_to_the_floor():
    # the same cloud 25 mm higher (lying on something): its height above the floor, and so
    # the grasp depth, is unknown
    raised = _upright_u_cloud() + np.array([0.0, 0.0, 0.025])
    assert len(cloud_grasps(raised, 1, CFG, BIN)) == 0
    assert len(cloud_grasps(raised, 1, CFG, BIN, CloudGraspConfig(max_floor_gap=0.04))) > 0
    assert len(cloud_grasps(raised, 1, CFG, None)) > 0  # no bin: no floor to test against


def test_cloud_grasps_need_a_cloud():
    assert len(cloud_grasps(np.zeros((3, 3)), 1, CFG, BIN)) == 0
    with pytest.raises(ConfigError, match="extra_yaws_deg"):
        CloudGraspConfig(extra_yaws_deg=(90.0,))


def test_planner_falls_back_to_cloud_grasps_only_where_the_sq_gives_none():
    cloud = _upright_u_cloud()
    u = SceneObject(1, _plate_fit(), cloud)
    box_sq = Superquadric(
        scales=np.array([0.02, 0.02, 0.02]),
        shapes=np.array([0.2, 0.2]),
        rotation=np.eye(3),
        translation=np.array([0.12, 0.0, 0.02]),
    )
    box_cloud = box_sq.sample_surface(2000, rng=np.random.default_rng(0))
    box_cloud = box_cloud[box_cloud[:, 2] > 0.035]  # its top, as a camera above sees it
    box = SceneObject(2, box_sq, box_cloud)
    cfg = replace(CFG, exhaustive=True, max_ranked=10000)
    off = GraspPlanner(replace(cfg, cloud_fallback=False)).plan([u, box], None, BIN)
    assert off.ranked and {c.instance_id for c in off.ranked} == {2}
    on = GraspPlanner(cfg).plan([u, box], None, BIN)
    sources = {(c.instance_id, c.source) for c in on.ranked}
    assert (2, "sq") in sources and (1, "cloud") in sources
    assert (2, "cloud") not in sources and (1, "sq") not in sources
    first_cloud = next(k for k, c in enumerate(on.ranked) if c.source == "cloud")
    assert all(c.source == "sq" for c in on.ranked[:first_cloud])
    assert all(c.source == "cloud" for c in on.ranked[first_cloud:])
    assert all(np.isnan(c.quality) for c in on.ranked[first_cloud:])
    assert "cloud_grasps" in on.timings_ms
    # with max_ranked SQ grasps found already the fallback is not sampled (it would only add
    # grasps ranked after them)
    lazy = GraspPlanner(replace(CFG, max_ranked=5)).plan([u, box], None, BIN)
    assert len(lazy.ranked) == 5 and all(c.source == "sq" for c in lazy.ranked)
    assert "cloud_grasps" not in lazy.timings_ms


def test_only_a_fit_that_is_a_plate_on_the_floor_wants_cloud_grasps():
    cloud = _upright_u_cloud()
    top = 0.02
    assert wants_cloud_grasps(_plate_fit(), cloud, BIN, top)  # its top 6 mm above the floor
    # the same U-channel fitted as a 36 mm block (the walls seen): a tall SQ that keeps no
    # grasp is blocked or round, the cloud cannot do better
    block = _plate_fit().replace(
        scales=np.array([0.030, 0.015, 0.018]), translation=np.array([0.0, 0.0, 0.018])
    )
    assert not wants_cloud_grasps(block, cloud, BIN, top)
    assert wants_cloud_grasps(block, cloud, BIN, 0.04)
    # the plate lying 30 mm up (on another object): its top is that high above the floor
    raised = _plate_fit().replace(translation=np.array([0.0, 0.0, 0.033]))
    assert not wants_cloud_grasps(raised, cloud + np.array([0.0, 0.0, 0.03]), BIN, top)
    # no bin: heights count from the cloud's lowest point
    assert wants_cloud_grasps(raised, cloud + np.array([0.0, 0.0, 0.03]), None, top)
    assert not wants_cloud_grasps(_plate_fit(), np.full((5, 3), np.nan), BIN, top)


def test_planner_gives_cloud_grasps_only_to_plates_on_the_floor():
    u = SceneObject(1, _plate_fit(), _upright_u_cloud())
    cfg = replace(CFG, exhaustive=True)
    assert {c.source for c in GraspPlanner(cfg).plan([u], None, BIN).ranked} == {"cloud"}
    # a gate lower than the plate's top leaves it with nothing
    low_gate = GraspPlanner(replace(cfg, cloud_fallback_max_top=0.004)).plan([u], None, BIN)
    assert low_gate.best is None and "cloud_grasps" not in low_gate.timings_ms
    with pytest.raises(ConfigError, match="cloud_fallback_max_top"):
        GraspPlannerConfig(cloud_fallback_max_top=-0.01)


def test_make_planner_passes_the_fallback_switch():
    from rgbsq.cell.oracle import make_planner

    assert make_planner("sq").config.cloud_fallback  # on by default, gated to plates
    assert not make_planner("sq", cloud_fallback=False).config.cloud_fallback
    # the baselines' own candidates come from the cloud: they never add the fallback
    assert not make_planner("obb").offers_cloud_fallback
