"""Perception on simulator frames: geometric masks vs ground truth, clouds, every backend path."""

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("open3d")

from rgbsq.perception.clouds import extract_instance_clouds
from rgbsq.perception.masks_geometric import (
    GeometricMaskConfig,
    geometric_instance_mask,
)
from rgbsq.perception.metrics import score_instance_masks
from rgbsq.perception.pipeline import PerceptionPipeline
from rgbsq.perception.sim_frames import cell_frames

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def frames():
    return list(cell_frames(SEEDS, n_objects=15))


def _score(frames, depth_of, cfg):
    ious = []
    for f in frames:
        mask = geometric_instance_mask(
            f.rgb, depth_of(f), f.intrinsics, f.T_world_camera, f.bin_geometry, cfg
        )
        ious += list(
            score_instance_masks(mask, f.segmentation, f.ids_visible_over(0.5)).ious.values()
        )
    return float(np.mean(ious)), len(ious)


def test_geometric_masks_miou_on_packed_scenes(frames):
    miou, n = _score(frames, lambda f: f.depth, GeometricMaskConfig())
    print(f"geometric mIoU (ideal depth, >50% visible, {n} objects): {miou:.3f}")
    assert n >= 30
    assert miou >= 0.8


@pytest.fixture(scope="module")
def tof_frames():
    return list(cell_frames(SEEDS, n_objects=15, depth_model="tof"))


def test_geometric_masks_with_tof_depth(tof_frames):
    """The cell's ToF model: noise, flying pixels, holes and dropouts on shiny objects."""
    miou, _ = _score(tof_frames, lambda f: f.depth, GeometricMaskConfig.for_noisy_depth())
    print(f"geometric mIoU (tof depth): {miou:.3f}")
    assert miou >= 0.75


def test_masks_drop_floor_and_walls(frames):
    f = frames[0]
    mask = geometric_instance_mask(f.rgb, f.depth, f.intrinsics, f.T_world_camera, f.bin_geometry)
    background = f.segmentation == 0  # bin, table
    assert (mask[background] > 0).mean() < 0.01
    assert mask.dtype == np.int32 and mask.shape == f.depth.shape


def test_pipeline_sensor_ground_truth_clouds_lie_on_objects(frames):
    f = frames[1]
    pipe = PerceptionPipeline.from_names("sensor", "ground_truth", bin_geometry=f.bin_geometry)
    res = pipe.process(
        f.rgb, f.intrinsics, f.T_world_camera, f.depth, f.segmentation, stamp=("t", 1)
    )
    assert res.overlay.shape == f.rgb.shape and res.overlay.dtype == np.uint8
    assert res.clouds and all(c.stamp == ("t", 1) for c in res.clouds)
    for c in res.clouds:
        assert c.points_camera.dtype == np.float32 and c.points_camera.shape[1] == 3
        assert c.num_points >= 50 and c.mask_area == int((f.segmentation == c.instance_id).sum())
        pts_b = f.bin_geometry.to_bin(c.points_camera, f.T_world_camera)
        assert pts_b[:, 2].min() > 0.003  # no floor points
    # clouds of the geometric backend match the ground-truth instances they overlap
    geo = PerceptionPipeline.from_names("sensor", "geometric", bin_geometry=f.bin_geometry)
    res_g = geo.process(f.rgb, f.intrinsics, f.T_world_camera, f.depth)
    assert abs(len(res_g.clouds) - len(res.clouds)) <= 4
    assert set(res.timings_s) == {"depth", "masks", "clouds", "unsegmented", "overlay"}


def test_cloud_extraction_counts_valid_pixels(frames):
    f = frames[2]
    depth = f.depth.copy()
    depth[::7, ::5] = np.nan
    clouds = extract_instance_clouds(depth, f.segmentation, f.intrinsics, min_points=1)
    for c in clouds:
        m = f.segmentation == c.instance_id
        assert c.num_points == int((m & np.isfinite(depth)).sum())
    big = extract_instance_clouds(depth, f.segmentation, f.intrinsics, min_points=10**9)
    assert big == []
