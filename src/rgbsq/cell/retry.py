"""Do not try the same failed grasp again first.

Perception numbers its instances anew in every image, so "skip the object that just failed" by
instance id does not follow the object. A failed grasp is remembered instead by where the TCP
closed and along which axis; the next round's candidates that would close there again (centre
within ``radius``, closing axis within ``max_turn_deg``, either sign: the pads are symmetric) go
after the others. Measured in an ideal run: one lying cup failed three times in a row, twice with
centres 1.3 cm apart and the same closing axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rgbsq.grasping.ranking import flagged_last


@dataclass(frozen=True)
class FailedGrasp:
    """A grasp that did not deliver its object: TCP centre (3,) [m, world] and closing axis (3,)
    (the TCP's x column, unit)."""

    position: tuple[float, float, float]
    closing: tuple[float, float, float]

    @classmethod
    def from_tcp(cls, T_world_tcp: np.ndarray) -> FailedGrasp:
        T = np.asarray(T_world_tcp, dtype=float)
        axis = T[:3, 0] / max(float(np.linalg.norm(T[:3, 0])), 1e-12)
        return cls(tuple(float(v) for v in T[:3, 3]), tuple(float(v) for v in axis))


def repeats_failed(
    T_world_tcp: np.ndarray,
    failed: Sequence[FailedGrasp],
    radius: float = 0.02,
    max_turn_deg: float = 30.0,
) -> bool:
    """Whether the TCP pose (4, 4) would close where and how one of ``failed`` did."""
    T = np.asarray(T_world_tcp, dtype=float)
    axis = T[:3, 0] / max(float(np.linalg.norm(T[:3, 0])), 1e-12)
    cos_max = math.cos(math.radians(max_turn_deg))
    return any(
        float(np.linalg.norm(T[:3, 3] - np.asarray(f.position))) <= radius
        and abs(float(np.dot(axis, np.asarray(f.closing)))) >= cos_max
        for f in failed
    )


def untried_first(
    poses: Sequence[np.ndarray], failed: Sequence[FailedGrasp], **kwargs: float
) -> list[int]:
    """Indices of ``poses`` (TCP poses (4, 4), best first) with the repeats of ``failed`` moved
    to the end, order otherwise kept; ``kwargs``: :func:`repeats_failed`'s tolerances."""
    return flagged_last([repeats_failed(T, failed, **kwargs) for T in poses])
