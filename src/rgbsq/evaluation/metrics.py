"""Scene and run figures of a pick evaluation from the controller's JSON-line pick logs.

GSR = successful picks / attempted picks; clearance = objects placed in the target bin / objects
dropped in the source bin; SQ errors (mRE [deg], mTE [mm], mCD [mm²], :mod:`rgbsq.metrics`) of
the first planning round of each scene (the full packed bin), each fitted SQ matched to the
ground truth by nearest centre (Hungarian, at most ``max_match_m`` apart); time per pick is the
mean of the attempted picks' perception / fitting / planning [wall s] and motion [robot s];
``plan_wait_s`` is the mean wall time an attempted pick's round waited for its plan (less than
the three stages when the controller asked for it while placing the object before).

The seed paper's GSR (Sec. IV-A: "successfully picked, transported, and placed objects" over "the
total number of objects in the scene") is our clearance; our GSR divides by attempts instead.
Both come with a 95 % Wilson score interval (``*_ci95``), so that runs and planners with few
attempts (a cautious baseline) can be compared honestly.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import binomtest

from rgbsq.cell.attribution import target_object_name
from rgbsq.cell.records import TIME_KEYS, PickRecord
from rgbsq.metrics import sq_errors
from rgbsq.sq import Superquadric


def _sq(d: Mapping[str, Any]) -> Superquadric:
    return Superquadric.from_dict(
        {k: d[k] for k in ("scales", "shapes", "rotation", "translation")}
    )


def match_by_centre(
    fitted: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]], max_match_m: float
) -> list[tuple[int, int]]:
    """Index pairs (fitted, truth) minimising the summed centre distance, each < max_match_m."""
    if not fitted or not truth:
        return []
    a = np.array([f["translation"] for f in fitted], dtype=float)
    b = np.array([t["translation"] for t in truth], dtype=float)
    cost = np.linalg.norm(a[:, None] - b[None], axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < max_match_m]


def sq_scene_errors(
    records: Sequence[PickRecord], max_match_m: float = 0.05, n_points: int = 2000
) -> dict[str, Any]:
    """mRE/mTE/mCD of the first round that has both a fitted scene and ground truth."""
    for r in records:
        truth = r.extra.get("ground_truth") or []
        if r.scene and truth and not r.extra.get("oracle"):
            pairs = match_by_centre(r.scene, truth, max_match_m)
            errs = [sq_errors(_sq(r.scene[i]), _sq(truth[j]), n_points) for i, j in pairs]
            if not errs:
                break
            return {
                "mre_deg": float(np.mean([e.mre_deg for e in errs])),
                "mte_mm": float(np.mean([e.mte_mm for e in errs])),
                "mcd_mm2": float(np.mean([e.mcd_mm2 for e in errs])),
                "sq_matched": len(errs),
                "sq_fitted": len(r.scene),
                "sq_truth": len(truth),
            }
    return {"mre_deg": None, "mte_mm": None, "mcd_mm2": None, "sq_matched": 0}


def time_per_pick(records: Sequence[PickRecord]) -> dict[str, float | None]:
    picks = [r for r in records if r.attempted]
    if not picks:
        return dict.fromkeys(TIME_KEYS)
    return {k: float(np.mean([r.timings[k] for r in picks])) for k in TIME_KEYS}


def plan_wait(records: Sequence[PickRecord]) -> dict[str, float | int | None]:
    """Mean wall time the attempted picks' rounds waited for their plan [s] (None without
    records of it) and how many of those plans were asked for during the place before."""
    waits = [r for r in records if r.attempted and r.extra.get("plan_wait_s") is not None]
    return {
        "plan_wait_s": float(np.mean([r.extra["plan_wait_s"] for r in waits])) if waits else None,
        "plans_sent_ahead": sum(bool(r.extra.get("plan_sent_ahead")) for r in waits),
    }


def scene_figures(
    records: Sequence[PickRecord], summary: Mapping[str, Any] | None, n_objects: int
) -> dict[str, Any]:
    """Per-scene figures; ``summary`` is the controller's summary line (None if it never ended)."""
    attempts = sum(r.attempted for r in records)
    picks = sum(r.outcome == "success" for r in records)
    placed = (summary or {}).get("target_count")
    placed = picks if placed is None else int(placed)
    dropped = (summary or {}).get("objects_at_start") or n_objects
    out = {
        "objects": int(dropped),
        "picks": int(picks),
        "attempts": int(attempts),
        "rounds": len(records),
        "pushes": sum(r.outcome == "pushed" for r in records),
        "placed": placed,
        "gsr": picks / attempts if attempts else None,
        "clearance": placed / dropped if dropped else None,
        "time_per_pick_s": time_per_pick(records),
        **plan_wait(records),
        "stop_reason": (summary or {}).get("stop_reason", "controller did not finish"),
        "left_in_source_bin": list((summary or {}).get("left_in_source_bin") or []),
    }
    out.update(sq_scene_errors(records))
    return out


def wilson_ci95(successes: int, trials: int) -> list[float] | None:
    """95 % Wilson score interval [low, high] of ``successes`` / ``trials`` (None for 0 trials)."""
    if trials <= 0:
        return None
    ci = binomtest(int(successes), int(trials)).proportion_ci(0.95, method="wilson")
    return [float(ci.low), float(ci.high)]


def overall(scenes: Sequence[Mapping[str, Any]], records: Sequence[PickRecord]) -> dict[str, Any]:
    """Run figures: GSR and clearance pooled over scenes, SQ errors averaged over scenes."""
    attempts = sum(s["attempts"] for s in scenes)
    picks = sum(s["picks"] for s in scenes)
    objects = sum(s["objects"] for s in scenes)
    placed = sum(s["placed"] for s in scenes)

    def mean_of(key: str) -> float | None:
        vals = [s[key] for s in scenes if s.get(key) is not None]
        return float(np.mean(vals)) if vals else None

    return {
        "gsr": picks / attempts if attempts else None,
        "gsr_ci95": wilson_ci95(picks, attempts),
        "clearance": placed / objects if objects else None,
        "clearance_ci95": wilson_ci95(min(placed, objects), objects),
        "pushes": sum(int(s.get("pushes", 0)) for s in scenes),
        "mre_deg": mean_of("mre_deg"),
        "mte_mm": mean_of("mte_mm"),
        "mcd_mm2": mean_of("mcd_mm2"),
        "picks": picks,
        "attempts": attempts,
        "objects": objects,
        "placed": placed,
        "time_per_pick_s": time_per_pick(records),
        **plan_wait(records),
    }


def failure_kind(reason: str) -> str:
    """A failure reason without its figures, for counting: "nothing held after closing (gap
    0.0 mm)" -> "nothing held after closing"; numbers left outside brackets become "#"."""
    text = re.sub(r"\s*\([^)]*\)", "", reason)
    text = re.sub(r"[-+]?\d+(?:\.\d+)?", "#", text).strip()
    return text or "unknown"


def picks_by_object(
    records: Sequence[PickRecord], left_in_source_bin: Sequence[str] = ()
) -> dict[str, dict[str, Any]]:
    """Pick figures per true object name (simulation): {name: {"attempts", "picks",
    "failures": {failure_kind: count}, "left": count}}, sorted by name.

    A pick's object is ``extra["target_object"]`` (the controller's attribution of the grasp to
    a true object, :func:`rgbsq.cell.attribution.object_at_grasp`); attempts it could not
    attribute count under "unattributed". ``left_in_source_bin``: the names still in the source
    bin when each scene ended (all scenes together).
    """
    table: dict[str, dict[str, Any]] = {}

    def row(name: str) -> dict[str, Any]:
        return table.setdefault(name, {"attempts": 0, "picks": 0, "failures": {}, "left": 0})

    for r in records:
        if not r.attempted:
            continue
        entry = row(target_object_name(r.extra) or "unattributed")
        entry["attempts"] += 1
        if r.outcome == "success":
            entry["picks"] += 1
        else:
            kind = failure_kind(r.reason)
            entry["failures"][kind] = entry["failures"].get(kind, 0) + 1
    for name in left_in_source_bin:
        row(str(name))["left"] += 1
    return dict(sorted(table.items()))


def picks_by_source(records: Sequence[PickRecord]) -> dict[str, dict[str, int]]:
    """Attempts and successful picks per grasp source ({source: {"attempts", "picks"}}, sorted):
    "sq", "cloud" (the SQ planner's fallback read off the measured cloud), "box" (its fallback
    on the cloud's box) or a baseline's name,
    from each record's ``grasp["source"]`` ("unknown" where the planner did not say)."""
    table: dict[str, dict[str, int]] = {}
    for r in records:
        if not r.attempted:
            continue
        entry = table.setdefault(
            str(r.grasp.get("source") or "unknown"), {"attempts": 0, "picks": 0}
        )
        entry["attempts"] += 1
        entry["picks"] += int(r.outcome == "success")
    return dict(sorted(table.items()))
