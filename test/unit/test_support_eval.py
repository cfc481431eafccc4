"""rgbsq eval support: rows for the SQs the support step changed, and their summary."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.evaluation.support_eval import (
    SupportEvalOptions,
    changed_rows,
    run_support_eval,
    scored_rows,
    summarise,
    summarise_scored,
)
from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO
from rgbsq.grasping.support import rest_on_support
from rgbsq.sq import Superquadric

CAMERA_ABOVE = np.array([0.0, 0.0, 0.70])


def _box(z_centre: float, x: float = 0.0) -> Superquadric:
    return Superquadric([0.04, 0.03, 0.03], [0.1, 0.1], np.eye(3), [x, 0.0, z_centre])


def _top_cloud(sq: Superquadric) -> np.ndarray:
    pts = sq.sample_surface(3000)
    return pts[pts[:, 2] > pts[:, 2].max() - 0.002]


def test_rows_name_the_changed_sqs_and_score_them_against_the_truth():
    truth = {7: _box(0.03), 8: _box(0.03, x=0.15)}
    sunk = _box(0.015)  # the fit reaches 15 mm into the floor; its top is right
    resting = _box(0.03, x=0.15)  # untouched: no row
    fits = [(1, sunk, _top_cloud(truth[7])), (2, resting, _top_cloud(resting))]
    supported = rest_on_support(fits, 0.0, CAMERA_ABOVE)
    truth_of, names = {1: 7, 2: 8}, {7: "box", 8: "other"}
    scored = scored_rows(fits, supported, truth_of, truth, names)
    rows = changed_rows(fits, supported, truth_of, names, scored)
    assert [(r["instance"], r["object"], r["kind"]) for r in rows] == [(1, "box", "trimmed")]
    (row,) = rows
    assert row["added_mm"] == pytest.approx(-15.0, abs=2.0)
    assert row["after"]["mte_mm"] < row["before"]["mte_mm"]
    assert row["after"]["mcd_mm2"] < row["before"]["mcd_mm2"]


def test_rows_for_an_sq_that_shows_no_true_object_carry_no_errors():
    sunk = _box(0.015)
    fits = [(1, sunk, _top_cloud(sunk))]
    supported = rest_on_support(fits, 0.0, CAMERA_ABOVE)
    rows = changed_rows(fits, supported, {}, {}, scored_rows(fits, supported, {}, {}, {}))
    assert len(rows) == 1 and rows[0]["object"] is None and "before" not in rows[0]
    assert summarise(rows)["trimmed"] == {"n": 1, "n_scored": 0}


def test_summary_means_and_counts_per_kind():
    def row(kind, before, after):
        return {
            "kind": kind,
            "before": {"mre_deg": 1.0, "mte_mm": before, "mcd_mm2": before},
            "after": {"mre_deg": 1.0, "mte_mm": after, "mcd_mm2": after},
        }

    s = summarise([row("trimmed", 10.0, 2.0), row("trimmed", 4.0, 6.0), row("stretched", 8, 1)])
    assert s["trimmed"]["n"] == 2 and s["trimmed"]["n_better"] == 1
    assert s["trimmed"]["n_worse"] == 1
    assert s["trimmed"]["before"]["mte_mm"] == 7.0 and s["trimmed"]["after"]["mte_mm"] == 4.0
    assert s["stretched"]["n"] == 1 and s["stretched"]["n_better"] == 1
    assert summarise([]) == {
        "stretched": {"n": 0, "n_scored": 0},
        "trimmed": {"n": 0, "n_scored": 0},
    }


def test_scored_rows_cover_every_known_sq_changed_or_not():
    truth = {7: _box(0.03), 8: _box(0.03, x=0.15)}
    sunk = _box(0.015)
    resting = _box(0.03, x=0.15)
    stray = _box(0.03, x=-0.15)  # shows no true object: not scored
    fits = [
        (1, sunk, _top_cloud(truth[7])),
        (2, resting, _top_cloud(resting)),
        (3, stray, _top_cloud(stray)),
    ]
    supported = rest_on_support(fits, 0.0, CAMERA_ABOVE)
    rows = scored_rows(fits, supported, {1: 7, 2: 8}, truth, {7: "box", 8: "other"})
    assert [(r["instance"], r["object"]) for r in rows] == [(1, "box"), (2, "other")]
    sunk_row, resting_row = rows
    assert sunk_row["supported"]["mcd_mm2"] < sunk_row["fitted"]["mcd_mm2"]
    assert resting_row["supported"] == resting_row["fitted"]
    assert resting_row["fitted"]["mte_mm"] < 1e-6


def test_scored_summary_means_and_medians_per_stage():
    def row(fitted, supported):
        return {
            "fitted": {"mre_deg": fitted, "mte_mm": fitted, "mcd_mm2": fitted},
            "supported": {"mre_deg": supported, "mte_mm": supported, "mcd_mm2": supported},
        }

    s = summarise_scored([row(1.0, 1.0), row(2.0, 1.0), row(9.0, 4.0)])
    assert s["n"] == 3
    assert s["fitted"]["mte_mm"] == 4.0 and s["fitted"]["median_mte_mm"] == 2.0
    assert s["supported"]["mcd_mm2"] == 2.0 and s["supported"]["median_mcd_mm2"] == 1.0
    assert summarise_scored([]) == {"n": 0}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenes": 0},
        {"min_objects": 0},
        {"min_objects": 9, "max_objects": 8},
        {"depth_noise": "x"},
    ],
)
def test_options_reject_out_of_range_values(kwargs):
    with pytest.raises(ConfigError):
        SupportEvalOptions(**kwargs)


def test_one_seeded_scene_end_to_end():
    lines = []
    out = run_support_eval(
        SupportEvalOptions(scenes=1, min_objects=6, max_objects=6, depth_noise="mono"),
        log=lines.append,
    )
    assert out["options"]["depth_noise"] == "mono"
    # the outlier removal the fitter used, resolved from the depth model (not the None asked)
    assert out["options"]["fit_outlier_std_ratio"] == MONOCULAR_OUTLIER_STD_RATIO
    assert sum(v["n"] for v in out["summary"].values()) == len(out["changes"]) == len(lines)
    for r in out["changes"]:
        assert r["seed"] == 0
        assert (r["added_mm"] < 0) == (r["kind"] == "trimmed") and r["added_mm"] != 0
    first = out["first_frame"]
    assert first["summary"]["n"] == len(first["sqs"]) >= 1
    # an object seen as parts the planner does not join scores once per part
    assert 1 <= len({r["object"] for r in first["sqs"]}) <= 6
    assert {r["object"] for r in out["changes"] if "before" in r} <= {
        r["object"] for r in first["sqs"]
    }
