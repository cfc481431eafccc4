"""Grasp ordering of the RGB-SQ Grasp paper: top-down first, ties broken by the centre of mass.

Candidates are sorted by ``top_down`` (descending). Walking that order, a tie group starts at
the first remaining candidate (score s0) and holds every candidate with score ≥ s0 − ``tol``;
inside a group the candidate closest to its SQ's centre of mass comes first (then the higher
top-down score, then the input index, so the order is deterministic).

With ``com_resolution`` > 0, distances to the centre of mass are compared in steps of that
size, and inside a step the candidate with the smaller ``misalignment`` (the angle between
its contact normals and its closing axis) comes first: on a box, the grasp square to its faces
before one turned onto its edges (the turned one, at the same distance to the centre of mass,
let a cube squeeze out of the pads in the graph evaluation).

An optional ``tier`` (lower first) comes before the centre of mass inside a tie group: the
planner puts grasps that leave the fingers their full opening margin before those that open
the gripper fully for a width within a few millimetres of its stroke (in four graph
evaluations 2 of the 8 such grasps failed, against 1 in 20 of the others: a lying mug closed
end to end at 76 mm, one pad inside its open end, did not reach the target bin).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rgbsq.errors import InvalidInputError


def _keys(
    top_down: np.ndarray,
    com_distance: np.ndarray,
    tier: np.ndarray | None,
    misalignment: np.ndarray | None,
    com_resolution: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The validated sort keys (K,) each: score, com distance, tier, misalignment, com step."""
    s = np.asarray(top_down, dtype=float).reshape(-1)
    d = np.asarray(com_distance, dtype=float).reshape(-1)
    if s.shape != d.shape:
        raise InvalidInputError(f"top_down {s.shape} and com_distance {d.shape} differ in length")
    t = np.zeros(len(s), dtype=int) if tier is None else np.asarray(tier).reshape(-1)
    if t.shape != s.shape:
        raise InvalidInputError(f"tier {t.shape} and top_down {s.shape} differ in length")
    m = np.zeros(len(s)) if misalignment is None else np.asarray(misalignment, dtype=float)
    if m.shape != s.shape:
        raise InvalidInputError(f"misalignment {m.shape} and top_down {s.shape} differ")
    if com_resolution < 0:
        raise InvalidInputError(f"com_resolution must be >= 0, got {com_resolution}")
    d_step = np.floor(d / com_resolution) if com_resolution > 0 else d
    return s, d, t, m, d_step


def rank(
    top_down: np.ndarray,
    com_distance: np.ndarray,
    tol: float,
    tier: np.ndarray | None = None,
    misalignment: np.ndarray | None = None,
    com_resolution: float = 0.0,
) -> np.ndarray:
    """Indices (K,) of the candidates in ranked order (best first); ``tier`` (K,) int, lower
    first inside a tie group (None: all equal); ``misalignment`` (K,) [deg], smaller first
    among centre-of-mass distances [m] in the same ``com_resolution`` step (0: no steps)."""
    s, d, t, m, d_step = _keys(top_down, com_distance, tier, misalignment, com_resolution)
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
    return idx[np.lexsort((idx, -ss, d[idx], m[idx], d_step[idx], t[idx], group))]


def places_in_group(
    top_down: np.ndarray,
    com_distance: np.ndarray,
    tier: np.ndarray | None = None,
    misalignment: np.ndarray | None = None,
    com_resolution: float = 0.0,
) -> np.ndarray:
    """(K,) int: each candidate's place in the order :func:`rank` uses inside a tie group
    (tier, centre-of-mass step, misalignment, centre-of-mass distance, score, index), as if
    all were tied. Of two candidates in the same group, the one with the lower place ranks
    first, whatever the other candidates are (the planner's early stop relies on that)."""
    s, d, t, m, d_step = _keys(top_down, com_distance, tier, misalignment, com_resolution)
    order = np.lexsort((np.arange(len(s)), -s, d, m, d_step, t))
    places = np.empty(len(s), dtype=int)
    places[order] = np.arange(len(s))
    return places


def flagged_last(flags: Sequence[bool]) -> list[int]:
    """Indices 0..K-1 with the flagged ones (``flags`` (K,), e.g. "repeats a failed try")
    moved to the end, order otherwise kept: a retry or a push tries something new first."""
    keep = [i for i, f in enumerate(flags) if not f]
    return keep + [i for i, f in enumerate(flags) if f]
