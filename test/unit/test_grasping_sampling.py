"""SQ grasp sampling, the quality gate and the ranking rule (no collision, no IK)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.grasping import GraspPlannerConfig, SurfaceQuality
from rgbsq.grasping.quality_gate import RegionQuality, gate
from rgbsq.grasping.ranking import flagged_last, places_in_group, rank
from rgbsq.grasping.sampling import chord_lengths, sample_sq_grasps
from rgbsq.sq import Superquadric

CFG = GraspPlannerConfig()


def _sq(scales, shapes, R=None, t=(0.5, 0.0, 0.05)) -> Superquadric:
    return Superquadric(
        np.array(scales), np.array(shapes), np.eye(3) if R is None else R, np.array(t)
    )


@pytest.mark.parametrize(
    "scales, shapes",
    [
        ((0.03, 0.02, 0.05), (0.2, 0.2)),
        ((0.025, 0.025, 0.06), (0.2, 1.0)),
        ((0.03, 0.03, 0.03), (1.0, 1.0)),
    ],
)
def test_candidates_are_valid_frames_within_stroke(scales, shapes):
    sq = _sq(scales, shapes)
    cs = sample_sq_grasps(sq, 7, CFG)
    assert len(cs) > 0
    R = cs.T_world_tcp[:, :3, :3]
    assert np.allclose(np.einsum("kji,kjl->kil", R, R), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.all(cs.width + CFG.min_opening_margin <= CFG.gripper.stroke + 1e-12)
    assert np.all(cs.opening <= CFG.gripper.stroke + 1e-12)
    assert np.all(cs.opening >= cs.width)
    # contacts lie on the SQ surface, along the TCP x axis, one width apart
    c = cs.contacts.reshape(-1, 3)
    assert np.abs(sq.implicit(c)).max() < 1e-3
    d = cs.contacts[:, 0] - cs.contacts[:, 1]
    assert np.allclose(np.linalg.norm(d, axis=1), cs.width, atol=1e-6)
    assert np.allclose(
        np.abs(np.einsum("ki,ki->k", d / cs.width[:, None], R[:, :, 0])), 1.0, atol=1e-6
    )
    # top-down score: minus the approach's world z
    assert np.allclose(cs.top_down, -R[:, 2, 2])
    assert cs.top_down.min() >= math.cos(math.radians(CFG.max_tilt_deg)) - 1e-9
    assert np.all(cs.instance_id == 7)


def test_box_widths_and_slides():
    sq = _sq((0.06, 0.02, 0.025), (0.1, 0.1))  # long box lying along world x
    cs = sample_sq_grasps(sq, 1, CFG)
    top = cs.top_down > 0.999
    # straight-down grasps close across y (width 2 a2) and slide along the long x axis
    assert np.allclose(cs.width[top], 0.04, atol=1e-3)
    xs = np.unique(np.round(cs.T_world_tcp[top, 0, 3] - 0.5, 4))
    assert len(xs) >= 5 and xs.max() > 0.04 and xs.min() < -0.04
    # closing along x would be 0.12 m: never produced
    assert cs.width.max() < 0.075


def test_cylinder_turns_about_its_axis():
    sq = _sq((0.025, 0.025, 0.04), (0.2, 1.0))
    cs = sample_sq_grasps(sq, 1, CFG)
    top = cs.top_down > 0.999
    angles = np.unique(
        np.round(
            np.degrees(np.arctan2(cs.T_world_tcp[top, 1, 0], cs.T_world_tcp[top, 0, 0])) % 180, 1
        )
    )
    assert len(angles) >= 8  # π/8 steps of the closing direction about the axis
    assert np.allclose(cs.width[top], 0.05, atol=1e-3)


def test_too_wide_sq_gives_no_candidates():
    cs = sample_sq_grasps(_sq((0.06, 0.06, 0.06), (0.2, 0.2)), 1, CFG)
    assert len(cs) == 0
    assert cs.rejected["too_wide"] > 0


def test_max_tilt_limits_approaches():
    R = Rotation.from_euler("x", 40, degrees=True).as_matrix()
    sq = _sq((0.03, 0.02, 0.02), (0.2, 0.2), R)
    cs = sample_sq_grasps(sq, 1, GraspPlannerConfig(max_tilt_deg=20.0))
    assert len(cs) > 0
    assert cs.top_down.min() >= math.cos(math.radians(20.0)) - 1e-9
    assert cs.rejected["approach_limit"] > 0


def test_chord_lengths_match_closed_form():
    sq = _sq((0.03, 0.02, 0.05), (1.0, 1.0))  # ellipsoid
    o = np.array([[0.0, 0.01, 0.0], [0.0, 0.0, 0.02]])
    d = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    expect = 0.03 * np.sqrt(1 - np.array([(0.01 / 0.02) ** 2, (0.02 / 0.05) ** 2]))
    assert np.allclose(chord_lengths(sq, o, d), expect, atol=1e-6)
    assert np.isnan(chord_lengths(sq, np.array([[0.1, 0.0, 0.0]]), d[:1]))[0]


def test_quality_gate_drops_grasps_on_badly_fit_region():
    sq = _sq((0.06, 0.02, 0.025), (0.1, 0.1))
    cs = sample_sq_grasps(sq, 1, CFG)
    pts = sq.sample_surface(800)
    scores = np.where(sq.to_local(pts)[:, 0] > 0.0, 0.05, 0.9)  # the +x half is badly fit
    rq = RegionQuality.build(SurfaceQuality(pts, scores), CFG.region_size)
    ok, q = gate(rq, cs.contacts, CFG.sigma)
    x_local = sq.to_local(cs.contacts.reshape(-1, 3))[:, 0].reshape(-1, 2).max(axis=1)
    assert ok.any() and (~ok).any()
    assert np.all(x_local[ok] < CFG.region_size)  # kept grasps touch the good half only
    assert np.all(q[ok] > CFG.sigma) and np.all(q[~ok] <= CFG.sigma)
    assert np.all(~ok[x_local > CFG.region_size + 0.002])
    # without quality everything passes with NaN quality
    ok2, q2 = gate(None, cs.contacts, CFG.sigma)
    assert ok2.all() and np.isnan(q2).all()


def test_rank_top_down_first_then_com_distance():
    top_down = np.array([0.70, 0.99, 1.00, 0.995, 0.90])
    com = np.array([0.00, 0.01, 0.03, 0.02, 0.00])
    order = rank(top_down, com, tol=0.02)
    # 1.0, 0.995, 0.99 tie (within 0.02 of 1.0): closest to the COM first
    assert order.tolist() == [1, 3, 2, 4, 0]
    # without a tolerance the order is by score only
    assert rank(top_down, com, tol=0.0).tolist() == [2, 3, 1, 4, 0]
    # a tier goes before the COM inside a tie group, never across groups
    tier = np.array([0, 1, 0, 0, 1])
    assert rank(top_down, com, tol=0.02, tier=tier).tolist() == [3, 2, 1, 4, 0]
    with pytest.raises(InvalidInputError, match="tier"):
        rank(top_down, com, tol=0.02, tier=tier[:3])


def test_rank_breaks_centre_of_mass_ties_by_contact_alignment():
    # three straight-down grasps through a cube's centre: turned 10° (0.1 mm nearer the centre
    # of mass by rounding), square to the faces, and one 8 mm off the centre
    top_down = np.array([1.0, 1.0, 1.0])
    com = np.array([0.0001, 0.0003, 0.008])
    turn = np.array([10.0, 0.0, 0.0])
    assert rank(top_down, com, tol=0.02, misalignment=turn).tolist() == [0, 1, 2]
    steps = rank(top_down, com, tol=0.02, misalignment=turn, com_resolution=0.005)
    assert steps.tolist() == [1, 0, 2]  # same 5 mm step: square first; 8 mm off stays last
    with pytest.raises(InvalidInputError, match="com_resolution"):
        rank(top_down, com, tol=0.02, com_resolution=-1.0)


def test_places_in_group_order_any_subset_of_one_tie_group_as_rank_does(rng):
    n = 200
    top_down = rng.uniform(0.9, 1.0, n)
    com = rng.choice([0.0, 0.002, 0.004, 0.011], n)  # exact ties in distance too
    tier = rng.integers(0, 2, n)
    turn = rng.choice([0.0, 10.0], n)
    places = places_in_group(top_down, com, tier, turn, com_resolution=0.005)
    assert sorted(places.tolist()) == list(range(n))
    for _ in range(5):
        subset = np.sort(rng.choice(n, 60, replace=False))
        ranked = rank(top_down[subset], com[subset], 1.0, tier[subset], turn[subset], 0.005)
        assert np.all(np.diff(places[subset][ranked]) > 0)  # one group: rank = place order


def test_flagged_last_keeps_order_within_both_parts():
    assert flagged_last([True, False, True, False]) == [1, 3, 0, 2]
    assert flagged_last([False, False]) == [0, 1]
    assert flagged_last([True, True]) == [0, 1]
    assert flagged_last([]) == []


def test_config_validation():
    with pytest.raises(ConfigError, match="sigma"):
        GraspPlannerConfig(sigma=1.5)
    with pytest.raises(ConfigError, match="n_depths"):
        GraspPlannerConfig(n_depths=2.5)
    with pytest.raises(ConfigError, match="opening_margin"):
        GraspPlannerConfig(opening_margin=0.2)
