"""Which true object a pick went for (simulation and evaluation only).

The planner names its targets by perception instance ids, which mean nothing to the simulator.
To say in a pick log that round 4 dropped *the small mug*, the grasp centre is matched to the
ground-truth SQ whose surface is nearest to it (distance 0 inside an SQ): a grasp centre lies
between the pads, inside or on the object it closes on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rgbsq.sq import Superquadric

#: a grasp centre farther than this from every true SQ surface is attributed to no object [m]
MAX_ATTRIBUTION_M = 0.03


def object_at_grasp(
    position_world: Sequence[float],
    truth: Sequence[Mapping[str, Any]],
    max_distance_m: float = MAX_ATTRIBUTION_M,
) -> dict[str, Any] | None:
    """The true object a grasp centre belongs to, or None.

    position_world: (3,) grasp centre [m], world frame. truth: ground-truth SQ dicts in the world
    frame (Superquadric.to_dict() keys plus "instance_id" and, when the simulator names them,
    "object_name"). Returns {"instance_id", "object_name", "distance_m"} of the SQ with the
    smallest radial distance from the centre to its surface (0 inside; ties: nearest centre),
    when that distance is at most ``max_distance_m``.
    """
    p = np.asarray(position_world, dtype=float).reshape(1, 3)
    if not truth or not np.all(np.isfinite(p)):
        return None
    best = None
    for entry in truth:
        sq = Superquadric.from_dict(entry)
        surface = max(float(sq.radial_distance(p)[0]), 0.0)
        centre = float(np.linalg.norm(sq.translation - p[0]))
        key = (surface, centre)
        if best is None or key < best[0]:
            best = (key, entry)
    (surface, _), entry = best
    if surface > max_distance_m:
        return None
    return {
        "instance_id": int(entry.get("instance_id", 0)),
        "object_name": str(entry.get("object_name", "")),
        "distance_m": surface,
    }


def target_object_name(extra: Mapping[str, Any]) -> str | None:
    """The true object's name a pick record's ``extra`` attributes its grasp to, or None."""
    return ((extra or {}).get("target_object") or {}).get("object_name") or None
