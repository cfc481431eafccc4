"""rgbsq eval missed: chosen grasps against an object the masks miss, with and without the
unsegmented obstacles."""

import pytest

pytest.importorskip("pybullet")

from rgbsq.evaluation.missed_eval import MissedEvalOptions, run_missed_eval, summarise


def test_summary_counts_hits_and_missing_grasps():
    cases = [
        {"without": True, "with": False},
        {"without": True, "with": None},
        {"without": False, "with": False},
    ]
    frames = [
        {"best_changed": False, "rejected_unsegmented": 3},
        {"best_changed": True, "rejected_unsegmented": 0},
    ]
    assert summarise(cases, frames) == {
        "cases": 3,
        "hits_without": 2,
        "no_grasp_without": 0,
        "hits_with": 0,
        "no_grasp_with": 1,
        "frames": 2,
        "all_masks_best_changed": 1,
        "all_masks_rejected_unsegmented": 3,
    }


def test_one_seeded_scene_end_to_end():
    lines = []
    out = run_missed_eval(MissedEvalOptions(scenes=1, min_objects=5, max_objects=5), lines.append)
    cases = out["cases"]
    assert 1 <= len(cases) == len(lines) <= 7  # one per instance that shows an object
    assert {r["seed"] for r in cases} == {0} and len(out["all_masks"]) == 1
    assert len({r["dropped"] for r in cases}) == len(cases)
    assert all(r["object"].startswith("builtin/") for r in cases)
    assert all(r[side] in (True, False, None) for r in cases for side in ("without", "with"))
    assert out["summary"] == summarise(cases, out["all_masks"])
