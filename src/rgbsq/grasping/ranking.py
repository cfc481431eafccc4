"""Grasp ordering of the RGB-SQ Grasp paper: top-down first, ties broken by the centre of mass.

Candidates are sorted by ``top_down`` (descending). Walking that order, a tie group starts at
the first remaining candidate (score s0) and holds every candidate with score ≥ s0 − ``tol``;
inside a group the candidate closest to its SQ's centre of mass comes first (then the higher
top-down score, then the input index, so the order is deterministic).

An optional ``tier`` (lower first) comes before the centre of mass inside a tie group: the
planner puts grasps that leave the fingers their full opening margin before those that open
the gripper fully for a width within a few millimetres of its stroke (in the graph evaluation
those were the grasps that failed: a lying mug closed end to end at 76 mm, one pad inside its
open end, hung on the finger at the release; cups closed at 77–79 mm slipped).
"""

from __future__ import annotations

import numpy as np

from rgbsq.errors import InvalidInputError


def rank(
    top_down: np.ndarray,
    com_distance: np.ndarray,
    tol: float,
    tier: np.ndarray | None = None,
) -> np.ndarray:
    """Indices (K,) of the candidates in ranked order (best first); ``tier`` (K,) int, lower
    first inside a tie group (None: all equal)."""
    s = np.asarray(top_down, dtype=float).reshape(-1)
    d = np.asarray(com_distance, dtype=float).reshape(-1)
    if s.shape != d.shape:
        raise InvalidInputError(f"top_down {s.shape} and com_distance {d.shape} differ in length")
    t = np.zeros(len(s), dtype=int) if tier is None else np.asarray(tier).reshape(-1)
    if t.shape != s.shape:
        raise InvalidInputError(f"tier {t.shape} and top_down {s.shape} differ in length")
    if tol < 0:
        raise InvalidInputError(f"tol must be >= 0, got {tol}")
    order = np.lexsort((np.arange(len(s)), -s))  # by score desc, stable
    group = np.zeros(len(s), dtype=int)
    g, start = 0, 0
    ss = s[order]
    while start < len(ss):
        end = int(np.searchsorted(-ss, -(ss[start] - tol), side="right"))
        group[start:end] = g
        g += 1
        start = max(end, start + 1)
    idx = order
    return idx[np.lexsort((idx, -ss, d[idx], t[idx], group))]
