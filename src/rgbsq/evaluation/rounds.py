"""What ``rgbsq eval pick-physics`` plans each round on: the true SQs, or the RGB-SQ pipeline.

Both are callables ``(session, q_seed) -> RoundPlan``:

* :class:`OracleRounds` – the simulator's true SQs (and, by default, the clouds the camera
  sees, back-projected through the true segmentation): an upper bound on what the planner
  and the grasp physics allow.
* :class:`PipelineRounds` – the graph's stages in one process, each the core object its node
  wraps, with the nodes' default parameters (``params/``): the bridge's camera frame (with its
  depth noise model) → :class:`rgbsq.perception.pipeline.PerceptionPipeline` (sensor depth,
  ``geometric`` masks by default) → :class:`rgbsq.fitting.SceneFitter` →
  :func:`rgbsq.grasping.scene_assembly.scene_objects_from_fits` → the planner core. No ROS and
  one thread, so a run is reproducible and a failed pick can be traced to a fit; the graph's
  transport and timing are left to ``rgbsq eval pick``.

Each planned instance is matched to the true object whose pixels cover most of its mask, so
picks are named and their fit is scored (mRE, mTE, mCD against that object's true SQ).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from rgbsq.errors import InvalidInputError
from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO, FitterConfig
from rgbsq.grasping import GraspPlanner, PlanResult, SceneObject
from rgbsq.grasping.scene_assembly import MIN_DEPTH_COVERAGE

PERCEPTION_MODES = ("oracle", "pipeline")


def depth_alignment_for(depth_noise: str) -> str:
    """The perception's depth alignment for the bridge's depth model: ``bin`` for ``mono``
    (the bridge's depth then imitates a monocular estimate, which a cell aligns to its known
    bin), else ``none`` (a depth sensor's metric depth is used as it is)."""
    return "bin" if depth_noise == "mono" else "none"


def outlier_std_ratio_for(depth_noise: str, chosen: float | None = None) -> float:
    """The fitter's outlier removal for the bridge's depth model, unless ``chosen``: ``mono``
    imitates a monocular estimate, whose smeared silhouettes want
    :data:`MONOCULAR_OUTLIER_STD_RATIO` (the fitting node's default); ``ideal`` and ``tof`` are
    a depth sensor's, :class:`FitterConfig`'s."""
    if chosen is not None:
        return float(chosen)
    if depth_noise == "mono":
        return MONOCULAR_OUTLIER_STD_RATIO
    return FitterConfig().outlier_std_ratio


@dataclass(frozen=True)
class RoundPlan:
    """One planning round.

    result: the planner's output; objects: the scene it planned on (for pushes);
    truth_of: planned instance id -> id of the true object it shows (0 = none);
    timings_s: seconds per stage (perception, fitting, planning).
    """

    result: PlanResult
    objects: tuple[SceneObject, ...]
    truth_of: dict[int, int]
    timings_s: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FittedFrame:
    """One camera frame through perception and fitting (:meth:`PipelineRounds.fit_frame`).

    fits: (instance id, SQ world frame, measured cloud (N, 3) world [m]) per fitted instance;
    counts: instance id -> (measured points, mask area [px]); camera_position: (3,) [m];
    truth_of: instance id -> id of the true object it shows (0 = none); timings_s: seconds per
    stage (perception, fitting); unsegmented: (N, 3) world [m], the bin content in no instance
    (:mod:`rgbsq.perception.unsegmented`).
    """

    fits: list
    counts: dict[int, tuple[int, int]]
    camera_position: np.ndarray
    truth_of: dict[int, int]
    timings_s: dict[str, float]
    unsegmented: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


class OracleRounds:
    """Plans on the true SQs of the source bin (see :mod:`rgbsq.cell.oracle`).

    observed_clouds: give the planner the clouds the camera sees besides the true SQs.
    """

    label = "oracle (true SQs{clouds}), in-process physics"

    def __init__(self, planner: GraspPlanner, observed_clouds: bool = True) -> None:
        self.planner = planner
        self.observed_clouds = observed_clouds

    @property
    def mode(self) -> str:
        return self.label.format(clouds=" + observed clouds" if self.observed_clouds else "")

    def __call__(self, session, q_seed: np.ndarray) -> RoundPlan:
        from rgbsq.cell.oracle import clouds_from_depth, ground_truth_objects, source_bin_geometry

        t0 = time.perf_counter()
        gt = {i: sq for (i, _name, _T, sq, src, _tgt) in session.object_states() if src}
        cell = session.config.cell
        clouds: dict[int, np.ndarray] = {}
        if self.observed_clouds:
            frame = session.capture()
            clouds = clouds_from_depth(
                frame.depth, frame.segmentation, frame.K, frame.T_world_camera
            )
        objects = tuple(ground_truth_objects(gt, cell, clouds))
        t1 = time.perf_counter()
        result = self.planner.plan(
            list(objects),
            np.asarray(cell.T_world_base, dtype=float),
            source_bin_geometry(cell),
            q_seed=q_seed,
        )
        t2 = time.perf_counter()
        return RoundPlan(
            result,
            objects,
            {i: i for i in gt},
            {"perception": t1 - t0, "fitting": 0.0, "planning": t2 - t1},
        )


def majority_truth(mask: np.ndarray, truth: np.ndarray) -> dict[int, int]:
    """Instance id of ``mask`` -> the positive id of ``truth`` covering most of its pixels
    (0 when none does). mask, truth: (H, W) int, 0 = background."""
    mask, truth = np.asarray(mask), np.asarray(truth)
    if mask.shape != truth.shape:
        raise InvalidInputError(f"mask {mask.shape} and truth {truth.shape} differ in shape")
    out = {}
    for k in np.unique(mask[mask > 0]):
        ids = truth[(mask == k) & (truth > 0)]
        out[int(k)] = int(np.bincount(ids).argmax()) if ids.size else 0
    return out


class PipelineRounds:
    """Plans on the SQs the RGB-SQ pipeline fits to the bridge's camera frame.

    masks: mask backend (``geometric`` | ``ground_truth``; SAM 2 needs weights: use the graph);
    fit_method: a :data:`rgbsq.fitting.pipeline.METHODS` name; rest_on_support: complete each
    SQ down to what it rests on (:mod:`rgbsq.grasping.support`); join_parts: join instances that
    are parts of one object (:mod:`rgbsq.grasping.parts`); unsegmented_obstacles: the bin
    content in no instance is an obstacle (:mod:`rgbsq.perception.unsegmented`);
    fit_floor_weight: the fitter's floor term with the source bin floor (``floor_weight`` of
    ``params/sq_fitting_node.yaml``, 0: off, as there); fit_outlier_std_ratio: the fitter's
    statistical outlier removal (``outlier_std_ratio`` there, the same default; the evaluations
    pass :func:`outlier_std_ratio_for` their depth model); the rest as the nodes' defaults.
    """

    def __init__(
        self,
        planner: GraspPlanner,
        cell,
        masks: str = "geometric",
        fit_method: str = "full",
        min_points: int = 50,
        max_extent_m: float = 0.6,
        quality_scale_m: float = 0.005,
        depth_alignment: str = "none",
        min_depth_coverage: float = MIN_DEPTH_COVERAGE,
        rest_on_support: bool = True,
        join_parts: bool = True,
        unsegmented_obstacles: bool = True,
        fit_floor_weight: float = 0.0,
        fit_outlier_std_ratio: float = MONOCULAR_OUTLIER_STD_RATIO,
    ) -> None:
        from rgbsq.fitting.pipeline import FitterConfig, SceneFitter
        from rgbsq.perception.bin_geometry import BinGeometry
        from rgbsq.perception.pipeline import PerceptionPipeline

        if masks not in ("geometric", "ground_truth"):
            raise InvalidInputError(
                f"in-process masks must be geometric or ground_truth, got {masks!r}"
            )
        self.planner = planner
        self.masks = masks
        self.fit_method = fit_method
        self.quality_scale_m = quality_scale_m
        self.depth_alignment = depth_alignment
        self.min_depth_coverage = min_depth_coverage
        self.rest_on_support = rest_on_support
        self.join_parts = join_parts
        self.unsegmented_obstacles = unsegmented_obstacles
        self.perception = PerceptionPipeline.from_names(
            "sensor",
            masks,
            bin_geometry=BinGeometry(cell.source_bin.T_world_bin, cell.source_bin.inner_size),
            min_points=min_points,
            overlay=False,
            depth_alignment=depth_alignment,
        )
        self.fitter = SceneFitter(
            FitterConfig(
                method=fit_method,
                min_points=min_points,
                max_extent=max_extent_m,
                floor_weight=fit_floor_weight,
                outlier_std_ratio=fit_outlier_std_ratio,
            )
        )
        # the source bin's inner floor (world, z up), for the floor term, as in the node
        self.floor_world = np.r_[0.0, 0.0, 1.0, -float(cell.source_bin.T_world_bin[2, 3])]
        self.last_frame = None
        self.last_perception = None  # the PerceptionResult of last_frame

    @property
    def mode(self) -> str:
        return (
            f"pipeline (sensor depth, alignment {self.depth_alignment}, {self.masks} masks, "
            f"{self.fit_method} fit), in-process"
        )

    def fit_frame(self, session) -> FittedFrame:
        """A fresh camera frame of ``session`` through perception and fitting."""
        from rgbsq.geometry import transform_points
        from rgbsq.perception.camera import CameraIntrinsics

        t0 = time.perf_counter()
        frame = session.capture()
        self.last_frame = frame
        h, w = frame.depth.shape
        K = np.asarray(frame.K, dtype=float)
        intrinsics = CameraIntrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h)
        T_world_camera = np.asarray(frame.T_world_camera, dtype=float)
        seen = self.perception.process(
            frame.rgb, intrinsics, T_world_camera, frame.depth, frame.segmentation
        )
        self.last_perception = seen
        camera = T_world_camera[:3, 3]
        clouds = {
            int(c.instance_id): transform_points(T_world_camera, c.points_camera.astype(float))
            for c in seen.clouds
        }
        t1 = time.perf_counter()
        fits = self.fitter.fit_instances(
            [(i, pts, camera) for i, pts in clouds.items()], floor=self.floor_world
        )
        fitted = [
            (f.instance_id, f.superquadric, clouds[f.instance_id])
            for f in fits
            if f.superquadric is not None
        ]
        t2 = time.perf_counter()
        return FittedFrame(
            fitted,
            {int(c.instance_id): (len(c.points_camera), c.mask_area) for c in seen.clouds},
            camera,
            majority_truth(seen.instance_mask, frame.segmentation),
            {"perception": t1 - t0, "fitting": t2 - t1},
            transform_points(T_world_camera, seen.unsegmented_camera.astype(float)),
        )

    def __call__(self, session, q_seed: np.ndarray) -> RoundPlan:
        from rgbsq.cell.oracle import source_bin_geometry
        from rgbsq.grasping.scene_assembly import planning_inputs

        cell = session.config.cell
        fitted_frame = self.fit_frame(session)
        fitted, camera = fitted_frame.fits, fitted_frame.camera_position
        t2 = time.perf_counter()
        scene = planning_inputs(
            fitted,
            fitted_frame.counts,
            camera,
            float(cell.source_bin.T_world_bin[2, 3]) if self.rest_on_support else None,
            join_parts=self.join_parts,
            quality_scale_m=self.quality_scale_m,
            min_coverage=self.min_depth_coverage,
        )
        objects = tuple(scene.objects)
        result = self.planner.plan(
            list(objects),
            np.asarray(cell.T_world_base, dtype=float),
            source_bin_geometry(cell),
            q_seed=q_seed,
            targets=scene.targets,
            unsegmented=fitted_frame.unsegmented if self.unsegmented_obstacles else None,
        )
        t3 = time.perf_counter()
        return RoundPlan(
            result,
            objects,
            fitted_frame.truth_of,
            {**fitted_frame.timings_s, "planning": t3 - t2},
        )


def score_fit(plan: RoundPlan, instance: int, truth_sqs: dict) -> dict[str, float] | None:
    """mRE [deg], mTE [mm], mCD [mm²] of ``instance``'s SQ in ``plan`` against the true SQ of
    the object it shows, or None when it shows none (or the plan is the oracle's)."""
    from rgbsq.metrics import sq_errors

    obj = next((o for o in plan.objects if o.instance_id == instance), None)
    true_id = plan.truth_of.get(instance, 0)
    if obj is None or true_id not in truth_sqs or obj.sq is truth_sqs[true_id]:
        return None
    return sq_errors(obj.sq, truth_sqs[true_id]).to_dict()
