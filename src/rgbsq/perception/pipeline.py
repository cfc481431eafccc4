"""One RGB frame (plus optional sensor depth) -> depth, instance-id mask, instance clouds."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.clouds import InstanceCloud, extract_instance_clouds
from rgbsq.perception.depth import DepthBackend, make_depth_backend
from rgbsq.perception.depth_alignment import (
    AlignmentConfig,
    DepthAlignment,
    DepthAlignmentError,
    align_depth_to_bin,
)
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.images import validate_rgb
from rgbsq.perception.masks import MaskBackend, make_mask_backend
from rgbsq.perception.overlay import mask_overlay
from rgbsq.perception.unsegmented import UnsegmentedConfig, unsegmented_points

DEPTH_ALIGNMENTS = ("none", "bin")
_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class PerceptionResult:
    """Everything the depth-and-mask stage produces for one frame.

    Attributes:
        depth: (H, W) float32 metric depth [m] used, NaN invalid.
        instance_mask: (H, W) int32 instance ids, 0 = background.
        clouds: one InstanceCloud per instance with enough points (ids match the mask).
        overlay: (H, W, 3) uint8 RGB debug picture (empty (0, 0, 3) when disabled).
        timings_s: stage name -> wall time [s] ("depth", "depth_alignment" when enabled,
            "masks", "clouds", "unsegmented", "overlay").
        stamp: the frame's stamp, passed through.
        alignment: the depth alignment's fit (None when disabled or refused).
        alignment_warning: why the alignment was refused ('' otherwise); the unaligned
            depth is used then.
        unsegmented_camera: (N, 3) float32 points [m], camera frame: bin content in no
            instance cloud (:mod:`rgbsq.perception.unsegmented`; empty without a bin).
    """

    depth: np.ndarray
    instance_mask: np.ndarray
    clouds: tuple[InstanceCloud, ...]
    overlay: np.ndarray
    timings_s: dict[str, float] = field(default_factory=dict)
    stamp: Any = None
    alignment: DepthAlignment | None = None
    alignment_warning: str = ""
    unsegmented_camera: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 3), dtype=np.float32)
    )


class PerceptionPipeline:
    """Depth backend -> mask backend -> instance clouds.

    Args:
        depth_backend, mask_backend: the stages (see :func:`make_depth_backend`,
            :func:`make_mask_backend`).
        bin_geometry: the bin, for floor and wall removal (recommended).
        min_points: instances with fewer usable points get no cloud.
        overlay: whether to draw the debug overlay.
        depth_alignment: "none" | "bin": fit the depth to the bin's floor, walls and rim and
            the table around it (:func:`rgbsq.perception.depth_alignment.align_depth_to_bin`;
            for monocular estimates). Needs bin_geometry and T_world_camera in
            :meth:`process`; a refused fit logs a warning and keeps the unaligned depth.
        table_z: world z of the table top around the bin [m] (the world frame sits on the
            table top); None: align to the bin alone.
        alignment_config: settings of the alignment fit.
        unsegmented_config: what counts as bin content the masks left out
            (:mod:`rgbsq.perception.unsegmented`).
    """

    def __init__(
        self,
        depth_backend: DepthBackend,
        mask_backend: MaskBackend,
        bin_geometry: BinGeometry | None = None,
        min_points: int = 50,
        overlay: bool = True,
        depth_alignment: str = "none",
        table_z: float | None = 0.0,
        alignment_config: AlignmentConfig | None = None,
        unsegmented_config: UnsegmentedConfig | None = None,
    ) -> None:
        if depth_alignment not in DEPTH_ALIGNMENTS:
            raise PerceptionInputError(
                f"depth_alignment must be one of {DEPTH_ALIGNMENTS}, got {depth_alignment!r}"
            )
        if depth_alignment == "bin" and bin_geometry is None:
            raise PerceptionInputError("depth_alignment 'bin' needs bin_geometry")
        self.depth_alignment = depth_alignment
        self.table_z = table_z
        self.alignment_config = alignment_config or AlignmentConfig()
        self.unsegmented_config = unsegmented_config or UnsegmentedConfig()
        self.depth_backend = depth_backend
        self.mask_backend = mask_backend
        self.bin_geometry = bin_geometry
        self.min_points = int(min_points)
        self.overlay = overlay

    @classmethod
    def from_names(
        cls,
        depth: str = "sensor",
        masks: str = "geometric",
        depth_kwargs: dict | None = None,
        mask_kwargs: dict | None = None,
        **kwargs,
    ) -> PerceptionPipeline:
        """Build from backend names, e.g. ``from_names("depth_pro", "sam2", {...}, {...})``."""
        return cls(
            make_depth_backend(depth, **(depth_kwargs or {})),
            make_mask_backend(masks, **(mask_kwargs or {})),
            **kwargs,
        )

    def process(
        self,
        rgb: np.ndarray,
        intrinsics: CameraIntrinsics,
        T_world_camera: np.ndarray | None = None,
        sensor_depth: np.ndarray | None = None,
        gt_segmentation: np.ndarray | None = None,
        stamp: Any = None,
    ) -> PerceptionResult:
        """Run all stages on one frame.

        Args:
            rgb: (H, W, 3) uint8; intrinsics: its camera.
            T_world_camera: (4, 4) camera pose (needed for bin floor/wall removal).
            sensor_depth: (H, W) [m] for the ``sensor`` depth backend.
            gt_segmentation: for the ``ground_truth`` mask backend.
        """
        rgb = validate_rgb(rgb, intrinsics)
        t = {}
        t0 = time.perf_counter()
        depth = self.depth_backend.estimate(rgb, intrinsics, sensor_depth)
        t1 = time.perf_counter()
        alignment, warning, t_align = None, "", {}
        if self.depth_alignment == "bin":
            if T_world_camera is None:
                raise PerceptionInputError("depth_alignment 'bin' needs T_world_camera")
            try:
                alignment = align_depth_to_bin(
                    depth,
                    intrinsics,
                    T_world_camera,
                    self.bin_geometry,
                    self.table_z,
                    self.alignment_config,
                )
                depth = alignment.depth
            except DepthAlignmentError as exc:
                warning = f"depth alignment refused, unaligned depth used: {exc}"
                _log.warning(warning)
            t_align = {"depth_alignment": time.perf_counter() - t1}
            t1 = time.perf_counter()
        mask = self.mask_backend.segment(
            rgb, depth, intrinsics, T_world_camera, self.bin_geometry, gt_segmentation
        )
        mask = np.where(mask > 0, mask, 0).astype(np.int32)
        t2 = time.perf_counter()
        clouds = extract_instance_clouds(
            depth,
            mask,
            intrinsics,
            T_world_camera,
            self.bin_geometry,
            min_points=self.min_points,
            stamp=stamp,
        )
        t3 = time.perf_counter()
        unsegmented = unsegmented_points(
            depth,
            mask,
            [c.instance_id for c in clouds],
            intrinsics,
            T_world_camera,
            self.bin_geometry,
            self.unsegmented_config,
        )
        t4 = time.perf_counter()
        over = mask_overlay(rgb, mask) if self.overlay else np.zeros((0, 0, 3), np.uint8)
        t5 = time.perf_counter()
        t = {"depth": t1 - t0 - sum(t_align.values()), **t_align}
        t.update(masks=t2 - t1, clouds=t3 - t2, unsegmented=t4 - t3, overlay=t5 - t4)
        return PerceptionResult(
            depth, mask, tuple(clouds), over, t, stamp, alignment, warning, unsegmented
        )
