"""Oracle-planned picks run in the PyBullet cell hold by friction and reach the target bin."""

from __future__ import annotations

import pytest

pytest.importorskip("pybullet")

from rgbsq.cell import PickConfig
from rgbsq.cell.oracle import make_planner
from rgbsq.evaluation.inprocess import PickPhysicsOptions, SceneResult, run_scene, totals
from rgbsq.evaluation.rounds import OracleRounds


def test_run_totals_pool_the_scenes_as_eval_pick_does():
    small = SceneResult(seed=0, n_objects=1, attempts=1, successes=1, placed=1, stop_reason="")
    big = SceneResult(seed=1, n_objects=10, attempts=8, successes=5, placed=5, stop_reason="")
    t = totals([small, big])
    assert t["clearance"] == pytest.approx(6 / 11)  # a mean of the scenes would be 0.75
    assert t["gsr"] == pytest.approx(6 / 9)
    assert (t["placed"], t["objects"], t["attempts"]) == (6, 11, 9)
    assert t["grasped_fit"]["n"] == 0 and t["grasped_fit"]["mte_mm"] is None
    assert totals([])["gsr"] is None


@pytest.mark.slow
def test_oracle_picks_in_a_small_scene_succeed():
    from rgbsq.bridge import SimSession, SimSessionConfig

    cfg = PickConfig()
    opts = PickPhysicsOptions(scenes=1, max_attempts=3, max_consecutive_failures=1)
    planner = make_planner("sq", cfg.standoff, min(cfg.lift, 0.10))
    with SimSession(SimSessionConfig()) as session:
        rounds = OracleRounds(planner)
        result = run_scene(session, seed=3, n_objects=4, rounds=rounds, opts=opts, cfg=cfg)
        # no constraint ever attaches an object to the robot: grasps hold by contact only
        assert session.cell.p.getNumConstraints(physicsClientId=session.cell.client) == 1
    assert result.attempts == 3, result
    failed = [p for p in result.picks if p.outcome != "success"]
    assert not failed, failed
    assert result.placed == 3
    for pick in result.picks:
        assert pick.gap_after_close is not None and pick.gap_after_close > cfg.min_held_gap


def test_majority_truth_names_the_object_covering_most_of_each_mask():
    import numpy as np

    from rgbsq.evaluation.rounds import majority_truth

    truth = np.zeros((4, 6), dtype=np.int32)
    truth[:, :3], truth[:, 3:] = 7, 9
    mask = np.zeros_like(truth)
    mask[:, 1:4] = 1  # 8 pixels of object 7, 4 of object 9
    mask[0, 5] = 2  # only object 9
    mask[3, 0] = 3
    truth[3, 0] = 0  # a mask on background only
    assert majority_truth(mask, truth) == {1: 7, 2: 9, 3: 0}


@pytest.mark.slow
def test_pipeline_rounds_plan_on_fitted_sqs_and_score_the_grasped_fit():
    import numpy as np

    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.evaluation.rounds import PipelineRounds

    cfg = PickConfig()
    opts = PickPhysicsOptions(scenes=1, max_attempts=2, perception="pipeline")
    planner = make_planner("sq", cfg.standoff, min(cfg.lift, 0.10))
    with SimSession(SimSessionConfig()) as session:
        rounds = PipelineRounds(planner, session.config.cell)
        session.reset_scene(3, "builtin", 4)
        truth = {i: sq for (i, _n, _T, sq, src, _t) in session.object_states() if src}
        first = rounds(session, session.arm_positions())
        # four separate objects: each is seen once and its fit lies on it
        assert sorted(first.truth_of.values()) == sorted(truth), first.truth_of
        for obj in first.objects:
            centre_error = obj.sq.translation - truth[first.truth_of[obj.instance_id]].translation
            assert np.linalg.norm(centre_error) < 0.02, (obj.instance_id, centre_error)
        assert first.result.best is not None and first.timings_s["fitting"] > 0.0
        result = run_scene(session, seed=3, n_objects=4, rounds=rounds, opts=opts, cfg=cfg)
    assert result.attempts == 2 and result.successes >= 1, result
    for pick in result.picks:
        assert pick.instance in truth and pick.fit is not None, pick
        assert pick.fit["mte_mm"] < 20.0, pick.fit


def test_the_outlier_removal_follows_the_depth_model_and_the_rounds_apply_it():
    from rgbsq.errors import ConfigError
    from rgbsq.evaluation.rounds import PipelineRounds, outlier_std_ratio_for
    from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO, FitterConfig
    from rgbsq.sim.config import CellConfig

    # a monocular estimate's smeared edges: the fitting node's default; a depth sensor's: 5
    assert outlier_std_ratio_for("mono") == MONOCULAR_OUTLIER_STD_RATIO
    for sensor in ("ideal", "tof"):
        assert outlier_std_ratio_for(sensor) == FitterConfig().outlier_std_ratio
    assert MONOCULAR_OUTLIER_STD_RATIO < FitterConfig().outlier_std_ratio
    assert outlier_std_ratio_for("mono", 3.0) == outlier_std_ratio_for("tof", 3.0) == 3.0
    assert PickPhysicsOptions().fit_outlier_std_ratio is None  # per depth model
    cfg = PickConfig()
    planner = make_planner("sq", cfg.standoff, min(cfg.lift, 0.10))
    cell = CellConfig()
    rounds = PipelineRounds(planner, cell)
    assert rounds.fitter.config.outlier_std_ratio == MONOCULAR_OUTLIER_STD_RATIO
    rounds = PipelineRounds(planner, cell, fit_outlier_std_ratio=3.0)
    assert rounds.fitter.config.outlier_std_ratio == 3.0
    with pytest.raises(ConfigError, match="outlier_std_ratio"):
        PipelineRounds(planner, cell, fit_outlier_std_ratio=0.1)


def test_only_draws_the_named_objects_and_names_unknown_ones():
    from rgbsq.errors import ConfigError
    from rgbsq.evaluation.inprocess import scene_objects

    assert scene_objects(PickPhysicsOptions()) == "builtin"
    specs = scene_objects(PickPhysicsOptions(only=("u_channel", "builtin/cup")))
    assert sorted(s.name for s in specs) == ["builtin/cup", "builtin/u_channel"]
    with pytest.raises(ConfigError, match="spoon"):
        scene_objects(PickPhysicsOptions(only=("u_channel", "spoon")))


@pytest.mark.slow
def test_a_scene_of_only_one_object_holds_just_that_object():
    from rgbsq.bridge import SimSession, SimSessionConfig

    cfg = PickConfig()
    opts = PickPhysicsOptions(scenes=1, min_objects=3, max_objects=3, only=("puck",))
    planner = make_planner("sq", cfg.standoff, min(cfg.lift, 0.10))
    with SimSession(SimSessionConfig()) as session:
        result = run_scene(session, 5, 3, OracleRounds(planner), opts, cfg)
        names = {name for (_i, name, *_rest) in session.object_states()}
    assert names <= {"builtin/puck"} and result.n_objects == 3
