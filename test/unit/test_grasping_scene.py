"""The python-fcl planning scene: gripper geometry, sweep, lift, ACM, add / move / remove."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.errors import InvalidInputError
from rgbsq.grasping import GripperGeometry, PlanningScene
from rgbsq.sq import Superquadric

# explicit sizes (the geometry the figures below are worked out for), not the defaults
G = GripperGeometry(
    finger_thickness=0.012,
    finger_width=0.022,
    tip_ahead=0.012,
    finger_length=0.060,
    palm_size=(0.092, 0.070, 0.114),
    wrist_size=(0.090, 0.090, 0.100),
    padding=0.003,
)


def _down(x, y, z, yaw=0.0) -> np.ndarray:
    """TCP pose approaching straight down, closing along (cos yaw, sin yaw, 0)."""
    c, s = np.cos(yaw), np.sin(yaw)
    xa = np.array([c, s, 0.0])
    za = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([xa, np.cross(za, xa), za])
    T[:3, 3] = (x, y, z)
    return T


def _sq(t, scales=(0.02, 0.02, 0.03)) -> Superquadric:
    return Superquadric(np.array(scales), np.array([0.2, 1.0]), np.eye(3), np.array(t))


def test_fingers_straddle_object_palm_does_not():
    scene = PlanningScene(G, standoff=0.1)
    scene.add_superquadric("obj/1/sq", _sq((0.0, 0.0, 0.03)))
    T = _down(0.0, 0.0, 0.03)
    # open wider than the object: fingers pass beside it, palm is above its top (z = 0.06)
    assert not scene.check(T, 0.06).in_collision
    # too narrow: the fingers hit it
    rep = scene.check(T, 0.02)
    assert rep.in_collision
    assert {a for a, _ in rep.contacts} <= {"gripper/finger_left", "gripper/finger_right"}
    # allowed to touch the fingers (the target), not the palm: too deep a grasp still collides
    assert not scene.check(T, 0.02, touch="obj/1/").in_collision
    deep = scene.check(_down(0.0, 0.0, 0.0), 0.06, touch="obj/1/")
    assert deep.in_collision and ("gripper/palm", "obj/1/sq") in deep.contacts


def test_touch_prefixes_cover_objects_added_after_a_check():
    scene = PlanningScene(G, standoff=0.1)
    scene.add_superquadric("obj/1/sq", _sq((0.0, 0.0, 0.03)))
    T = _down(0.0, 0.0, 0.03)
    assert not scene.check(T, 0.02, touch="obj/1/").in_collision  # caches the prefix's matches
    scene.add_superquadric("obj/1/part", _sq((0.0, 0.0, 0.03), (0.025, 0.015, 0.03)))
    scene.add_superquadric("obj/2/sq", _sq((0.0, 0.0, 0.03), (0.015, 0.025, 0.03)))
    rep = scene.check(T, 0.02, touch="obj/1/")
    assert {o for _, o in rep.contacts} == {"obj/2/sq"}  # the new obj/1 part is allowed too
    scene.remove("obj/2/sq")
    assert not scene.check(T, 0.02, touch="obj/1/").in_collision


def test_approach_sweep_catches_obstacle_above_grasp():
    scene = PlanningScene(G, standoff=0.1)
    box_T = np.eye(4)
    box_T[:3, 3] = (0.0, 0.0, 0.33)  # above the gripper (top at 0.29 m), below its sweep
    scene.add_box("shelf", np.array([0.2, 0.2, 0.01]), box_T)
    T = _down(0.0, 0.0, 0.03)
    assert not scene.check(T, 0.05, sweep=False).in_collision
    rep = scene.check(T, 0.05, sweep=True)
    assert rep.in_collision and any(b == "shelf" for _, b in rep.contacts)


def test_acm_set_allowed_and_prefixes():
    scene = PlanningScene(G, standoff=0.0)
    scene.add_superquadric("obj/2/sq", _sq((0.0, 0.0, 0.0)))
    T = _down(0.0, 0.0, -0.03)
    assert scene.check(T, 0.06).in_collision  # palm inside the object (its top is at z = 0.03)
    scene.set_allowed("obj/2/", "gripper/palm", True)
    assert not scene.is_allowed("obj/2/sq", "gripper/wrist")
    assert scene.is_allowed("gripper/palm", "obj/2/sq")
    scene.set_allowed("obj/2/sq", "gripper/palm", False)  # exact name beats the prefix
    assert not scene.is_allowed("obj/2/sq", "gripper/palm")
    scene.clear_allowed()
    assert scene.check(T, 0.06).in_collision


def test_move_remove_and_clearance():
    scene = PlanningScene(G, standoff=0.0)
    scene.add_superquadric("obj/3/sq", _sq((0.0, 0.0, 0.0)))
    T = _down(0.0, 0.0, -0.03)
    assert scene.check(T, 0.06).in_collision
    far = np.eye(4)
    far[:3, 3] = (0.5, 0.0, 0.0)
    scene.move("obj/3/sq", far)
    rep = scene.check(T, 0.06, clearance=True)
    assert not rep.in_collision
    # nearest point of the moved cylinder (radius 0.02 at x = 0.5) to the padded palm (half 0.049)
    assert rep.min_clearance == pytest.approx(0.5 - 0.02 - (0.092 / 2 + G.padding), abs=3e-3)
    scene.remove("obj/3/sq")
    assert scene.names == []
    with pytest.raises(InvalidInputError):
        scene.move("obj/3/sq", far)


def test_cloud_voxels_and_sq_coverage():
    scene = PlanningScene(G, standoff=0.0)
    sq = _sq((0.0, 0.0, 0.03))
    pts = sq.sample_surface(500)
    extra = np.array([[0.045, 0.0, 0.05]])  # a point the SQ does not explain
    n_all = scene.add_cloud("all", np.vstack([pts, extra]), 0.01)
    n_excess = scene.add_cloud("excess", np.vstack([pts, extra]), 0.01, covered_by=sq)
    assert n_all > 20 and 1 <= n_excess <= 3
    assert scene.add_cloud("none", np.zeros((0, 3))) == 0 and "none" not in scene.names
    scene.remove("all")
    # a finger at x = 0.045 meets the excess voxel
    rep = scene.check(_down(0.0, 0.0, 0.05), 0.075)
    assert rep.in_collision and {b for _, b in rep.contacts} == {"excess"}


def test_lift_ignores_attached_object_but_not_neighbours():
    # a grasp tilted 30 deg about x: its body leans towards -y; lifting it straight up sweeps
    # the body through a small obstacle that the approach (along the body axis) never meets
    tilt = np.radians(30)
    R = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    T = _down(0.0, 0.0, 0.045)
    T[:3, :3] = R @ T[:3, :3]
    T_obs = np.eye(4)
    T_obs[:3, 3] = (0.0, 0.0, 0.20)
    scenes = {}
    for lift in (0.0, 0.1):
        sc = PlanningScene(G, standoff=0.1, lift=lift, lift_samples=4)
        sc.add_superquadric("obj/1/sq", _sq((0.0, 0.0, 0.03)))
        sc.add_box("obstacle", np.array([0.02, 0.02, 0.02]), T_obs)
        scenes[lift] = sc
    assert not scenes[0.0].check(T, 0.05, touch="obj/1/").in_collision
    lifted = scenes[0.1].check(T, 0.05, width=0.04, touch="obj/1/", attached="obj/1/")
    assert lifted.in_collision and {b for _, b in lifted.contacts} == {"obstacle"}
    # without 'attached' the lifted fingers would also meet the held object itself
    scenes[0.1].remove("obstacle")
    assert (
        not scenes[0.1].check(T, 0.05, width=0.04, touch="obj/1/", attached="obj/1/").in_collision
    )


def test_bad_inputs():
    scene = PlanningScene(G)
    with pytest.raises(InvalidInputError, match="openings"):
        scene.check(np.eye(4), 0.2)
    with pytest.raises(InvalidInputError, match="gripper"):
        scene.add_box("gripper/x", np.ones(3), np.eye(4))
