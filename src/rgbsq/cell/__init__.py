"""ROS-free pick execution: the pick sequence, success checks, budgets and pick logs."""

from rgbsq.cell.config import PickConfig
from rgbsq.cell.outcome import (
    PLACEMENT_SETTLE_S,
    Budget,
    RunState,
    held_after_close,
    placed,
    read_until,
)
from rgbsq.cell.records import (
    OUTCOMES,
    TIME_KEYS,
    PickRecord,
    append_record,
    bucket_timings,
    read_records,
    stage_bucket,
    stage_details,
)
from rgbsq.cell.sequence import (
    POSE_NAMES,
    PickPlan,
    Step,
    UnreachableGraspError,
    place_poses,
    place_spots,
    plan_move,
    plan_pick,
    plan_retreat_up,
    solve_branch,
    top_down_like,
)

__all__ = [
    "OUTCOMES",
    "PLACEMENT_SETTLE_S",
    "POSE_NAMES",
    "TIME_KEYS",
    "Budget",
    "PickConfig",
    "PickPlan",
    "PickRecord",
    "RunState",
    "Step",
    "UnreachableGraspError",
    "append_record",
    "bucket_timings",
    "held_after_close",
    "place_poses",
    "place_spots",
    "placed",
    "plan_move",
    "plan_pick",
    "plan_retreat_up",
    "read_records",
    "read_until",
    "solve_branch",
    "stage_bucket",
    "stage_details",
    "top_down_like",
]
