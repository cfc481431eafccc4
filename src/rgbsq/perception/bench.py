"""Per-stage timings of perception at 640x480 and the geometric masks' mIoU on cell scenes."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence

import numpy as np

from rgbsq.perception.camera import backproject, point_map
from rgbsq.perception.clouds import extract_instance_clouds
from rgbsq.perception.masks_geometric import GeometricMaskConfig, geometric_instance_mask
from rgbsq.perception.metrics import score_instance_masks
from rgbsq.perception.overlay import mask_overlay
from rgbsq.perception.sim_frames import SimFrame, cell_frames
from rgbsq.perception.unsegmented import unsegmented_points


def _time(fn: Callable[[], object], repeats: int) -> dict[str, float]:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return {"median_ms": float(np.median(ts)), "p95_ms": float(np.percentile(ts, 95))}


def mask_miou(frames: Sequence[SimFrame], cfg: GeometricMaskConfig | None = None) -> float:
    """Mean matched IoU of the geometric masks over objects > 50 % visible in ``frames``."""
    ious: list[float] = []
    for f in frames:
        m = geometric_instance_mask(
            f.rgb, f.depth, f.intrinsics, f.T_world_camera, f.bin_geometry, cfg
        )
        ious += score_instance_masks(m, f.segmentation, f.ids_visible_over(0.5)).ious.values()
    return float(np.mean(ious)) if ious else float("nan")


def bench_perception(
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    n_objects: int = 15,
    repeats: int = 10,
    tiny_models: bool = True,
) -> dict:
    """``{"stages": {name: {"median_ms", "p95_ms"}}, "mask_miou": float, ...}``.

    Stage names ending in ``_tiny_random`` time the model backends' code on tiny random
    models (they say nothing about the real checkpoints' speed).
    """
    frames = list(cell_frames(seeds, n_objects=n_objects))
    tof = list(cell_frames(seeds, n_objects=n_objects, depth_model="tof"))
    f = frames[0]
    cam, T, b = f.intrinsics, f.T_world_camera, f.bin_geometry
    mask = geometric_instance_mask(f.rgb, f.depth, cam, T, b)
    noisy = GeometricMaskConfig.for_noisy_depth()
    stages = {
        "backproject": _time(lambda: backproject(f.depth, cam), repeats),
        "point_map": _time(lambda: point_map(f.depth, cam), repeats),
        "geometric_masks": _time(
            lambda: geometric_instance_mask(f.rgb, f.depth, cam, T, b), repeats
        ),
        "geometric_masks_tof": _time(
            lambda: geometric_instance_mask(tof[0].rgb, tof[0].depth, cam, T, b, noisy), repeats
        ),
        "cloud_extraction": _time(
            lambda: extract_instance_clouds(f.depth, mask, cam, T, b), repeats
        ),
        "unsegmented": _time(
            lambda: unsegmented_points(f.depth, mask, np.unique(mask[mask > 0]), cam, T, b),
            repeats,
        ),
        "overlay": _time(lambda: mask_overlay(f.rgb, mask), repeats),
    }
    if tiny_models:
        stages.update(_tiny_model_stages(f, max(2, repeats // 3)))
    return {
        "stages": stages,
        "mask_miou": mask_miou(frames),
        "mask_miou_tof": mask_miou(tof, noisy),
        "scenes": len(frames),
        "n_objects": n_objects,
        "image": [cam.width, cam.height],
    }


def _tiny_model_stages(f: SimFrame, repeats: int) -> dict:
    import torch

    from rgbsq.perception.depth import make_depth_backend
    from rgbsq.perception.masks import make_mask_backend
    from rgbsq.perception.tiny_models import save_tiny_depth_pro, save_tiny_sam2

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        dp = make_depth_backend("depth_pro", weights_dir=save_tiny_depth_pro(f"{tmp}/dp"))
        sam = make_mask_backend("sam2", weights_dir=save_tiny_sam2(f"{tmp}/sam2", 256))
    cam, T, b = f.intrinsics, f.T_world_camera, f.bin_geometry
    return {
        "depth_pro_tiny_random": _time(lambda: dp.estimate(f.rgb, cam), repeats),
        "sam2_amg_tiny_random": _time(lambda: sam.segment(f.rgb, f.depth, cam, T, b), repeats),
    }
