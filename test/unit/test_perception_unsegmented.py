"""Unsegmented bin content: what no instance cloud carries, without depth-noise specks."""

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.unsegmented import (
    UnsegmentedConfig,
    unsegmented_pixels,
    unsegmented_points,
)

H, W = 120, 160
CAM = CameraIntrinsics(150.0, 150.0, W / 2, H / 2, W, H)
CAMERA_HEIGHT = 0.6
# camera looking straight down at the bin's floor centre: optical z = world -z
T_WORLD_CAMERA = np.array(
    [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, CAMERA_HEIGHT], [0, 0, 0, 1]], dtype=float
)
BIN = BinGeometry(np.eye(4), np.array([0.6, 0.45, 0.2]))


def _scene():
    """Depth of a floor with an instance block, a fragment block, a one-pixel line of
    flying pixels, and a block of an id without a cloud; and the instance mask."""
    depth = np.full((H, W), CAMERA_HEIGHT, dtype=np.float32)
    mask = np.zeros((H, W), dtype=np.int32)
    depth[20:50, 20:60] = CAMERA_HEIGHT - 0.05  # instance 1, 5 cm tall
    mask[20:50, 20:60] = 1
    depth[70:80, 30:42] = CAMERA_HEIGHT - 0.03  # a 10x12 px fragment the masks dropped
    depth[60, 80:140] = CAMERA_HEIGHT - 0.02  # flying pixels along an edge, 1 px wide
    depth[90:105, 100:115] = CAMERA_HEIGHT - 0.04  # instance 2 (too few points: no cloud)
    mask[90:105, 100:115] = 2
    return depth, mask


def test_left_out_fragments_kept_and_flying_pixels_dropped():
    depth, mask = _scene()
    px = unsegmented_pixels(depth, mask, [1], CAM, T_WORLD_CAMERA, BIN)
    assert px[70:80, 30:42].all(), "the dropped fragment is bin content"
    assert px[90:105, 100:115].all(), "an instance without a cloud is still there"
    assert not px[20:50, 20:60].any(), "the instance's own pixels are its cloud's"
    assert not px[60, 80:140].any(), "a 1 px run is depth noise"
    assert px.sum() == 10 * 12 + 15 * 15, "no floor pixel"
    # with instance 2's cloud accounted for, only the fragment is left
    assert unsegmented_pixels(depth, mask, [1, 2], CAM, T_WORLD_CAMERA, BIN).sum() == 120


def test_min_area_and_opening_settings():
    depth, mask = _scene()
    small = UnsegmentedConfig(min_area_px=121)
    assert not unsegmented_pixels(depth, mask, [1, 2], CAM, T_WORLD_CAMERA, BIN, small).any()
    no_opening = UnsegmentedConfig(opening_px=1)
    px = unsegmented_pixels(depth, mask, [1, 2], CAM, T_WORLD_CAMERA, BIN, no_opening)
    assert px[60, 80:140].all(), "without the opening the line is a 60 px group"


def test_points_are_camera_frame_and_empty_without_a_bin():
    depth, mask = _scene()
    depth[72, 33] = np.nan  # no measurement: no point
    pts = unsegmented_points(depth, mask, [1, 2], CAM, T_WORLD_CAMERA, BIN)
    px = unsegmented_pixels(depth, mask, [1, 2], CAM, T_WORLD_CAMERA, BIN)
    assert not px[72, 33] and 100 < px.sum() < 120
    assert pts.dtype == np.float32 and pts.shape == (px.sum(), 3)
    np.testing.assert_allclose(pts[:, 2], CAMERA_HEIGHT - 0.03, atol=1e-6)
    u = CAM.project(pts)[:, 0]
    assert u.min() >= 30 - 0.5 and u.max() <= 41 + 0.5
    assert unsegmented_points(depth, mask, [1], CAM, None, BIN).shape == (0, 3)
    assert unsegmented_points(depth, mask, [1], CAM, T_WORLD_CAMERA, None).shape == (0, 3)


def test_bad_input_is_refused():
    depth, mask = _scene()
    with pytest.raises(PerceptionInputError):
        unsegmented_pixels(depth, mask[:-1], [1], CAM, T_WORLD_CAMERA, BIN)
    with pytest.raises(PerceptionInputError):
        unsegmented_pixels(depth, mask, [1], CAM, np.eye(3), BIN)
    with pytest.raises(ConfigError):
        UnsegmentedConfig(opening_px=0)
    with pytest.raises(ConfigError):
        UnsegmentedConfig(floor_margin=-0.01)
