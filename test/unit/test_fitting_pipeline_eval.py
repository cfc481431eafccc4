"""Evaluation helpers (rgbsq.fitting.evaluate): grouping by view, summaries with failures."""

import json

import numpy as np

from rgbsq.fitting.dataset import ARRAY_KEYS, PairArrays
from rgbsq.fitting.evaluate import _groups, summarise


def _pairs(scene, view):
    n = len(scene)
    arrays = {k: np.zeros((n, 1)) for k in ARRAY_KEYS}
    arrays["scene"] = np.asarray(scene)
    arrays["view"] = np.asarray(view)
    return PairArrays(**arrays)


def test_groups_split_on_scene_or_view_change():
    g = _groups(_pairs([0, 0, 0, 1, 1, 0], [0, 0, 1, 0, 0, 0]))
    assert [x.tolist() for x in g] == [[0, 1], [2], [3, 4], [5]]


def test_summarise_counts_failures_and_means():
    errs = np.array([[1.0, 2.0, 3.0], [np.nan] * 3, [3.0, 4.0, 5.0]])
    s = summarise(errs)
    assert s["n"] == 2 and s["n_failed"] == 1
    assert s["mre_deg"] == 2.0 and s["mte_mm"] == 3.0 and s["mcd_mm2"] == 4.0
    none = summarise(np.full((2, 3), np.nan))
    assert none["n"] == 0 and none["n_failed"] == 2
    # nothing fitted: null, not NaN (which json.dumps would write and JSON readers reject)
    assert none["mre_deg"] is None and none["median_mcd_mm2"] is None
    json.dumps(none, allow_nan=False)


def test_subset_index_spreads_over_the_split():
    from rgbsq.fitting.evaluate import subset_index

    idx = subset_index(500, 50)
    assert len(idx) == 50 and idx[0] == 0 and idx[-1] == 499
    assert np.all(np.diff(idx) >= 9)
    assert len(subset_index(10, 50)) == 10


def test_clutter_overlap_counts_pairs_sunk_into_each_other():
    from rgbsq.fitting.evaluate import clutter_overlap

    # one clutter view: two 4 cm spheres 2 cm apart (each a quarter inside the other) and
    # a third far away; then an isolated view, which is not counted
    centres = np.array([[0.0, 0.0, 0.6], [0.02, 0.0, 0.6], [0.3, 0.0, 0.6], [0.0, 0.0, 0.6]])
    n = len(centres)
    data = PairArrays(
        points=np.zeros((n, 4, 3)),
        scales=np.full((n, 3), 0.02),
        shapes=np.ones((n, 2)),
        rotation=np.repeat(np.eye(3)[None], n, axis=0),
        translation=centres,
        object_id=np.arange(n),
        n_raw=np.full(n, 4),
        clutter=np.array([True, True, True, False]),
        scene=np.array([0, 0, 0, 1]),
        view=np.zeros(n, dtype=int),
        floor=np.full((n, 4), np.nan),
    )
    out = clutter_overlap(data)
    assert out["pairs"] == 3
    assert out["over_10pct"] == round(2 / 3, 4) and out["over_30pct"] == 0.0
    assert 0.1 < out["mean_inside"] < 0.3


def _sphere_pairs(clouds):
    n = len(clouds)
    m = max(len(c) for c in clouds)
    pts = np.full((n, m, 3), np.nan)
    for i, c in enumerate(clouds):
        pts[i, : len(c)] = c
    return PairArrays(
        points=pts,
        scales=np.full((n, 3), 0.03),
        shapes=np.ones((n, 2)),
        rotation=np.repeat(np.eye(3)[None], n, axis=0),
        translation=np.tile([0.0, 0.0, 0.6], (n, 1)),
        object_id=np.arange(n),
        n_raw=np.full(n, m),
        clutter=np.zeros(n, dtype=bool),
        scene=np.arange(n),
        view=np.zeros(n, dtype=int),
        floor=np.full((n, 4), np.nan),
    )


def test_visible_shares_measure_how_much_of_the_camera_facing_surface_the_cloud_shows():
    from rgbsq.fitting.evaluate import visible_shares
    from rgbsq.sq import Superquadric

    sphere = Superquadric(np.full(3, 0.03), np.ones(2), np.eye(3), np.array([0.0, 0.0, 0.6]))
    s = sphere.sample_surface(3000, np.random.default_rng(1))
    front = s[s[:, 2] < 0.6 - 0.005]  # the cap facing the camera at the origin
    back = s[s[:, 2] > 0.6 + 0.005]  # the hidden side
    left_half = front[front[:, 0] < 0.0]  # half the front: a neighbour hides the rest
    shares = visible_shares(_sphere_pairs([front, left_half, back, front[:1]]))
    assert shares[0] > 0.9
    assert 0.35 < shares[1] < 0.65
    assert shares[2] < 0.05  # points only where the camera cannot look
    assert shares[3] == 0.0  # one point: nothing to measure


def test_by_visibility_splits_the_summed_errors_between_the_groups():
    from rgbsq.fitting.evaluate import VISIBILITY_GROUPS, by_visibility, visibility_counts

    errs = np.array([[10.0, 20.0, 300.0], [1.0, 1.0, 10.0], [1.0, 2.0, 20.0], [np.nan] * 3])
    shares = np.array([0.2, 0.95, 0.7, 0.99])
    out = by_visibility(errs, shares)
    assert [g[0] for g in VISIBILITY_GROUPS] == list(out)
    assert out["under_half"]["n"] == 1 and out["under_half"]["mte_mm"] == 20.0
    assert out["over_90pct"]["n"] == 1 and out["over_90pct"]["n_failed"] == 1
    assert out["under_half"]["share_of_sum"]["mcd_mm2"] == round(300 / 330, 4)
    for k in ("mre_deg", "mte_mm", "mcd_mm2"):
        assert abs(sum(g["share_of_sum"][k] for g in out.values()) - 1.0) < 1e-3
    counts = visibility_counts(shares)
    assert (counts["under_half"], counts["half_to_90pct"], counts["over_90pct"]) == (1, 1, 2)
    json.dumps(out, allow_nan=False)


def test_objective_check_splits_the_summed_mcd_by_whether_the_truth_costs_less():
    from rgbsq.fitting.evaluate import VISIBILITY_GROUPS, objective_check

    errs = np.array(
        [[1.0, 1.0, 300.0], [1.0, 1.0, 10.0], [1.0, 1.0, 20.0], [np.nan] * 3, [1.0, 1.0, 5.0]]
    )
    # (fit, truth): cheaper truth, dearer truth, a tie, no fit, no costs
    costs = np.array([[1.0, 0.5], [1.0, 2.0], [1.0, 1.0], [1.0, 0.1], [np.nan, np.nan]])
    shares = np.array([0.2, 0.95, 0.7, 0.99, 0.5])
    out = objective_check(errs, costs, shares)
    assert out["n_scored"] == 3
    assert out["truth_cheaper"] == {"n": 1, "mcd_share": round(300 / 330, 4)}
    assert out["truth_not_cheaper"] == {"n": 2, "mcd_share": round(30 / 330, 4)}  # a tie: not
    assert list(out["by_visibility"]) == [g[0] for g in VISIBILITY_GROUPS]
    assert out["by_visibility"]["under_half"]["truth_cheaper"]["n"] == 1
    assert out["by_visibility"]["over_90pct"]["truth_not_cheaper"]["n"] == 1
    assert out["by_visibility"]["over_90pct"]["truth_cheaper"] == {"n": 0, "mcd_share": 0.0}
    json.dumps(out, allow_nan=False)
    empty = objective_check(np.full((1, 3), np.nan), np.full((1, 2), np.nan), np.zeros(1))
    assert empty["truth_cheaper"] == {"n": 0, "mcd_share": None}


def test_eval_fit_refuses_an_outlier_ratio_out_of_range_before_any_work(monkeypatch):
    import pytest

    from rgbsq.errors import ConfigError
    from rgbsq.fitting import evaluate

    def no_work(*_args, **_kwargs):
        raise AssertionError("the evaluation set was loaded for a refused option")

    monkeypatch.setattr(evaluate, "load_eval_set", no_work)
    for bad in (0.1, 500.0, float("nan")):
        with pytest.raises(ConfigError, match="outlier_std_ratio"):
            evaluate.run_eval(outlier_std_ratio=bad, png=None)
