"""Which fitted object the unsegmented bin content belongs to."""

import numpy as np

from rgbsq.grasping.unsegmented import unsegmented_owners
from rgbsq.sq import Superquadric

VOXEL, ATTACH, OVER = 0.005, 0.008, 0.010


def _box(lo, hi, step=0.002) -> np.ndarray:
    """Points (N, 3) filling the axis-aligned box lo..hi [m]."""
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _plate(centre=(0.0, 0.0)) -> Superquadric:
    """The inner floor of a U-channel standing open side up: 50 x 40 x 4 mm on the bin floor."""
    return Superquadric(
        np.array([0.025, 0.02, 0.002]),
        np.array([0.1, 0.1]),
        np.eye(3),
        np.array([centre[0], centre[1], 0.006]),
    )


def test_walls_standing_on_the_plate_rim_belong_to_it():
    plate = _plate()
    # two 6 mm walls 30 mm tall just outside the plate's long sides (y = +-20 mm)
    walls = np.concatenate(
        [_box((-0.025, 0.020, 0.006), (0.025, 0.026, 0.036)),
         _box((-0.025, -0.026, 0.006), (0.025, -0.020, 0.036))]
    )  # fmt: skip
    owner = unsegmented_owners(walls, [plate], VOXEL, ATTACH, OVER)
    assert np.all(owner == 0)
    # without the rule for pieces standing on an SQ, only the wall feet near the plate join
    feet_only = unsegmented_owners(walls, [plate], VOXEL, ATTACH, 0.0)
    assert 0 < np.mean(feet_only == 0) < 0.5


def test_an_object_beside_the_target_stays_an_obstacle():
    plate = _plate()
    # a missed box 15-45 mm beyond the plate's +x end, as tall as the walls
    missed = _box((0.040, -0.02, 0.004), (0.070, 0.02, 0.036))
    owner = unsegmented_owners(missed, [plate], VOXEL, ATTACH, OVER)
    assert np.all(owner == -1)
    # a box touching the plate's end: its points within 8 mm of the plate are fringe, the
    # piece as a whole stands beside it and stays an obstacle
    touching = _box((0.027, -0.02, 0.004), (0.057, 0.02, 0.036))
    owner = unsegmented_owners(touching, [plate], VOXEL, ATTACH, OVER)
    assert 0 < np.mean(owner == 0) < 0.5


def test_each_piece_goes_to_the_object_it_stands_on():
    a, b = _plate((0.0, 0.0)), _plate((0.2, 0.0))
    on_b = _box((0.19, -0.005, 0.02), (0.21, 0.005, 0.03))
    on_a = _box((-0.01, -0.005, 0.02), (0.01, 0.005, 0.03))
    owner = unsegmented_owners(np.concatenate([on_a, on_b]), [a, b], VOXEL, ATTACH, OVER)
    np.testing.assert_array_equal(owner, [0] * len(on_a) + [1] * len(on_b))
    assert unsegmented_owners(np.zeros((0, 3)), [a], VOXEL, ATTACH, OVER).shape == (0,)
    assert np.all(unsegmented_owners(on_a, [], VOXEL, ATTACH, OVER) == -1)
