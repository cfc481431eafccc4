"""Every depth and mask backend runs through the perception pipeline on a simulator frame.

The model backends use tiny randomly initialised Depth Pro / Depth Anything / SAM 2 models
(real loading and inference code; the outputs carry no meaning), so the checks are on shapes,
units and the contract of the outputs; mask quality is tested for the geometric backend
elsewhere (test_perception_sim.py).
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from rgbsq.perception.pipeline import PerceptionPipeline  # noqa: E402
from rgbsq.perception.sim_frames import cell_frames  # noqa: E402
from rgbsq.perception.tiny_models import (  # noqa: E402
    save_tiny_depth_anything,
    save_tiny_depth_pro,
    save_tiny_sam2,
)

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def frame():
    return next(iter(cell_frames([1], n_objects=6)))


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    return {
        "depth_pro": save_tiny_depth_pro(tmp_path_factory.mktemp("depth_pro")),
        "depth_anything": save_tiny_depth_anything(tmp_path_factory.mktemp("depth_anything")),
        "sam2": save_tiny_sam2(tmp_path_factory.mktemp("sam2")),
    }


@pytest.mark.parametrize(
    ("depth", "masks"),
    [
        ("sensor", "geometric"),
        ("sensor", "ground_truth"),
        ("depth_pro", "geometric"),
        ("depth_anything", "geometric"),
        ("sensor", "sam2"),
    ],
)
def test_backend_on_a_simulator_frame(frame, weights, depth, masks):
    depth_kwargs = {"weights_dir": weights[depth]} if depth in weights else {}
    mask_kwargs = {"weights_dir": weights["sam2"]} if masks == "sam2" else {}
    pipeline = PerceptionPipeline.from_names(
        depth, masks, depth_kwargs, mask_kwargs, bin_geometry=frame.bin_geometry
    )
    result = pipeline.process(
        frame.rgb,
        frame.intrinsics,
        frame.T_world_camera,
        sensor_depth=frame.depth,
        gt_segmentation=frame.segmentation,
    )
    h, w = frame.depth.shape
    assert result.depth.shape == (h, w) and result.depth.dtype == np.float32
    assert result.instance_mask.shape == (h, w) and result.instance_mask.dtype == np.int32
    finite = np.isfinite(result.depth)
    assert finite.mean() > 0.5 and np.all(result.depth[finite] > 0)
    ids = set(np.unique(result.instance_mask)) - {0}
    assert {c.instance_id for c in result.clouds} <= ids
    for cloud in result.clouds:
        assert cloud.points_camera.dtype == np.float32 and cloud.points_camera.shape[1] == 3
        assert np.all(np.isfinite(cloud.points_camera)) and len(cloud.points_camera) >= 50
    if depth == "sensor" and masks in ("geometric", "ground_truth"):
        true_ids = set(np.unique(frame.segmentation)) - {0}
        assert abs(len(result.clouds) - len(true_ids)) <= 1
    assert set(result.timings_s) == {"depth", "masks", "clouds", "unsegmented", "overlay"}
