"""Geometric masks: a steep continuous side stays with its object; occluding edges still cut."""

from __future__ import annotations

import numpy as np

from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.masks_geometric import GeometricMaskConfig, geometric_instance_mask

CAM = CameraIntrinsics(600.0, 600.0, 79.5, 59.5, 160, 120)


def _scene() -> np.ndarray:
    """Depth (H, W) [m]: floor at 0.70; object A's flat top at 0.60 (columns 40-69) whose side
    falls away steeply to the floor, 4.5 mm per pixel (columns 70-91); object B's top at 0.63
    (columns 20-39), an isolated 30 mm step below A's top."""
    depth = np.full((CAM.height, CAM.width), 0.70, np.float32)
    rows = slice(30, 90)
    depth[rows, 40:70] = 0.60
    depth[rows, 70:92] = 0.60 + 0.0045 * np.arange(1, 23, dtype=np.float32)
    depth[rows, 20:40] = 0.63
    return depth


def test_steep_side_joins_its_top_and_occluding_edge_still_splits():
    depth = _scene()
    rgb = np.full((CAM.height, CAM.width, 3), 128, np.uint8)
    cfg = GeometricMaskConfig(min_area_px=50)
    mask = geometric_instance_mask(rgb, depth, CAM, cfg=cfg)
    top_a, side_a, top_b = mask[60, 55], mask[60, 60 + 20], mask[60, 30]
    assert top_a > 0 and top_b > 0 and top_a != top_b
    assert side_a == top_a, "the steep side was cut off its object's top"
    side = mask[30:90, 72:88]
    assert (side == top_a).mean() > 0.9
    # every large step a boundary (the old rule): the side is lost to its top
    old = geometric_instance_mask(
        rgb, depth, CAM, cfg=GeometricMaskConfig(min_area_px=50, jump_ratio=0)
    )
    assert (old[30:90, 72:88] == old[60, 55]).mean() < 0.5
