"""Attributing a grasp to the true object it went for (pick logs name objects in simulation)."""

import numpy as np
import pytest

from rgbsq.cell.attribution import object_at_grasp, target_object_name
from rgbsq.sq import Superquadric


def _truth(name, iid, scales, shapes, centre, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    sq = Superquadric(scales, shapes, R, centre)
    return {"instance_id": iid, "object_name": name, **sq.to_dict()}


# a lying bottle 0.16 m long beside a ball whose centre is nearer the bottle's neck
BOTTLE = _truth("builtin/bottle", 4, [0.08, 0.03, 0.03], [0.3, 1.0], [0.40, -0.28, 0.03])
BALL = _truth("builtin/ball", 9, [0.03, 0.03, 0.03], [1.0, 1.0], [0.47, -0.35, 0.03])


def test_a_grasp_inside_an_object_is_that_object():
    hit = object_at_grasp([0.40, -0.28, 0.035], [BOTTLE, BALL])
    assert hit == {"instance_id": 4, "object_name": "builtin/bottle", "distance_m": 0.0}
    assert object_at_grasp([0.47, -0.35, 0.03], [BOTTLE, BALL])["object_name"] == "builtin/ball"


def test_the_nearest_surface_decides_not_the_nearest_centre():
    neck = [0.475, -0.28, 0.03]  # 75 mm from the bottle's centre, 70 mm from the ball's
    assert np.linalg.norm(np.subtract(neck, BALL["translation"])) < np.linalg.norm(
        np.subtract(neck, BOTTLE["translation"])
    )
    assert object_at_grasp(neck, [BALL, BOTTLE])["object_name"] == "builtin/bottle"


def test_a_grasp_far_from_every_object_is_attributed_to_none():
    assert object_at_grasp([0.40, -0.28, 0.25], [BOTTLE, BALL]) is None  # 19 cm above
    assert object_at_grasp([0.40, -0.28, 0.25], [BOTTLE], max_distance_m=0.5) is not None
    assert object_at_grasp([0.40, -0.28, 0.03], []) is None
    assert object_at_grasp([np.nan, 0.0, 0.0], [BOTTLE]) is None


def test_distance_is_to_the_surface_in_metres():
    beside = [0.40, -0.28 + 0.03 + 0.01, 0.03]  # 1 cm outside the bottle's side
    assert object_at_grasp(beside, [BOTTLE])["distance_m"] == pytest.approx(0.01, abs=1e-6)


def test_the_name_is_read_back_from_a_pick_records_extra():
    extra = {"target_object": object_at_grasp([0.40, -0.28, 0.035], [BOTTLE, BALL])}
    assert target_object_name(extra) == "builtin/bottle"
    assert target_object_name({"target_object": None}) is None
    assert target_object_name({}) is None
