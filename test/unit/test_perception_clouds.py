"""Instance clouds keep bin contents and drop what is only seen above the rim outside the bin."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.clouds import extract_instance_clouds
from rgbsq.perception.errors import PerceptionInputError

CAM = CameraIntrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
# optical frame 0.7 m above the bin floor's centre, looking straight down
T_WORLD_CAMERA = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.7], [0, 0, 0, 1.0]])
BIN = BinGeometry(np.eye(4), [0.40, 0.30, 0.15])


def _pixel(x: float, y: float, depth: float) -> tuple[int, int]:
    """Pixel (v, u) of world (x, y) seen at ``depth`` [m]."""
    return round(CAM.cy - y * CAM.fy / depth), round(CAM.cx + x * CAM.fx / depth)


def _scene() -> tuple[np.ndarray, np.ndarray]:
    depth = np.full((CAM.height, CAM.width), 0.7, np.float32)  # the floor
    mask = np.zeros(depth.shape, np.int32)
    # 1: a block on the floor in the middle, top 6 cm above the floor
    v0, u0 = _pixel(-0.05, 0.04, 0.64)
    v1, u1 = _pixel(0.05, -0.04, 0.64)
    depth[v0:v1, u0:u1], mask[v0:v1, u0:u1] = 0.64, 1
    # 2: something 5 cm above the rim, just outside the bin's corner (the arm's shoulder)
    v0, u0 = _pixel(0.205, 0.18, 0.50)
    v1, u1 = _pixel(0.235, 0.155, 0.50)
    depth[v0:v1, u0:u1], mask[v0:v1, u0:u1] = 0.50, 2
    # 3: a plate leaning over the rim at x = +0.2 m: most of it over the floor
    v0, u0 = _pixel(0.14, -0.02, 0.54)
    v1, u1 = _pixel(0.22, -0.06, 0.54)
    depth[v0:v1, u0:u1], mask[v0:v1, u0:u1] = 0.54, 3
    return depth, mask


def test_instances_seen_only_outside_the_bin_footprint_are_dropped():
    depth, mask = _scene()
    kept = extract_instance_clouds(depth, mask, CAM, T_WORLD_CAMERA, BIN, min_points=20)
    assert [c.instance_id for c in kept] == [1, 3]
    everything = extract_instance_clouds(
        depth, mask, CAM, T_WORLD_CAMERA, BIN, min_points=20, min_footprint_fraction=0.0
    )
    assert [c.instance_id for c in everything] == [1, 2, 3]


def test_footprint_fraction_out_of_range_is_refused():
    depth, mask = _scene()
    with pytest.raises(PerceptionInputError, match="min_footprint_fraction"):
        extract_instance_clouds(depth, mask, CAM, T_WORLD_CAMERA, BIN, min_footprint_fraction=2)
