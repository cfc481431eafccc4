"""Evaluation figures from pick records: matching, GSR, clearance, SQ errors, projections."""

import numpy as np
import pytest

from rgbsq.cell import PickRecord
from rgbsq.errors import ConfigError
from rgbsq.evaluation import EvalOptions, match_by_centre, overall, scene_figures
from rgbsq.evaluation.harness import scene_plan
from rgbsq.evaluation.metrics import failure_kind, picks_by_object, picks_by_source, wilson_ci95
from rgbsq.evaluation.plots import project
from rgbsq.sim.config import CellConfig
from rgbsq.sq import Superquadric

T = {"perception": 1.0, "fitting": 2.0, "planning": 0.5, "motion": 6.0}


def _sq_dict(x, scale=0.03, iid=1):
    sq = Superquadric([scale, 0.02, 0.015], [0.5, 0.5], np.eye(3), [x, -0.28, 0.03])
    return {"instance_id": iid, **sq.to_dict()}


def test_match_by_centre_hungarian_and_gate():
    fitted = [_sq_dict(0.50), _sq_dict(0.30), _sq_dict(0.90)]
    truth = [_sq_dict(0.31), _sq_dict(0.49)]
    assert sorted(match_by_centre(fitted, truth, 0.05)) == [(0, 1), (1, 0)]
    assert match_by_centre(fitted, [], 0.05) == []


def test_scene_and_overall_figures():
    truth = [_sq_dict(0.30, iid=1), _sq_dict(0.45, iid=2)]
    fitted = [_sq_dict(0.302, iid=5), _sq_dict(0.45, scale=0.04, iid=6)]
    extra = {"ground_truth": truth}
    records = [
        PickRecord(1, 5, {"position": [0.3, -0.28, 0.03]}, T, "success", "", tuple(fitted), extra),
        PickRecord(2, 6, {}, dict(T, motion=2.0), "failed", "slipped", (), {}),
        PickRecord(3, 6, {}, T, "skipped", "unreachable", (), {}),
    ]
    fig = scene_figures(records, {"target_count": 1, "objects_at_start": 2, "stop_reason": "x"}, 2)
    assert fig["attempts"] == 2 and fig["picks"] == 1 and fig["gsr"] == 0.5
    assert fig["clearance"] == 0.5
    assert fig["time_per_pick_s"]["motion"] == pytest.approx(4.0)
    assert fig["sq_matched"] == 2
    assert fig["mte_mm"] == pytest.approx(1.0, abs=1e-6)  # (2 mm + 0) / 2
    assert fig["mcd_mm2"] > 0
    run = overall([fig, dict(fig, mte_mm=None)], records)
    assert run["gsr"] == 0.5 and run["objects"] == 4 and run["mte_mm"] == pytest.approx(1.0)
    low, high = run["gsr_ci95"]
    assert low < run["gsr"] < high
    # oracle records carry no SQ errors
    oracle = [PickRecord(1, 5, {}, T, "success", "", tuple(fitted), dict(extra, oracle=True))]
    assert scene_figures(oracle, None, 2)["mre_deg"] is None


def test_plan_wait_is_the_mean_over_attempted_picks_that_recorded_it():
    ahead = {"plan_wait_s": 0.5, "plan_sent_ahead": True}
    records = [
        PickRecord(1, 5, {}, T, "success", "", (), {"plan_wait_s": 2.5, "plan_sent_ahead": False}),
        PickRecord(2, 6, {}, T, "failed", "slipped", (), ahead),
        PickRecord(3, 6, {}, T, "skipped", "unreachable", (), dict(ahead, plan_wait_s=9.0)),
        PickRecord(4, 6, {}, T, "success", "", (), {}),  # an older log without the keys
    ]
    fig = scene_figures(records, None, 2)
    assert fig["plan_wait_s"] == pytest.approx(1.5) and fig["plans_sent_ahead"] == 1
    assert overall([fig], records)["plan_wait_s"] == pytest.approx(1.5)
    assert scene_figures(records[3:], None, 2)["plan_wait_s"] is None


def test_wilson_interval_matches_the_closed_form_and_handles_the_edges():
    k, n, z = 37, 37, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert wilson_ci95(k, n) == pytest.approx([centre - half, min(1.0, centre + half)])
    assert wilson_ci95(37, 37)[0] == pytest.approx(0.906, abs=1e-3)  # all 37 picks held
    assert wilson_ci95(0, 5)[0] == 0.0 and wilson_ci95(3, 0) is None


def test_scene_plan_and_options():
    plan = scene_plan(EvalOptions(scenes=8, seed=3))
    assert [s for s, _ in plan] == list(range(3, 11))
    assert all(8 <= n <= 15 for _, n in plan)
    assert plan == scene_plan(EvalOptions(scenes=8, seed=3))
    with pytest.raises(ConfigError):
        EvalOptions(masks="magic")


def test_projection_of_camera_axis():
    cell = CellConfig()
    K, T = cell.camera.K, cell.camera.T_world_camera
    uv = project(np.array([cell.camera.look_at, [0.4, -0.28, 0.9]]), K, T)
    assert np.allclose(uv[0], K[:2, 2])  # the look-at point is the principal point
    assert np.all(np.isnan(uv[1]))  # behind the camera


def test_scene_share_follows_the_squared_object_counts():
    from rgbsq.evaluation.harness import scene_share

    assert scene_share(350.0, [15, 10, 5]) == pytest.approx(350.0 * 225 / 350)
    assert scene_share(350.0, [5, 10, 15]) == pytest.approx(350.0 * 25 / 350)
    assert scene_share(200.0, [10, 10]) == pytest.approx(100.0)
    assert scene_share(100.0, [8]) == pytest.approx(100.0)
    assert scene_share(-5.0, [8, 8]) == 0.0


def test_node_parameter_overrides_are_checked_against_params_files():
    from pathlib import Path

    from rgbsq.evaluation.harness import parse_node_parameter

    root = Path(__file__).resolve().parents[2]
    assert parse_node_parameter("grasp_planner_node.rest_on_support=false", root) == (
        "grasp_planner_node",
        "rest_on_support",
        False,
    )
    _, name, value = parse_node_parameter("grasp_planner_node.sigma=1", root)
    assert (name, value, type(value)) == ("sigma", 1.0, float)  # a double stays a double
    for bad in (
        "grasp_planner_node.rest_on_suport=false",  # typo: not in params/grasp_planner_node.yaml
        "planner_node.sigma=0.4",  # unknown node
        "grasp_planner_node.sigma",  # no value
        "grasp_planner_node.sigma={a: 1}",  # not a parameter value
    ):
        with pytest.raises(ConfigError):
            parse_node_parameter(bad, root)
    opts = EvalOptions(node_parameters=(("grasp_planner_node", "sigma", 0.4),))
    assert opts.parameters_for("grasp_planner_node", {"planner": "sq", "sigma": 0.5}) == {
        "planner": "sq",
        "sigma": 0.4,
    }
    assert opts.parameters_for("cell_controller", {"a": 1}) == {"a": 1}
    with pytest.raises(ConfigError, match="--planner"):
        EvalOptions(node_parameters=(("grasp_planner_node", "planner", "obb"),))
    with pytest.raises(ConfigError, match="per scene"):
        EvalOptions(node_parameters=(("cell_controller", "reset_seed", 3),))


def test_the_graph_fits_with_the_outlier_removal_of_its_depth_model_unless_set():
    from rgbsq.evaluation.harness import fitting_node_parameters
    from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO, FitterConfig

    mono = fitting_node_parameters(EvalOptions(depth_noise="mono"))
    assert mono == {"outlier_std_ratio": MONOCULAR_OUTLIER_STD_RATIO}
    tof = fitting_node_parameters(EvalOptions(depth_noise="tof", fitting_method="no_post"))
    assert tof == {"outlier_std_ratio": FitterConfig().outlier_std_ratio, "method": "no_post"}
    chosen = EvalOptions(
        depth_noise="tof", node_parameters=(("sq_fitting_node", "outlier_std_ratio", 3.0),)
    )
    assert fitting_node_parameters(chosen) == {"outlier_std_ratio": 3.0}


def test_picks_are_counted_per_true_object_with_their_failure_kinds():
    def pick(i, outcome, reason, name=None):
        extra = {"target_object": {"object_name": name, "instance_id": i}} if name else {}
        return PickRecord(i, i, {"position": [0.4, -0.3, 0.03]}, T, outcome, reason, (), extra)

    records = [
        pick(1, "success", "", "builtin/cup"),
        pick(2, "failed", "object slipped during the lift (gap 0.0 mm)", "builtin/cup"),
        pick(3, "failed", "nothing held after closing (gap 0.4 mm)", "builtin/cup"),
        pick(4, "failed", "nothing held after closing (gap 0.0 mm)", "builtin/cup"),
        pick(5, "failed", "descend: trajectory error -5: goal missed by 0.0896 rad"),
        PickRecord(6, 2, {}, T, "pushed", "pushed off bin/wall_x-", (), {}),
    ]
    table = picks_by_object(records, ["builtin/u_channel", "builtin/cup"])
    assert list(table) == ["builtin/cup", "builtin/u_channel", "unattributed"]
    cup = table["builtin/cup"]
    assert (cup["attempts"], cup["picks"], cup["left"]) == (4, 1, 1)
    assert cup["failures"] == {
        "object slipped during the lift": 1,
        "nothing held after closing": 2,
    }
    assert table["builtin/u_channel"] == {"attempts": 0, "picks": 0, "failures": {}, "left": 1}
    assert table["unattributed"]["failures"] == {
        "descend: trajectory error #: goal missed by # rad": 1
    }
    assert failure_kind("no new object in the target bin (4 -> 4)") == (
        "no new object in the target bin"
    )


def test_picks_by_source_counts_each_grasp_source():
    def pick(i, outcome, source=None):
        grasp = {"position": [0.4, -0.3, 0.03], **({"source": source} if source else {})}
        return PickRecord(i, i, grasp, T, outcome, "" if outcome == "success" else "slipped")

    records = [
        pick(1, "success", "sq"),
        pick(2, "failed", "sq"),
        pick(3, "success", "cloud"),
        pick(4, "success"),  # a log from before grasps said their source
        PickRecord(5, 2, {"source": "sq"}, T, "skipped", "unreachable"),
    ]
    assert picks_by_source(records) == {
        "cloud": {"attempts": 1, "picks": 1},
        "sq": {"attempts": 2, "picks": 1},
        "unknown": {"attempts": 1, "picks": 1},
    }
