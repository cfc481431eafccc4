"""rest_on_support: SQs seen only from above are completed down to what they rest on."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.grasping.scene_assembly import scene_objects_from_fits
from rgbsq.grasping.support import SupportConfig, rest_on_support, stretched_down
from rgbsq.sq import Superquadric

CAMERA_ABOVE = np.array([0.0, 0.0, 0.70])
FLOOR_Z = 0.0


def _cylinder(x: float, radius: float, z_bottom: float, z_top: float) -> Superquadric:
    half = 0.5 * (z_top - z_bottom)
    return Superquadric([radius, radius, half], [0.1, 1.0], np.eye(3), [x, 0.0, z_bottom + half])


def _top_cloud(sq: Superquadric, z_top: float) -> np.ndarray:
    """Measured points: the SQ's top face only (what a camera right above sees)."""
    pts = sq.sample_surface(3000)
    return pts[pts[:, 2] > z_top - 0.002]


def _bottom(sq: Superquadric) -> float:
    return float(sq.sample_surface(2000)[:, 2].min())


def test_floating_disc_over_the_floor_is_stretched_to_the_floor_with_its_top_kept():
    can = _cylinder(0.05, 0.03, 0.0, 0.08)
    disc = _cylinder(0.05, 0.03, 0.07, 0.08)  # what a fit to the top face alone gives
    (out,) = rest_on_support([(1, disc, _top_cloud(can, 0.08))], FLOOR_Z, CAMERA_ABOVE)
    assert out.added == pytest.approx(0.07, abs=2e-3)
    assert out.observed_above_z == pytest.approx(_bottom(disc), abs=1e-9)
    assert _bottom(out.sq) == pytest.approx(0.0, abs=2e-3)
    assert out.sq.sample_surface(2000)[:, 2].max() == pytest.approx(0.08, abs=1e-3)
    np.testing.assert_allclose(out.sq.scales, can.scales, atol=2e-3)
    np.testing.assert_allclose(out.sq.translation, can.translation, atol=2e-3)


def test_an_object_underneath_is_the_support():
    box = Superquadric([0.06, 0.06, 0.02], [0.1, 0.1], np.eye(3), [0.05, 0.0, 0.02])
    lid = _cylinder(0.05, 0.03, 0.070, 0.075)  # the lid's own fit: 5 mm thick
    box_cloud = box.sample_surface(3000)
    box_cloud = box_cloud[box_cloud[:, 2] > 0.039]
    fits = [(1, lid, _top_cloud(lid, 0.075)), (2, box, box_cloud)]
    out_lid, out_box = rest_on_support(fits, FLOOR_Z, CAMERA_ABOVE)
    assert out_lid.support_z == pytest.approx(0.04, abs=2e-3)
    assert _bottom(out_lid.sq) == pytest.approx(0.04, abs=2e-3)
    assert out_box.added == 0.0 and out_box.sq is box  # resting on the floor already


def test_a_stretch_the_camera_sees_through_is_refused():
    camera_aside = np.array([-0.5, 0.0, 0.5])  # oblique view: the side would hide what is behind
    disc = _cylinder(0.15, 0.03, 0.07, 0.08)
    cloud = _top_cloud(disc, 0.08)
    xs, ys = np.meshgrid(np.arange(0.182, 0.24, 0.001), np.arange(-0.03, 0.03, 0.001))
    behind = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.01)])
    alone = rest_on_support([(1, disc, cloud)], FLOOR_Z, camera_aside)[0]
    assert alone.added > 0.05  # nothing measured behind it: the stretch is hidden
    seen_behind = rest_on_support(
        [(1, disc, cloud), (2, _flat(behind), behind)], FLOOR_Z, camera_aside
    )[0]
    assert seen_behind.added < alone.added


def _flat(points: np.ndarray) -> Superquadric:
    """A thin SQ lying on the floor under ``points`` (not under the disc's footprint)."""
    c = points.mean(axis=0)
    half = 0.5 * np.ptp(points, axis=0) + 0.001
    return Superquadric([half[0], half[1], 0.005], [0.5, 0.5], np.eye(3), [c[0], c[1], 0.005])


def test_tilted_or_touching_down_sqs_are_left_alone():
    tilted_R = np.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(0.8), -np.sin(0.8)], [0.0, np.sin(0.8), np.cos(0.8)]]
    )
    tilted = Superquadric([0.03, 0.03, 0.01], [0.1, 1.0], tilted_R, [0.05, 0.0, 0.07])
    resting = _cylinder(-0.05, 0.03, 0.004, 0.06)  # 4 mm gap < min_gap
    fits = [(1, tilted, tilted.sample_surface(500)), (2, resting, _top_cloud(resting, 0.06))]
    for out, (_i, sq, _c) in zip(rest_on_support(fits, FLOOR_Z, CAMERA_ABOVE), fits, strict=True):
        assert out.added == 0.0 and out.sq is sq and out.observed_above_z == -np.inf


def test_stretched_down_keeps_the_top_for_either_axis_sign():
    flipped = Superquadric(
        [0.03, 0.03, 0.01], [0.1, 1.0], np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.07]
    )
    out = stretched_down(flipped, 2, 0.05)
    z = out.sample_surface(2000)[:, 2]
    assert z.max() == pytest.approx(0.08, abs=1e-3)
    assert z.min() == pytest.approx(0.01, abs=1e-3)


def test_scene_assembly_does_not_score_the_added_part():
    can = _cylinder(0.05, 0.03, 0.0, 0.08)
    disc = _cylinder(0.05, 0.03, 0.07, 0.08)
    cloud = _top_cloud(can, 0.08)
    (plain,) = scene_objects_from_fits([(1, disc, cloud)], camera_position=CAMERA_ABOVE)
    (done,) = scene_objects_from_fits(
        [(1, disc, cloud)], camera_position=CAMERA_ABOVE, floor_z=FLOOR_Z
    )
    assert plain.sq is disc
    assert _bottom(done.sq) == pytest.approx(0.0, abs=2e-3)
    assert done.quality.points[:, 2].min() >= _bottom(disc) - 1e-9
    # the added side, never observed, would otherwise score as a bad fit: its samples are far
    # from every measured point
    assert np.mean(done.quality.scores) > 0.5


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _top(sq: Superquadric) -> float:
    return float(sq.sample_surface(2000)[:, 2].max())


def test_a_box_sunk_into_the_floor_is_trimmed_to_it_with_its_top_kept():
    box = Superquadric([0.04, 0.03, 0.03], [0.1, 0.1], np.eye(3), [0.05, 0.0, 0.015])
    (out,) = rest_on_support([(1, box, _top_cloud(box, 0.045))], FLOOR_Z, CAMERA_ABOVE)
    assert out.added == pytest.approx(-0.015, abs=2e-3)
    assert _bottom(out.sq) == pytest.approx(0.0, abs=1e-3)
    assert _top(out.sq) == pytest.approx(_top(box), abs=1e-3)
    np.testing.assert_allclose(out.sq.scales[:2], box.scales[:2])
    assert out.observed_above_z == -np.inf and out.support_z == FLOOR_Z


@pytest.mark.parametrize("turn", [0.0, 0.6, np.pi / 4])
def test_a_lying_spindle_sunk_into_the_floor_is_turned_about_its_axis_and_trimmed(turn):
    # axis of revolution (SQ z) along world x, then turned about it: no SQ axis is vertical
    # for turn = pi / 4, but the round cross-section makes any turn the same solid
    R_lying = _rot_x(turn) @ np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    spindle = Superquadric([0.03, 0.03, 0.08], [0.8, 1.0], R_lying, [0.0, 0.0, 0.018])
    (out,) = rest_on_support([(1, spindle, _top_cloud(spindle, 0.048))], FLOOR_Z, CAMERA_ABOVE)
    assert _bottom(spindle) < -0.01
    assert _bottom(out.sq) == pytest.approx(0.0, abs=1e-3)
    assert _top(out.sq) == pytest.approx(_top(spindle), abs=1e-3)
    assert out.sq.scales[2] == pytest.approx(0.08)  # its length is untouched
    np.testing.assert_allclose(np.abs(out.sq.rotation[:, 2]), [1.0, 0.0, 0.0], atol=1e-9)


def test_slight_deep_or_unaligned_sinks_are_left_alone():
    slight = Superquadric([0.04, 0.03, 0.03], [0.1, 0.1], np.eye(3), [0.05, 0.0, 0.027])
    deep = Superquadric([0.04, 0.03, 0.03], [0.1, 0.1], np.eye(3), [0.05, 0.0, -0.005])
    # a box (no round cross-section) tilted 45 deg about x: no axis near vertical
    tilted = Superquadric([0.04, 0.03, 0.02], [0.1, 0.1], _rot_x(np.pi / 4), [0.2, 0.0, 0.02])
    fits = [(k, sq, _top_cloud(sq, _top(sq))) for k, sq in enumerate((slight, deep, tilted))]
    assert _bottom(tilted) < -0.01 and _bottom(slight) < 0.0
    for out, (_k, sq, _c) in zip(rest_on_support(fits, FLOOR_Z, CAMERA_ABOVE), fits, strict=True):
        assert out.added == 0.0 and out.sq is sq


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_tilt_deg": 90.0},
        {"min_gap": -0.01},
        {"fractions": ()},
        {"fractions": (1.5,)},
        {"n_samples": 10},
        {"ray_radius": 0.0},
        {"min_sink": -0.001},
        {"max_trim_share": 1.0},
    ],
)
def test_config_rejects_out_of_range_values(kwargs):
    with pytest.raises(ConfigError):
        SupportConfig(**kwargs)
