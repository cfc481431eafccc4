"""absorb_parts: instances cut from one object are joined; neighbours stay apart."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.grasping.parts import absorb_parts, joined_counts, share_inside
from rgbsq.sq import Superquadric


def _box(centre, half) -> Superquadric:
    return Superquadric(half, [0.1, 0.1], np.eye(3), centre)


def _face_points(sq: Superquadric, n: int = 800) -> np.ndarray:
    return sq.sample_surface(n)


def test_a_side_wall_cut_off_a_channel_joins_the_body():
    body = _box([0.0, 0.0, 0.03], [0.03, 0.02, 0.03])  # the channel's SQ (its bounding shape)
    wall = _box([0.0, 0.018, 0.03], [0.03, 0.002, 0.03])  # its side wall, cut off by a crease
    body_cloud = _face_points(body)[_face_points(body)[:, 1] < 0.015]
    wall_cloud = _face_points(wall)
    neighbour = _box([0.0, 0.08, 0.03], [0.03, 0.02, 0.03])
    fits = [(1, wall, wall_cloud), (2, body, body_cloud), (3, neighbour, _face_points(neighbour))]
    joined, absorbed = absorb_parts(fits)
    assert absorbed == {1: 2}
    assert [i for i, _sq, _c in joined] == [2, 3]
    host = next(f for f in joined if f[0] == 2)
    assert host[1] is body and len(host[2]) == len(body_cloud) + len(wall_cloud)


def test_touching_neighbours_are_not_parts_of_each_other():
    a = _box([0.0, 0.0, 0.03], [0.03, 0.02, 0.03])
    b = _box([0.0, 0.041, 0.02], [0.02, 0.02, 0.02])  # 1 mm gap, smaller
    joined, absorbed = absorb_parts([(1, a, _face_points(a)), (2, b, _face_points(b))])
    assert absorbed == {} and len(joined) == 2
    assert 0.0 < share_inside(a, _face_points(b), 0.004) < 0.6


def test_parts_of_parts_end_in_the_outermost_host():
    outer = _box([0.0, 0.0, 0.04], [0.05, 0.05, 0.04])
    middle = _box([0.0, 0.0, 0.04], [0.03, 0.03, 0.03])
    inner = _box([0.0, 0.0, 0.04], [0.01, 0.01, 0.01])
    fits = [
        (1, inner, _face_points(inner)),
        (2, middle, _face_points(middle)),
        (3, outer, _face_points(outer)),
    ]
    joined, absorbed = absorb_parts(fits)
    assert absorbed == {1: 3, 2: 3} and [f[0] for f in joined] == [3]


def _u_on_its_side():
    """A U-channel lying on its side near a wall, as the masks cut it: the plate fitted over
    the U of its top faces (55 x 31 mm, 6 mm thick, top at 41 mm) with their points, and the
    outer face of its base seen at an angle: a vertical sheet 11 mm off the plate's centre,
    from 16 mm up to the plate's top (larger in SQ volume than the plate)."""
    rng = np.random.default_rng(4)
    plate = _box([0.0, 0.0, 0.038], [0.0275, 0.0155, 0.003])
    tops = np.column_stack(
        [rng.uniform(-0.027, 0.027, 600), rng.uniform(-0.015, 0.015, 600), np.full(600, 0.041)]
    )
    face = np.column_stack(
        [rng.uniform(-0.027, 0.027, 300), np.full(300, -0.011), rng.uniform(0.016, 0.0405, 300)]
    )
    sheet = _box([0.0, -0.011, 0.025], [0.03, 0.005, 0.0155])
    return plate, tops, sheet, face


def test_a_face_hanging_from_a_plate_s_edge_joins_the_plate():
    from rgbsq.grasping.parts import hanging_share

    plate, tops, sheet, face = _u_on_its_side()
    assert sheet.volume() > plate.volume()
    assert hanging_share(plate, face) > 0.95
    assert hanging_share(sheet, tops) == 0.0  # the plate's points do not hang from the sheet
    joined, absorbed = absorb_parts([(1, plate, tops), (2, sheet, face)])
    assert absorbed == {2: 1} and joined[0][1] is plate and len(joined[0][2]) == 900


def test_an_object_tucked_under_a_plate_or_beside_it_does_not_hang_from_it():
    from rgbsq.grasping.parts import hanging_share

    plate, tops, _sheet, face = _u_on_its_side()
    # the same face ending at the plate's bottom (35 mm): a box under the plate's edge
    tucked = face.copy()
    tucked[:, 2] = np.interp(tucked[:, 2], [0.016, 0.0405], [0.010, 0.035])
    assert hanging_share(plate, tucked) == 0.0
    # reaching the plate's top but beside its footprint: a neighbour
    beside = face + np.array([0.0, -0.01, 0.0])
    assert hanging_share(plate, beside) < 0.05
    box_under = _box([0.0, -0.011, 0.02], [0.03, 0.005, 0.01])
    _joined, absorbed = absorb_parts([(1, plate, tops), (2, box_under, tucked)])
    assert absorbed == {}
    assert hanging_share(plate, np.full((3, 3), np.nan)) == 0.0


def test_joined_counts_add_the_parts_to_their_hosts():
    counts = {1: (100, 400), 2: (50, 60), 3: (10, 20)}
    assert joined_counts(counts, {2: 1}) == {1: (150, 460), 3: (10, 20)}


def test_bad_thresholds_are_refused():
    with pytest.raises(ValueError):
        absorb_parts([], min_share=0.0)
    with pytest.raises(ValueError):
        absorb_parts([], inside_tol=-1.0)


def test_planning_inputs_join_complete_and_pick_targets_like_the_node():
    from rgbsq.grasping.scene_assembly import planning_inputs

    body = _box([0.0, 0.0, 0.03], [0.03, 0.02, 0.03])
    wall = _box([0.0, 0.018, 0.03], [0.03, 0.002, 0.03])
    disc = Superquadric([0.03, 0.03, 0.005], [0.1, 1.0], np.eye(3), [0.2, 0.0, 0.075])
    top = disc.sample_surface(2000)
    fits = [
        (1, wall, _face_points(wall)),
        (2, body, _face_points(body)[_face_points(body)[:, 1] < 0.015]),
        (3, disc, top[top[:, 2] > 0.078]),
    ]
    # the wall's pixels count for the body; the disc is too thinly measured to be a target
    counts = {1: (800, 900), 2: (100, 900), 3: (10, 1000)}
    scene = planning_inputs(fits, counts, np.array([0.1, 0.0, 0.7]), floor_z=0.0)
    assert scene.absorbed == {1: 2}
    assert [o.instance_id for o in scene.objects] == [2, 3]
    assert scene.targets == [2]  # (100 + 800) / (900 + 900) >= 0.3; the disc 10 / 1000 is not
    disc_done = scene.objects[1].sq
    assert disc_done.sample_surface(2000)[:, 2].min() == pytest.approx(0.0, abs=2e-3)
    plain = planning_inputs(fits, None, np.array([0.1, 0.0, 0.7]), None, join_parts=False)
    assert plain.absorbed == {} and plain.targets == [1, 2, 3]
    assert plain.objects[2].sq is disc


def _ring(z, r_in, r_out, n=600, seed=0):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(r_in**2, r_out**2, n))
    a = rng.uniform(0, 2 * np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], 1)


def test_the_inside_of_an_upright_cup_seen_through_its_rim_joins_the_rim():
    from rgbsq.grasping.parts import seen_through_share
    from rgbsq.grasping.scene_assembly import planning_inputs

    camera = np.array([0.0, 0.0, 0.7])
    # an open cup 31 mm in radius, 80 mm tall: its rim seen as a floating disc, its inner
    # floor (radius 25 mm, 12 mm up) through the opening
    rim = Superquadric([0.031, 0.031, 0.003], [0.1, 1.0], np.eye(3), [0.0, 0.0, 0.077])
    rim_cloud = _ring(0.080, 0.026, 0.031)
    inner = Superquadric([0.02, 0.02, 0.003], [0.1, 1.0], np.eye(3), [0.0, 0.0, 0.009])
    inner_cloud = _ring(0.012, 0.0, 0.02, seed=1)
    # two boxes stacked beside it: the lower one is seen around the upper one, not through it
    lower = _box([0.15, 0.0, 0.02], [0.03, 0.03, 0.02])
    upper = _box([0.15, 0.0, 0.05], [0.02, 0.02, 0.01])
    top = lower.sample_surface(3000)
    lower_cloud = top[
        (top[:, 2] > 0.039) & ((np.abs(top[:, 0] - 0.15) > 0.021) | (np.abs(top[:, 1]) > 0.021))
    ]
    fits = [
        (1, rim, rim_cloud),
        (2, inner, inner_cloud),
        (3, lower, lower_cloud),
        (4, upper, _face_points(upper)),
    ]
    assert seen_through_share(rim, inner_cloud, camera) > 0.9
    assert seen_through_share(upper, lower_cloud, camera) < 0.1
    assert seen_through_share(inner, rim_cloud, camera) == 0.0  # the rim is above the inside
    joined, absorbed = absorb_parts(fits, camera_position=camera)
    assert absorbed == {2: 1} and [f[0] for f in joined] == [1, 3, 4]
    assert len(joined[0][2]) == len(rim_cloud) + len(inner_cloud)
    assert absorb_parts(fits)[1] == {}  # without the camera only parts inside an SQ join
    # the joined rim is then completed down to the floor: a whole cup to grasp
    scene = planning_inputs(fits, None, camera, floor_z=0.0)
    assert scene.absorbed == {2: 1}
    cup = next(o for o in scene.objects if o.instance_id == 1).sq
    assert cup.sample_surface(2000)[:, 2].min() == pytest.approx(0.0, abs=3e-3)


def test_two_instances_seen_through_each_other_join_once():
    """Clouds that contradict their SQs can make each instance a part of the other: the cycle
    is cut, one joins the other, and the joining ends."""
    camera = np.array([0.0, 0.0, 0.7])
    a = Superquadric([0.03, 0.03, 0.005], [0.1, 1.0], np.eye(3), [0.0, 0.0, 0.10])
    b = Superquadric([0.03, 0.03, 0.005], [0.1, 1.0], np.eye(3), [0.0, 0.0, 0.0])
    a_cloud = _ring(-0.05, 0.0, 0.02)  # below b, seen through it
    b_cloud = _ring(0.05, 0.0, 0.02, seed=1)  # below a, seen through it
    joined, absorbed = absorb_parts([(1, a, a_cloud), (2, b, b_cloud)], camera_position=camera)
    assert len(absorbed) == 1 and len(joined) == 1
    assert len(joined[0][2]) == len(a_cloud) + len(b_cloud)
