"""Assemble the planner's inputs from fitting results and the cell layout.

The planner node receives SQs (world frame) and the observed clouds; this module attaches the
per-point SQ quality of the paper (C_i = exp(−d_i / scale), d_i the distance of SQ surface sample
i to the nearest observed point; :func:`rgbsq.fitting.refine.quality_per_point`) and turns the
cell's source bin into the planning scene's bin.

Only samples on the side of the SQ that faces the camera are scored: from one view the far side
is never observed, so its distance to the cloud says nothing about the fit (it would gate out
every grasp whose fingers touch an unseen side, i.e. almost every top-down grasp). A facing
sample far from any observed point is evidence of a bad fit (the paper's example: an SQ bulging
past an inverted trapezoid) or of an occluded region — both places not to grasp. Contacts on
the far side take the quality of the nearest scored sample (see the quality gate).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rgbsq.fitting.refine import QUALITY_SCALE_M, quality_per_point
from rgbsq.grasping.parts import absorb_parts, joined_counts
from rgbsq.grasping.support import SupportConfig, rest_on_support
from rgbsq.grasping.types import BinGeometry, SceneObject, SurfaceQuality
from rgbsq.sim.config import BinConfig
from rgbsq.sq import Superquadric


def scene_objects_from_fits(
    fits: Sequence[tuple[int, Superquadric, np.ndarray]],
    camera_position: np.ndarray | None = None,
    quality_scale_m: float = QUALITY_SCALE_M,
    n_quality_samples: int = 1000,
    floor_z: float | None = None,
    support: SupportConfig | None = None,
) -> list[SceneObject]:
    """SceneObjects of (instance_id, SQ in world, observed cloud (N, 3) in world) triples.

    camera_position: (3,) camera centre in the world [m]; None scores every sample.
    floor_z: height of the bin floor's top [m]; given with ``camera_position``, each SQ is first
    completed down to what it rests on (:func:`rgbsq.grasping.support.rest_on_support`) and
    the added, never observed part is left out of the quality.
    """
    fits = list(fits)
    observed_above = [-np.inf] * len(fits)
    if floor_z is not None and camera_position is not None and fits:
        supported = rest_on_support(fits, floor_z, camera_position, support)
        fits = [(i, s.sq, c) for (i, _sq, c), s in zip(fits, supported, strict=True)]
        observed_above = [s.observed_above_z for s in supported]
    objects = []
    for (instance_id, sq, cloud), observed_above_z in zip(fits, observed_above, strict=True):
        cloud = np.asarray(cloud, dtype=float).reshape(-1, 3)
        cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
        quality = None
        if len(cloud):
            points, scores = quality_per_point(
                sq, cloud, n_samples=n_quality_samples, scale=quality_scale_m
            )
            observed = points[:, 2] >= observed_above_z
            if observed.sum() >= 16:
                points, scores = points[observed], scores[observed]
            if camera_position is not None:
                to_camera = np.asarray(camera_position, dtype=float) - points
                facing = np.einsum("ij,ij->i", sq.normals(points), to_camera) > 0.0
                if facing.sum() >= 16:
                    points, scores = points[facing], scores[facing]
            quality = SurfaceQuality(points, scores)
        objects.append(SceneObject(int(instance_id), sq, cloud, quality))
    return objects


#: instances with fewer measured points than this share of their mask pixels are obstacles,
#: not targets (see :func:`well_measured`)
MIN_DEPTH_COVERAGE = 0.3


def well_measured(
    counts: dict[int, tuple[int, int]], min_coverage: float = MIN_DEPTH_COVERAGE
) -> list[int]:
    """Instance ids whose depth covers their mask: ``counts`` maps id -> (measured points,
    mask area [px]); kept when points >= ``min_coverage`` * area.

    A transparent or shiny object gives a depth camera returns in a few of its pixels only
    (ToF: 10-16 % of a glass bottle's mask); the SQ fitted to them is a sliver of the object
    and its grasps put the fingers onto it. Such an object stays in the planning scene as an
    obstacle (its SQ and points) but is not grasped.
    """
    if not 0.0 <= min_coverage <= 1.0:
        raise ValueError(f"min_coverage must be in [0, 1], got {min_coverage}")
    return [i for i, (n, area) in counts.items() if area <= 0 or n >= min_coverage * area]


@dataclass(frozen=True)
class PlanningInputs:
    """What the planner plans on: ``objects`` (SceneObjects, world frame), ``targets`` (the
    instance ids that may be grasped) and ``absorbed`` ({part id: host id}, see
    :mod:`rgbsq.grasping.parts`)."""

    objects: list[SceneObject]
    targets: list[int]
    absorbed: dict[int, int] = field(default_factory=dict)


def planning_inputs(
    fits: Sequence[tuple[int, Superquadric, np.ndarray]],
    counts: dict[int, tuple[int, int]] | None,
    camera_position: np.ndarray,
    floor_z: float | None,
    join_parts: bool = True,
    quality_scale_m: float = QUALITY_SCALE_M,
    min_coverage: float = MIN_DEPTH_COVERAGE,
) -> PlanningInputs:
    """The planner node's scene assembly, in one place: join parts (``join_parts``), complete
    each SQ down to its support (``floor_z`` not None), score the quality, and keep as targets
    the instances whose depth covers their mask (``counts``: id -> (measured points, mask area
    [px]); None = every instance is a target)."""
    fits, absorbed = (
        absorb_parts(fits, camera_position=camera_position) if join_parts else (list(fits), {})
    )
    objects = scene_objects_from_fits(
        fits, camera_position=camera_position, quality_scale_m=quality_scale_m, floor_z=floor_z
    )
    if counts is None:
        targets = [o.instance_id for o in objects]
    else:
        targets = well_measured(joined_counts(counts, absorbed), min_coverage)
    return PlanningInputs(objects, targets, absorbed)


def bin_geometry_from_config(bin_config: BinConfig) -> BinGeometry:
    """The planning-scene bin of a simulated (or measured real) bin."""
    return BinGeometry(
        T_world_bin=bin_config.T_world_bin,
        inner_size=tuple(bin_config.inner_size),
        wall_thickness=float(bin_config.wall),
        floor_thickness=float(bin_config.wall),
    )
