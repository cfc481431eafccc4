"""Pick records (JSON lines), timing buckets, success checks and the attempt budget."""

import json
import time

import numpy as np
import pytest

from rgbsq.cell import (
    Budget,
    PickRecord,
    RunState,
    append_record,
    bucket_timings,
    held_after_close,
    offered_grasps,
    placed,
    read_records,
    stage_details,
)
from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.robot import gripper as grp

TIMES = {"perception": 0.5, "fitting": 1.0, "planning": 0.2, "motion": 6.0}


def _record(attempt, outcome="success", **kw):
    return PickRecord(
        attempt, 3, {"position": [0.4, -0.3, 0.05], "width": 0.04}, TIMES, outcome, **kw
    )


def test_offered_grasps_keep_each_grasp_s_pose_and_score_in_order():
    from scipy.spatial.transform import Rotation

    down = np.diag([1.0, -1.0, -1.0])  # TCP z (approach) straight down, x (closing) along +x
    T1 = np.eye(4)
    T1[:3, :3], T1[:3, 3] = down, [0.40, -0.30, 0.05]
    T2 = np.eye(4)
    T2[:3, :3] = Rotation.from_euler("x", 30, degrees=True).as_matrix() @ down
    T2[:3, 3] = [0.45, -0.25, 0.06]
    out = offered_grasps([(T1, 0.04, 3, "sq"), (T2, 0.07, 5, "box")])
    assert [g["instance"] for g in out] == [3, 5] and [g["source"] for g in out] == ["sq", "box"]
    assert out[0]["top_down"] == 1.0
    assert out[1]["top_down"] == pytest.approx(np.cos(np.pi / 6), abs=1e-4)
    assert out[0]["closing"] == [1.0, 0.0, 0.0] and out[1]["width"] == 0.07
    np.testing.assert_allclose(out[1]["position"], [0.45, -0.25, 0.06])
    json.dumps(out)  # plain JSON
    # a NaN pose is kept (the controller skips it as unplannable) and written as null
    bad = T1.copy()
    bad[0, 3] = np.nan
    record = _record(1, extra={"offered_grasps": offered_grasps([(bad, 0.04, 3, "sq")])})
    logged = json.loads(record.to_json_line())["extra"]["offered_grasps"][0]
    assert logged["position"][0] is None and logged["position"][1] == -0.3
    with pytest.raises(InvalidInputError, match="4, 4"):
        offered_grasps([(np.eye(3), 0.04, 3, "sq")])


def test_json_lines_round_trip(tmp_path):
    path = tmp_path / "logs" / "picks.jsonl"
    records = [_record(1), _record(2, "failed", reason="empty gripper"), _record(3, "skipped")]
    for r in records:
        append_record(path, r)
    with open(path, "a") as fh:  # a summary line is not a record
        fh.write(json.dumps({"summary": True, "outcome": "done"}) + "\n")
    lines = path.read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(line) for line in lines)
    back = read_records(path)
    assert [r.outcome for r in back] == ["success", "failed", "skipped"]
    assert back[1].reason == "empty gripper"
    assert back[0].timings == TIMES
    assert [r.attempted for r in back] == [True, True, False]


def test_record_validation():
    with pytest.raises(InvalidInputError):
        _record(1, "exploded")
    with pytest.raises(InvalidInputError):
        PickRecord(1, 0, {}, {"perception": 0.0}, "success")
    with pytest.raises(InvalidInputError):
        _record(0)
    # NaN is not valid JSON: written as null
    r = PickRecord(1, 0, {"width": float("nan")}, TIMES, "error")
    assert json.loads(r.to_json_line())["grasp"]["width"] is None


def test_bucket_timings():
    out = bucket_timings(
        [
            ("detect_instances", 0.3),
            ("depth", 0.1),
            ("fitting", 1.2),
            ("planning", 0.4),
            ("total", 9.0),
        ]
    )
    assert out == pytest.approx({"perception": 0.4, "fitting": 1.2, "planning": 0.4})
    assert bucket_timings([("total", 2.0)]) == {"perception": 0.0, "fitting": 0.0, "planning": 2.0}


def test_held_after_close():
    held, gap = held_after_close(float(grp.knuckle_from_gap(0.03)), 0.004)
    assert held and gap == pytest.approx(0.03, abs=1e-6)
    held, gap = held_after_close(grp.KNUCKLE_MAX_RAD, 0.004)
    assert not held and gap < 0.004
    assert placed(2, 3) and not placed(3, 3)


def test_budget_stops():
    state = RunState(Budget(max_attempts=3, max_rounds=10, max_consecutive_failures=2))
    state.record("success")
    state.record("skipped")
    assert state.stop_reason() is None
    state.record("failed")  # two rounds in a row without a placed object
    assert "in a row" in state.stop_reason()
    state = RunState(Budget(max_attempts=2, max_rounds=10, max_consecutive_failures=5))
    state.record("success")
    state.record("failed")
    assert "attempt budget" in state.stop_reason()
    assert state.summary()["gsr"] == pytest.approx(0.5)
    state = RunState(Budget())
    state.finish("bin clear")
    state.finish("other")
    assert state.stop_reason() == "bin clear"
    with pytest.raises(ConfigError):
        Budget(max_attempts=0)
    with pytest.raises(ConfigError):
        Budget(max_no_grasp_in_a_row=0)


def test_repeated_no_grasp_answers_end_the_run_but_a_push_or_an_error_between_does_not():
    state = RunState(Budget(max_consecutive_failures=10, max_no_grasp_in_a_row=2))
    for outcome in ("no_grasp", "pushed", "no_grasp", "error", "no_grasp"):
        state.record(outcome)
        assert state.stop_reason() is None, outcome
    state.record("no_grasp")
    assert state.stop_reason().startswith("no grasp left: 2 planning rounds")


def test_read_until_waits_for_the_count_to_go_up_and_gives_up_at_the_timeout():
    from rgbsq.cell import placed, read_until

    reads = iter([3, 3, 4, 5])
    assert read_until(lambda: next(reads), lambda n: placed(3, n), 5.0, poll_s=0.0) == 4
    started = time.monotonic()
    assert read_until(lambda: 3, lambda n: placed(3, n), 0.3, poll_s=0.05) == 3
    assert 0.3 <= time.monotonic() - started < 2.0


def test_stage_breakdowns_are_kept_apart_from_the_buckets():
    stages = [
        ("perception", 0.5),
        ("perception/wait_for_image", 0.4),
        ("perception/masks", 0.1),
        ("fitting", 1.0),
        ("fitting/refine", 0.7),
        ("fitting/refine", 0.1),
        ("planning", 0.2),
        ("total", 1.8),
    ]
    # the breakdown does not count twice in the buckets
    assert bucket_timings(stages) == pytest.approx(
        {"perception": 0.5, "fitting": 1.0, "planning": 0.2}
    )
    assert stage_details(stages) == pytest.approx(
        {"perception/wait_for_image": 0.4, "perception/masks": 0.1, "fitting/refine": 0.8}
    )
