"""Tests of the optimisation fitter and refinement tools (fitting.optim_fitter, fitting.refine)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rgbsq.errors import InvalidInputError
from rgbsq.fitting.optim_fitter import data_costs, fit_superquadric
from rgbsq.fitting.refine import icp_refine, quality_per_point, refine_superquadric, region_quality
from rgbsq.metrics import sq_errors
from rgbsq.sq import Superquadric

R_GT = Rotation.from_euler("xyz", [0.25, -0.15, 0.4]).as_matrix()


def _gt(scales=(0.05, 0.03, 0.02), shapes=(0.3, 0.6)) -> Superquadric:
    # in the camera frame (camera at the origin looking along +z), 0.6 m ahead
    return Superquadric(scales, shapes, R_GT, [0.02, -0.03, 0.6])


def _partial(sq: Superquadric, noise: float, seed: int = 0, n: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dense = sq.sample_surface(8000)
    vis = dense[np.einsum("ij,ij->i", sq.normals(dense), -dense) > 0]
    vis = vis[rng.choice(len(vis), n, replace=len(vis) < n)]
    return vis + rng.normal(0.0, noise, vis.shape)


def test_complete_cloud_refits_nearly_exactly() -> None:
    gt = _gt()
    fit = fit_superquadric(gt.sample_surface(2000), partial=False)
    e = sq_errors(fit.superquadric, gt)
    assert e.mte_mm < 0.5 and e.mre_deg < 2.0 and e.mcd_mm2 < 2.5
    assert fit.residual < 2e-4 and fit.n_points == 2000 and fit.iterations > 0


@pytest.mark.parametrize(
    ("scales", "shapes"), [((0.05, 0.03, 0.02), (0.3, 0.6)), ((0.06, 0.02, 0.02), (1.0, 0.3))]
)
def test_partial_noisy_top_view_within_tolerance(scales, shapes) -> None:
    gt = _gt(scales, shapes)
    cloud = _partial(gt, noise=0.001)
    fit = fit_superquadric(cloud, partial=True)
    e = sq_errors(fit.superquadric, gt)
    assert e.mte_mm < 4.0 and e.mre_deg < 6.0 and e.mcd_mm2 < 10.0
    # the partial-aware objective must beat ignoring the view
    naive = fit_superquadric(cloud, partial=False)
    assert e.mcd_mm2 <= sq_errors(naive.superquadric, gt).mcd_mm2 + 1.0


def test_fitter_rejects_bad_input() -> None:
    with pytest.raises(InvalidInputError):
        fit_superquadric(np.zeros((5, 3)))
    with pytest.raises(InvalidInputError):
        fit_superquadric(np.full((100, 3), np.nan))


def test_icp_and_refine_improve_a_perturbed_fit() -> None:
    gt = _gt()
    cloud = _partial(gt, noise=0.001, seed=3)
    rz = Rotation.from_euler("z", 8, degrees=True).as_matrix()
    pert = gt.replace(
        rotation=gt.rotation @ rz, translation=gt.translation + np.array([0.004, -0.003, 0.003])
    )
    e0 = sq_errors(pert, gt)
    icp = icp_refine(pert, cloud)
    e1 = sq_errors(icp.superquadric, gt)
    assert e1.mte_mm < 0.5 * e0.mte_mm and e1.mre_deg < 0.5 * e0.mre_deg
    assert np.allclose(icp.superquadric.scales, pert.scales) and icp.fitness > 0.9
    bad = pert.replace(scales=[0.04, 0.035, 0.03], shapes=[0.8, 0.9])
    ref = refine_superquadric(bad, cloud)
    e2 = sq_errors(ref.superquadric, gt)
    assert e2.mcd_mm2 < 0.2 * sq_errors(bad, gt).mcd_mm2 and e2.mte_mm < 2.0


def test_quality_per_point_and_regions() -> None:
    gt = _gt()
    cloud = _partial(gt, noise=0.0005)
    pts, q = quality_per_point(gt, cloud)
    assert pts.shape == (2000, 3) and np.all((q > 0) & (q <= 1))
    facing = np.einsum("ij,ij->i", gt.normals(pts), -pts) > 0.2
    assert q[facing].mean() > 0.8 and q[~facing].mean() < q[facing].mean()
    shifted = gt.replace(translation=gt.translation + np.array([0.0, 0.0, 0.01]))
    assert quality_per_point(shifted, cloud)[1].mean() < q.mean()
    rq = region_quality(pts, q, n_regions=12)
    assert rq.mean_quality.shape == (12,) and rq.sizes.sum() == 2000
    assert rq.mean_quality.max() > 0.8 and rq.mean_quality.min() < 0.3
    assert np.array_equal(rq.region_of(rq.centres), np.arange(12))


def _resting_box_seen_from_above():
    """A 10 x 8 x 3 cm box lying on a floor 0.6 m below the camera (camera frame: +z down)."""
    gt = Superquadric((0.05, 0.04, 0.015), (0.2, 0.2), np.eye(3), [0.01, -0.02, 0.585])
    floor = np.array([0.0, 0.0, -1.0, 0.6])  # height above the floor: 0.6 - z
    return gt, _partial(gt, noise=0.0005), floor


def _sink_below(sq: Superquadric, floor: np.ndarray) -> float:
    """How far [m] the SQ's surface reaches below the floor plane."""
    return float(max(0.0, -(sq.sample_surface(3000) @ floor[:3] + floor[3]).min()))


def test_the_floor_term_keeps_a_too_thick_start_out_of_the_floor() -> None:
    # a start 8 cm thick with the box's top face where it was seen: 5 cm of it below the floor.
    # Nothing in a view from above contradicts the thickness, so without the floor it stays
    gt, cloud, floor = _resting_box_seen_from_above()
    thick = gt.replace(scales=np.array([0.05, 0.04, 0.04]), translation=np.r_[0.01, -0.02, 0.61])
    free = fit_superquadric(cloud, init=thick, prior_weight=0.002).superquadric
    held = fit_superquadric(cloud, init=thick, prior_weight=0.002, floor=floor).superquadric
    assert _sink_below(free, floor) > 0.02  # the case the floor term exists for
    assert _sink_below(held, floor) < 0.004  # the 2 mm of slack plus the grid's reach
    e_free, e_held = sq_errors(free, gt), sq_errors(held, gt)
    assert e_held.mte_mm < 5.0 and e_held.mte_mm < 0.3 * e_free.mte_mm
    assert e_held.mcd_mm2 < 0.3 * e_free.mcd_mm2
    # the plane's scale does not matter: it is normalised
    same = fit_superquadric(cloud, init=thick, prior_weight=0.002, floor=3.0 * floor)
    assert same.superquadric.allclose(held, atol=1e-6)


def test_a_floor_under_the_object_leaves_a_good_fit_alone() -> None:
    gt, cloud, floor = _resting_box_seen_from_above()
    plain = fit_superquadric(cloud, init=gt, prior_weight=0.002).superquadric
    held = fit_superquadric(cloud, init=gt, prior_weight=0.002, floor=floor).superquadric
    assert sq_errors(plain, gt).mte_mm < 1.5
    assert sq_errors(held, plain).mte_mm < 0.5 and sq_errors(held, plain).mre_deg < 1.0


@pytest.mark.parametrize(
    "bad", [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, np.nan], "floor"]
)
def test_a_malformed_floor_plane_is_refused(bad) -> None:
    gt, cloud, _floor = _resting_box_seen_from_above()
    with pytest.raises(InvalidInputError, match="floor plane"):
        fit_superquadric(cloud, init=gt, floor=bad)


def test_data_costs_are_what_the_fit_lowers_and_rank_a_displaced_sq_dearer() -> None:
    gt, cloud, floor = _resting_box_seen_from_above()
    kw = {"prior_weight": 0.002, "floor": floor}
    fit = fit_superquadric(cloud, init=gt, **kw).superquadric
    # the fit starts at the truth, where the prior is 0, and only accepts lower costs
    c_fit, c_gt = data_costs(cloud, [fit, gt], **kw)
    assert c_fit <= c_gt + 1e-12
    # search keywords are accepted and change nothing: a fit's own keywords can be passed
    same = data_costs(cloud, [fit, gt], init=gt, inits=[gt], n_polish=6, max_nfev=3, **kw)
    assert np.array_equal(same, [c_fit, c_gt])
    # the seen top face 1 cm off costs more; so does a box reaching 5 cm into the floor, and
    # that only with the floor: from above nothing else tells how thick the box is
    shifted = gt.replace(translation=gt.translation + np.array([0.0, 0.0, 0.01]))
    thick = gt.replace(scales=np.array([0.05, 0.04, 0.04]), translation=np.r_[0.01, -0.02, 0.61])
    c_shift, c_thick = data_costs(cloud, [shifted, thick], **kw)
    assert c_shift > 2.0 * c_gt and c_thick > 2.0 * c_gt
    c_gt_free, c_thick_free = data_costs(cloud, [gt, thick], prior_weight=0.002)
    assert c_gt_free == pytest.approx(c_gt, rel=1e-9)  # the truth does not touch the floor
    assert c_thick_free < 0.5 * c_thick
    assert data_costs(cloud, []).shape == (0,)
    with pytest.raises(InvalidInputError):
        data_costs(np.zeros((5, 3)), [gt])
