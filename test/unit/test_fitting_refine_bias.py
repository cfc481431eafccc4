"""Partial-aware refinement: no drift from the true SQ, occlusion, hypotheses, batched solver."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rgbsq.fitting import dataset_synth as ds
from rgbsq.fitting.hypotheses import (
    DIAMOND_SHAPES,
    RELABEL_SHAPE_SEEDS,
    diamond_turns,
    network_hypotheses,
    relabellings,
)
from rgbsq.fitting.optim_fitter import (
    _Occluders,
    _Problem,
    euclidean_residual,
    fit_superquadric,
)
from rgbsq.fitting.preprocess import farthest_point_sample
from rgbsq.metrics import sq_errors
from rgbsq.sq import Superquadric
from rgbsq.sq.implicit import gradient_direction, radial_distance

# (scales [m], shapes): box, cylinder, ellipsoid, thin plate, general SQ
OBJECTS = [
    ((0.05, 0.03, 0.02), (0.2, 0.25)),
    ((0.025, 0.025, 0.06), (0.2, 1.0)),
    ((0.06, 0.035, 0.025), (1.0, 1.0)),
    ((0.07, 0.012, 0.05), (0.25, 0.3)),
    ((0.04, 0.03, 0.05), (1.4, 0.6)),
]


def _render(objects: list[ds.SceneObject], seed: int = 0):
    """Ray-cast camera-frame clouds (pixel sampled, like a depth camera) and true SQs."""
    T_wc = ds.view_poses(np.random.default_rng(seed), 2)[1]  # slightly perturbed view
    clouds = ds.render_partial_clouds(objects, T_wc, 50)
    T_cw = np.linalg.inv(T_wc)
    gts = {
        k: Superquadric.from_transform(o.scales, o.shapes, T_cw @ o.T_world_sq)
        for k, o in enumerate(objects)
    }
    return clouds, gts


def _object(scales, shapes, seed: int, xy=(0.0, 0.0), lift: float = 0.0) -> ds.SceneObject:
    cat = [ds.CatalogueObject(0, np.array(scales), np.array(shapes))]
    # the tests place the objects themselves (xy, lift): the plain floor placement they were
    # written against (its lowest point from the coarse mesh), not the stacking search
    obj = ds.random_scene(np.random.default_rng(seed), cat, np.array([0]), 1, "overlapping")[0]
    T = obj.T_world_sq.copy()
    T[:3, 3] += np.r_[xy, lift]
    return ds.SceneObject(0, obj.scales, obj.shapes, T)


def _refine_from(gt: Superquadric, cloud: np.ndarray, **kw) -> Superquadric:
    pts = farthest_point_sample(cloud, 256)  # what the pipeline refines on
    return fit_superquadric(
        pts, partial=True, init=gt, viewpoint=np.zeros(3), prior_weight=0.002, fit_points=300, **kw
    ).superquadric


@pytest.mark.parametrize("k", range(len(OBJECTS)))
def test_refinement_started_at_the_true_sq_stays_there(k) -> None:
    # noise-free single-object views: the objective's minimum must be the true SQ (the old
    # radial-distance / back-facing coverage objective drifted by millimetres here)
    scales, shapes = OBJECTS[k]
    for seed in (1, 2):
        clouds, gts = _render([_object(scales, shapes, seed)], seed)
        e = sq_errors(_refine_from(gts[0], clouds[0]), gts[0])
        assert e.mte_mm < 1.0 and e.mre_deg < 1.0, (k, seed, e)


def test_occluders_keep_a_partly_hidden_sq_in_place() -> None:
    # a flat box lying over one end of a long box hides part of its camera-facing surface
    low = _object((0.08, 0.025, 0.02), (0.2, 0.2), seed=5)
    top = _object((0.05, 0.05, 0.01), (0.2, 0.2), seed=6)
    top.T_world_sq[:3, :3] = np.eye(3)
    top.T_world_sq[:3, 3] = np.r_[low.T_world_sq[:2, 3] + [0.04, 0.0], 0.12]
    clouds, gts = _render([low, top], seed=3)
    assert 0 in clouds and 1 in clouds
    alone = ds.render_partial_clouds([low], ds.view_poses(np.random.default_rng(3), 2)[1])[0]
    assert len(clouds[0]) < 0.5 * len(alone)  # the top box really covers much of it
    with_occ = sq_errors(_refine_from(gts[0], clouds[0], occluders=clouds[1]), gts[0])
    without = sq_errors(_refine_from(gts[0], clouds[0]), gts[0])
    assert with_occ.mte_mm < 1.0 and with_occ.mre_deg < 1.0, with_occ
    assert without.mte_mm > 3.0 and without.mcd_mm2 > 3.0 * with_occ.mcd_mm2, (without, with_occ)


def test_euclidean_residual_is_radial_times_cosine_and_exact_on_spheres() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(500, 3)) * 0.05
    a, e = np.array([0.05, 0.02, 0.03]), np.array([0.4, 1.3])
    n = gradient_direction(p, a, e)
    cos = np.einsum("ij,ij->i", n, p) / np.linalg.norm(p, axis=1)
    assert np.allclose(euclidean_residual(p, a, e), radial_distance(p, a, e) * cos, atol=1e-12)
    r = np.linalg.norm(p, axis=1)
    assert np.allclose(euclidean_residual(p, np.full(3, 0.04), np.ones(2)), r - 0.04, atol=1e-9)
    # a point 1 mm off a box face far from the axis: radial distance overstates, this does not
    box = (np.array([0.08, 0.01, 0.05]), np.array([0.1, 0.1]))
    q = np.array([[0.06, 0.011, 0.0]])
    assert abs(euclidean_residual(q, *box)[0] - 0.001) < 2e-4 < radial_distance(q, *box)[0] - 0.001


def test_hypotheses_are_the_axis_assignments_a_quarter_turn_relabellings_and_diamonds() -> None:
    gt = Superquadric((0.05, 0.03, 0.02), (0.3, 0.6), np.eye(3), (0.0, 0.0, 0.6))
    extra = Superquadric((0.01, 0.01, 0.01), (1.0, 1.0), np.eye(3), (0.0, 0.0, 0.5))
    hyps = network_hypotheses(gt, extra=[extra])
    assert len(hyps) == 15 and hyps[0].allclose(gt) and hyps[-1] is extra
    assert all(h.allclose(r) for h, r in zip(hyps[5:11], relabellings(gt), strict=True))
    assert all(h.allclose(r) for h, r in zip(hyps[11:14], diamond_turns(gt), strict=True))
    rots = np.stack([h.rotation for h in hyps[:5]])
    assert np.allclose(np.linalg.det(rots), 1.0)
    # the identity and the 3 axis exchanges: each exchange moves exactly two axes
    moved = [int((np.abs(np.diag(R)) < 0.5).sum()) for R in rots[:4]]
    assert moved == [0, 2, 2, 2]
    long_axis = np.abs(rots[:4, :, 0]).argmax(axis=1)  # a1 along x, x, y, z
    assert sorted(long_axis.tolist()) == [0, 0, 1, 2]
    assert np.allclose(np.abs(rots[4] @ np.eye(3)[:, 0]), [0, 1, 0])  # 90° about the view z


def test_hypotheses_recover_a_start_with_swapped_axes() -> None:
    scales, shapes = (0.07, 0.04, 0.012), (0.2, 0.3)
    clouds, gts = _render([_object(scales, shapes, seed=4)], seed=4)
    gt, cloud = gts[0], farthest_point_sample(clouds[0], 256)
    # a2 and a3 on each other's axes: a local minimum away from the truth for one start
    wrong = gt.replace(rotation=gt.rotation[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0]))
    kw = dict(partial=True, viewpoint=np.zeros(3), prior_weight=0.002)
    single = sq_errors(fit_superquadric(cloud, init=wrong, **kw).superquadric, gt)
    multi = fit_superquadric(
        cloud, init=wrong, inits=network_hypotheses(wrong), n_polish=3, polish_iterations=8, **kw
    )
    e = sq_errors(multi.superquadric, gt)
    assert e.mre_deg < 5.0 and e.mte_mm < 3.0, e
    assert single.mre_deg > 10.0 and single.mte_mm > 5.0  # that start alone stays wrong


def test_relabellings_describe_the_same_extents_with_another_axis_as_z() -> None:
    rng = np.random.default_rng(3)
    R = Rotation.random(random_state=3).as_matrix()
    sq = Superquadric((0.08, 0.03, 0.02), (0.4, 0.4), R, (0.01, -0.02, 0.6))
    hyps = relabellings(sq)
    assert len(hyps) == 2 * (1 + len(RELABEL_SHAPE_SEEDS))
    swapped = hyps[:: 1 + len(RELABEL_SHAPE_SEEDS)]
    pts = sq.translation + rng.normal(size=(500, 3)) * 0.05  # on, inside and outside
    for h in swapped:
        assert np.isclose(np.linalg.det(h.rotation), 1.0)
        assert not np.allclose(h.rotation[:, 2], sq.rotation[:, 2])  # another axis is z
        # ε1 = ε2: the relabelling is the same SQ, exactly
        assert np.allclose(h.radial_distance(pts), sq.radial_distance(pts), atol=1e-9)
    # the seeds replace the exponents of the relabelled SQ only
    seeded = [h for h in hyps if not any(h is s for s in swapped)]
    assert {tuple(h.shapes) for h in seeded} == set(RELABEL_SHAPE_SEEDS)
    # exponents differ: the swap is no longer the same surface, but keeps the extents
    general = sq.replace(shapes=np.array([0.15, 1.0]))
    for h in relabellings(general)[:: 1 + len(RELABEL_SHAPE_SEEDS)]:
        assert np.allclose(h.shapes, [1.0, 0.15])
        extents = h.rotation @ np.diag(h.scales**2) @ h.rotation.T  # labelling-free
        assert np.allclose(extents, general.rotation @ np.diag(general.scales**2) @ R.T)


def test_relabelled_hypotheses_recover_a_prism_labelled_along_its_long_axis() -> None:
    # a flat-ended elliptic prism (long in x, round in x-y, flat along z): with the long axis
    # labelled z no turn of the same parameters reaches it (its ε1 and ε2 profiles differ)
    scales, shapes = (0.08, 0.03, 0.025), (0.15, 1.0)
    clouds, gts = _render([_object(scales, shapes, seed=2)], seed=2)
    gt, cloud = gts[0], farthest_point_sample(clouds[0], 256)
    wrong = gt.replace(
        rotation=gt.rotation[:, [1, 2, 0]],
        scales=gt.scales[[1, 2, 0]],
        shapes=np.array([0.7, 0.25]),  # a long rounded box, what such a fit converges to
    )
    e, e0 = _errors_with_and_without(cloud, gt, network_hypotheses(wrong), 5)
    assert e.mre_deg < 5.0 and e.mte_mm < 3.0, e
    assert e0.mre_deg > 20.0 or e0.mcd_mm2 > 5.0 * e.mcd_mm2, (e0, e)


def _errors_with_and_without(cloud, gt, hyps, n_without):
    """SQ errors against ``gt`` of the refinement from all ``hyps`` and from the first
    ``n_without`` only (the pipeline's polish settings)."""
    kw = dict(partial=True, viewpoint=np.zeros(3), prior_weight=0.002, n_polish=3)
    kw.update(polish_iterations=10, polish_rtol=3e-4)
    fits = [fit_superquadric(cloud, inits=h, **kw).superquadric for h in (hyps, hyps[:n_without])]
    return sq_errors(fits[0], gt), sq_errors(fits[1], gt)


def test_diamond_turns_put_a_rhombus_through_the_corners_of_a_square_section() -> None:
    R = Rotation.from_euler("xyz", [0.3, -0.5, 1.1]).as_matrix()
    box = Superquadric((0.04, 0.04, 0.02), (0.4, 0.1), R, (0.01, -0.02, 0.5))
    turned = diamond_turns(box)
    assert len(turned) == 3
    first = turned[0]
    assert np.allclose(first.shapes, DIAMOND_SHAPES) and first.scales[2] == box.scales[2]
    assert np.allclose(first.translation, box.translation)
    # turned 45° about the box's own z
    assert np.allclose(box.rotation.T @ first.rotation @ [1, 0, 0], [0.5**0.5, 0.5**0.5, 0])
    # with ε2 = 2 (an exact rhombus) the turned section passes through the box's corners
    rhombus = first.replace(shapes=np.array([DIAMOND_SHAPES[0], 2.0]))
    corners_local = np.array([[0.04, 0.04, 0.0], [0.04, -0.04, 0.0]])
    corners = corners_local @ box.rotation.T + box.translation
    assert np.allclose(rhombus.implicit(corners), 0.0, atol=1e-9)  # F - 1 = 0: on the surface
    # the other two turn the relabellings about their own (new) z
    for h, r in zip(turned[1:], relabellings(box)[:: 1 + len(RELABEL_SHAPE_SEEDS)], strict=True):
        assert np.allclose(r.rotation.T @ h.rotation[:, 2], [0, 0, 1])


def test_diamond_turns_recover_a_rhombic_prism_fitted_as_a_box_along_its_sides() -> None:
    # a rhombic section (ε2 = 1.9, half-diagonals 40 and 70 mm), flat-ended; the wrong start
    # is the rounded box turned 45° with it, what a network guess of such a section looks like
    clouds, gts = _render([_object((0.04, 0.07, 0.03), (0.4, 1.9), seed=1)], seed=1)
    gt, cloud = gts[0], farthest_point_sample(clouds[0], 256)
    half_side = 0.5 * (gt.scales[0] + gt.scales[1]) / np.sqrt(2.0)
    wrong = gt.replace(
        rotation=gt.rotation @ Rotation.from_euler("z", 45, degrees=True).as_matrix(),
        scales=np.array([half_side, half_side, gt.scales[2]]),
        shapes=np.array([0.5, 0.4]),
    )
    e, e0 = _errors_with_and_without(cloud, gt, network_hypotheses(wrong), 11)  # no turns
    assert e.mre_deg < 5.0 and e.mte_mm < 3.0, e
    assert e0.mre_deg > 20.0 and e0.mcd_mm2 > 10.0 * e.mcd_mm2, (e0, e)


def _three_starts() -> tuple[_Problem, np.ndarray, np.ndarray]:
    """A full cloud of one SQ and three starts with wrong scales, the second also off its
    centre, the third also turned: (problem, x0 (3, 11), R0 (3, 3, 3))."""
    rng = np.random.default_rng(1)
    gt = Superquadric((0.3, 0.2, 0.15), (0.5, 0.8), np.eye(3), (0.0, 0.0, 1.0))
    pts = gt.sample_surface(400, rng=rng)
    prob = _Problem(pts, None, False, 0.0)
    prob.scale_bounds = (0.01, 2.0)
    x0 = np.tile(np.r_[np.log([0.25, 0.25, 0.25]), 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (3, 1))
    x0[1, 8:] += 0.03
    x0[2, 5:8] = 0.2
    R0 = np.repeat(np.eye(3)[None], 3, axis=0)
    return prob, x0, R0


def test_batched_levenberg_marquardt_lowers_every_cost() -> None:
    prob, x0, R0 = _three_starts()
    c0 = prob.robust_cost(prob.residuals_batch(x0, R0, x0))
    x, c, _ = prob.solve_batch(x0.copy(), R0, x0, 10)
    assert np.all(c < 0.2 * c0)
    assert np.allclose(c, prob.robust_cost(prob.residuals_batch(x, R0, x0)))


def test_batched_levenberg_marquardt_stops_converged_starts_early() -> None:
    prob, x0, R0 = _three_starts()
    _, c_all, n_all = prob.solve_batch(x0.copy(), R0, x0, 20)
    x, c_early, n_early = prob.solve_batch(x0.copy(), R0, x0, 20, rtol=1e-3)
    assert n_all == 20 * 3 * 13  # every start, every iteration: 11 differences, base, trial
    assert n_early < 0.8 * n_all
    assert np.all(c_early <= 1.05 * c_all)
    assert np.allclose(c_early, prob.robust_cost(prob.residuals_batch(x, R0, x0)))


def _partial_problem_with_occluders(seed: int) -> tuple[_Problem, np.ndarray, np.ndarray]:
    """A partial problem whose camera-facing grid is partly hidden behind a plate of occluder
    points, and two starts (11,) near the true SQ, with their rotations (2, 3, 3)."""
    rng = np.random.default_rng(seed)
    gt = Superquadric(
        (0.05, 0.03, 0.02),
        (0.4, 0.9),
        Rotation.random(random_state=seed).as_matrix(),
        (0.01, 0.0, 0.6),
    )
    prob = _Problem(gt.sample_surface(300, rng=rng), np.zeros(3), True, 0.002)
    prob.scale_bounds = (1e-3, 1.0)
    u, v = np.meshgrid(np.linspace(0.0, 0.04, 15), np.linspace(-0.03, 0.03, 20))
    plate = np.stack([u.ravel(), v.ravel(), np.full(u.size, 0.5)], axis=1)
    prob.occ = _Occluders(plate, prob.view, gt.translation, 0.003)
    x0 = np.r_[np.log(gt.scales), gt.shapes, 0.0, 0.0, 0.0, gt.translation]
    starts = np.stack([x0, x0 + 0.01 * rng.normal(size=11)])
    return prob, starts, np.repeat(gt.rotation[None], 2, axis=0)


def test_finite_difference_rows_match_rows_evaluated_alone_with_their_base_rows_search() -> None:
    # every row of a finite-difference batch (shared point logs, shared SQ grids, the base
    # row's neighbours and occlusion) equals that row evaluated alone with the same search
    prob, starts, R_starts = _partial_problem_with_occluders(5)
    P = starts.shape[1]
    xs = (starts[:, None, :] + 1e-6 * np.vstack([np.zeros((1, P)), np.eye(P)])).reshape(-1, P)
    R0 = np.repeat(R_starts, P + 1, axis=0)
    base = np.repeat(np.arange(2) * (P + 1), P + 1)
    batched, (nn, occluded) = prob.residuals_batch(xs, R0, xs, base=base, return_search=True)
    assert nn.shape == occluded.shape == (2, prob.grid.size)
    assert 0 < occluded.sum() < occluded.size  # the plate hides part of the grid, not all
    for i in range(len(xs)):
        k = base[i] // (P + 1)
        search = (nn[k : k + 1], occluded[k : k + 1])
        alone = prob.residuals_batch(xs[i : i + 1], R0[i : i + 1], xs[i : i + 1], search=search)
        assert np.array_equal(batched[i], alone[0]), i
    fresh = prob.residuals_batch(xs[:: P + 1], R_starts, xs[:: P + 1])
    assert np.array_equal(fresh, batched[:: P + 1])  # a base row's own search is the fresh one


def test_batched_levenberg_marquardt_passes_on_the_search_of_each_start_where_it_stands() -> None:
    # solve_batch hands each Jacobian the search of the step that brought the start where it
    # is (or of the previous Jacobian when the step was rejected): it must equal a fresh search
    # there, and the iterates must be those of a solver that always searches afresh
    prob, starts, R0 = _partial_problem_with_occluders(5)
    # 10 cm off: early steps overshoot and are rejected, with other neighbours than the start's
    starts = starts[0] + 0.1 * np.random.default_rng(0).normal(size=starts.shape)
    plain = prob.residuals_batch
    checked, trial_costs = [0], []

    def checking(x, R, prior, base=None, search=None, return_search=False):
        out = plain(x, R, prior, base=base, search=search, return_search=return_search)
        if search is not None:
            rows = np.flatnonzero(base == np.arange(len(x)))
            _, (nn, occluded) = plain(x[rows], R[rows], prior[rows], return_search=True)
            assert np.array_equal(search[0], nn) and np.array_equal(search[1], occluded)
            checked[0] += 1
        elif base is None:
            trial_costs.append(prob.robust_cost(out[0]))  # a trial step (base None)
        return out

    prob.residuals_batch = checking
    c_start = prob.robust_cost(plain(starts, R0, starts))
    x_passed, c_passed, _ = prob.solve_batch(starts.copy(), R0, starts, 12)
    assert checked[0] == 11  # every Jacobian after the first
    trials = np.array(trial_costs)
    best_before = np.minimum.accumulate(np.vstack([c_start, trials]), axis=0)[:-1]
    assert np.any(trials >= best_before)  # some steps were rejected: their search is not kept

    prob.residuals_batch = lambda *a, search=None, **k: plain(*a, **k)  # always search afresh
    x_fresh, c_fresh, _ = prob.solve_batch(starts.copy(), R0, starts, 12)
    assert np.array_equal(x_passed, x_fresh) and np.array_equal(c_passed, c_fresh)
    assert np.all(c_passed < c_start)
