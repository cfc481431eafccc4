"""A failed grasp is tried again only after the other candidates."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from rgbsq.cell.retry import FailedGrasp, repeats_failed, untried_first


def _top_down(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    """TCP pose (4, 4): approach straight down, closing axis at ``yaw_deg`` about world z."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("zx", [yaw_deg, 180.0], degrees=True).as_matrix()
    T[:3, 3] = (x, y, z)
    return T


def test_a_grasp_closing_at_the_same_place_and_axis_is_a_repeat():
    failed = [FailedGrasp.from_tcp(_top_down(0.497, -0.230, 0.031, 10.0))]
    # 1.3 cm away, 5 degrees turned (the measured case), and the flipped closing axis too
    assert repeats_failed(_top_down(0.486, -0.237, 0.031, 5.0), failed)
    assert repeats_failed(_top_down(0.486, -0.237, 0.031, 185.0), failed)
    # elsewhere, or across the other axis of the same object: not a repeat
    assert not repeats_failed(_top_down(0.530, -0.230, 0.031, 10.0), failed)
    assert not repeats_failed(_top_down(0.497, -0.230, 0.031, 100.0), failed)
    assert not repeats_failed(_top_down(0.497, -0.230, 0.031, 10.0), [])


def test_untried_candidates_keep_their_order_ahead_of_the_repeats():
    failed = [FailedGrasp.from_tcp(_top_down(0.5, -0.2, 0.03, 0.0))]
    poses = [
        _top_down(0.5, -0.2, 0.03, 0.0),  # the failed grasp again
        _top_down(0.4, -0.3, 0.03, 0.0),  # another object
        _top_down(0.505, -0.2, 0.03, 10.0),  # the failed grasp, nudged
        _top_down(0.5, -0.2, 0.03, 90.0),  # same object, other axis
    ]
    assert untried_first(poses, failed) == [1, 3, 0, 2]
    assert untried_first(poses, []) == [0, 1, 2, 3]
