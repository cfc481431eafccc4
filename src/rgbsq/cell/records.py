"""Pick logs: one frozen :class:`PickRecord` per attempt, written as one JSON object per line."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rgbsq.errors import InvalidInputError

#: outcomes of one pick record
OUTCOMES = ("success", "failed", "skipped", "no_grasp", "error", "pushed")
#: the four time buckets of a pick [s]; motion is robot seconds (trajectory durations)
TIME_KEYS = ("perception", "fitting", "planning", "motion")


def stage_bucket(stage: str) -> str:
    """Which of TIME_KEYS a planner stage name belongs to (perception, fitting or planning)."""
    s = stage.lower()
    if any(k in s for k in ("percep", "depth", "mask", "detect", "camera", "image", "segment")):
        return "perception"
    if "fit" in s:
        return "fitting"
    return "planning"


def bucket_timings(stages: Iterable[tuple[str, float]]) -> dict[str, float]:
    """Sum (stage, seconds) pairs into perception / fitting / planning [s]. A stage named
    'total' is ignored when other stages are present (it would count twice), and so are
    breakdowns of another stage, named ``parent/stage`` (:func:`stage_details`)."""
    stages = [(str(n), float(s)) for n, s in stages if "/" not in str(n)]
    named = [(n, s) for n, s in stages if n.lower() != "total"]
    out = {"perception": 0.0, "fitting": 0.0, "planning": 0.0}
    for name, seconds in named or stages:
        out["planning" if name.lower() == "total" else stage_bucket(name)] += seconds
    return out


def stage_details(stages: Iterable[tuple[str, float]]) -> dict[str, float]:
    """The ``parent/stage`` breakdown entries of (stage, seconds) pairs, e.g.
    ``{"perception/wait_for_image": 0.4, "fitting/refine": 0.6}`` [s] (repeats summed)."""
    out: dict[str, float] = {}
    for name, seconds in stages:
        if "/" in str(name):
            out[str(name)] = out.get(str(name), 0.0) + float(seconds)
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


@dataclass(frozen=True)
class PickRecord:
    """One pick attempt (or a skipped / failed planning round, or a push when no grasp was left:
    outcome "pushed", not a pick attempt; ``extra["push"]`` describes it).

    attempt: 1-based counter of planning rounds in the run; instance: target instance id (0 =
    unknown); grasp: {"position": [x, y, z] m, "quaternion_xyzw", "width" m, "approach"} in the
    world frame, "flipped", "source" (the candidate's origin: "sq", "cloud", "box" or a
    baseline's name), or {}; timings: seconds per TIME_KEYS; outcome: one of OUTCOMES; reason: why
    (empty on success); scene: the SQ scene the grasp was planned on (Superquadric.to_dict()
    entries with "instance_id"), or []; extra: anything else (gap after close, bin counts, the
    image file the grasp was planned from).
    """

    attempt: int
    instance: int
    grasp: Mapping[str, Any]
    timings: Mapping[str, float]
    outcome: str
    reason: str = ""
    scene: tuple[Mapping[str, Any], ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise InvalidInputError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")
        missing = [k for k in TIME_KEYS if k not in self.timings]
        if missing:
            raise InvalidInputError(f"timings lack {missing}; need all of {TIME_KEYS}")
        if self.attempt < 1:
            raise InvalidInputError(f"attempt must be >= 1, got {self.attempt}")

    @property
    def attempted(self) -> bool:
        """True when the arm actually tried to pick (success or failed after moving)."""
        return self.outcome in ("success", "failed")

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(dataclasses.asdict(self))

    def to_json_line(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PickRecord:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise InvalidInputError(f"unknown PickRecord keys {sorted(unknown)}")
        kwargs = dict(data)
        kwargs["scene"] = tuple(kwargs.get("scene", ()))
        return cls(**kwargs)


def offered_grasps(candidates: Iterable[tuple[Any, float, int, str]]) -> list[dict[str, Any]]:
    """The planner's ranked grasps as a pick record keeps them (``extra["offered_grasps"]``,
    best first), so a log shows what else the controller could have tried.

    candidates: (T_world_tcp (4, 4), width [m], instance id, source) each, as PlanGrasp
    returned them. Each entry: instance, source, width [m], position [m] (world), approach
    and closing (the TCP's z and x axes, unit, world) and top_down (−approach·z, the ranking's
    score). A pose with NaN entries is kept as it came (the record writes them as null, and the
    controller skips such a grasp as unplannable), so the log shows the bad answer."""
    out = []
    for T, width, instance, source in candidates:
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise InvalidInputError(f"a grasp pose must be a (4, 4) matrix, got {T.shape}")
        out.append(
            {
                "instance": int(instance),
                "source": str(source),
                "width": round(float(width), 5),
                "position": np.round(T[:3, 3], 5).tolist(),
                "approach": np.round(T[:3, 2], 4).tolist(),
                "closing": np.round(T[:3, 0], 4).tolist(),
                "top_down": round(float(-T[2, 2]), 4),
            }
        )
    return out


def append_record(path: str | Path, record: PickRecord) -> None:
    """Append one JSON line to ``path`` (created with its folder if needed), flushed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(record.to_json_line() + "\n")
        fh.flush()


def read_records(path: str | Path) -> list[PickRecord]:
    """All PickRecords of a JSON-lines file (lines that are not records, e.g. a summary with
    "summary": true, are skipped)."""
    records = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        data = json.loads(line)
        if isinstance(data, dict) and "outcome" in data and not data.get("summary"):
            records.append(PickRecord.from_dict(data))
    return records
