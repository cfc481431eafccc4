"""Value types of the grasp planner: inputs (scene objects, bin) and outputs (grasps, plans).

Frames: everything is in ``world`` (z up, metres) unless a name says otherwise. ``T_a_b`` maps
frame ``b`` into ``a``. TCP axes: z = approach, x = closing (see :mod:`rgbsq.grasping.config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rgbsq.errors import InvalidInputError, RgbsqError
from rgbsq.sq import Superquadric

#: every rejection reason of :attr:`PlanResult.rejections`, in the order candidates are tested
REJECTION_REASONS: tuple[str, ...] = (
    "approach_limit",  # approach tilted more than max_tilt_deg from straight down
    "too_wide",  # width + opening margin exceeds the stroke
    "box_top",  # on a tall cloud box: grasp line above box_max_line_height of its half height
    "low_quality",  # a contact region's mean SQ quality C̄_k ≤ sigma
    "cloud_mismatch",  # too little observed cloud between the pads, or only below the tips
    "collision_bin",  # gripper (swept) hits a bin wall or the floor
    "collision_object",  # gripper hits another object's SQ or cloud
    "collision_unsegmented",  # gripper hits bin content in no instance (unsegmented points)
    "collision_target",  # palm / wrist hits the target (grasp too deep or target too tall)
    "unreachable",  # no IK branch for pre-grasp, grasp and lift within limits
)


class GraspingError(RgbsqError):
    """A grasp-planning failure that is not an input error."""


def _array(a: npt.ArrayLike, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.ndim != len(shape) or any(
        s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
    ):
        raise InvalidInputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class SurfaceQuality:
    """Per-point SQ fitting quality on the SQ surface (the paper's C_i = exp(−d_i)/Z).

    points: (M, 3) [m] SQ surface samples in the world frame (the "target points" t_i).
    scores: (M,) C_i in [0, 1], higher = the observed cloud agrees with the SQ there.
    """

    points: np.ndarray
    scores: np.ndarray

    def __post_init__(self) -> None:
        pts = _array(self.points, (None, 3), "SurfaceQuality.points")
        sc = _array(self.scores, (pts.shape[0],), "SurfaceQuality.scores")
        if len(pts) == 0:
            raise InvalidInputError("SurfaceQuality needs at least one point")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "scores", sc)


@dataclass(frozen=True, eq=False)
class SceneObject:
    """One segmented object: its fitted SQ (world frame), observed cloud and fit quality.

    cloud: (N, 3) [m] observed points in the world frame (N may be 0).
    quality: per-point quality on the SQ surface, or None (then the quality gate is skipped for
        this object and :attr:`PlanResult.notes` says so).
    """

    instance_id: int
    sq: Superquadric
    cloud: np.ndarray
    quality: SurfaceQuality | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.sq, Superquadric):
            raise InvalidInputError(f"sq must be a Superquadric, got {type(self.sq).__name__}")
        cloud = (
            np.array(self.cloud, dtype=float).reshape(-1, 3)
            if np.size(self.cloud)
            else np.zeros((0, 3))
        )
        object.__setattr__(self, "cloud", _array(cloud, (None, 3), "SceneObject.cloud"))
        object.__setattr__(self, "instance_id", int(self.instance_id))


@dataclass(frozen=True, eq=False)
class BinGeometry:
    """An open box: floor and four walls, all given by their inner dimensions.

    T_world_bin: (4, 4) pose of the bin frame: origin at the centre of the inner floor surface,
        z up out of the bin.
    inner_size: (x, y, z) [m] inner length, width and wall height.
    wall_thickness, floor_thickness: [m].
    """

    T_world_bin: np.ndarray
    inner_size: tuple[float, float, float] = (0.40, 0.30, 0.15)
    wall_thickness: float = 0.01
    floor_thickness: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_bin", _array(self.T_world_bin, (4, 4), "T_world_bin"))
        if len(self.inner_size) != 3 or min(self.inner_size) <= 0:
            raise InvalidInputError(
                f"inner_size must be 3 positive lengths, got {self.inner_size}"
            )
        if self.wall_thickness <= 0 or self.floor_thickness <= 0:
            raise InvalidInputError("wall and floor thickness must be positive")

    def boxes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(name, full size (3,), T_world_box (4, 4)) of the floor and the four walls."""
        lx, ly, h = (float(v) for v in self.inner_size)
        t, tf = self.wall_thickness, self.floor_thickness
        local = [
            ("bin/floor", (lx + 2 * t, ly + 2 * t, tf), (0.0, 0.0, -tf / 2)),
            ("bin/wall_x+", (t, ly + 2 * t, h), (lx / 2 + t / 2, 0.0, h / 2)),
            ("bin/wall_x-", (t, ly + 2 * t, h), (-lx / 2 - t / 2, 0.0, h / 2)),
            ("bin/wall_y+", (lx, t, h), (0.0, ly / 2 + t / 2, h / 2)),
            ("bin/wall_y-", (lx, t, h), (0.0, -ly / 2 - t / 2, h / 2)),
        ]
        out = []
        for name, size, centre in local:
            T = np.eye(4)
            T[:3, 3] = centre
            out.append((name, np.array(size, dtype=float), self.T_world_bin @ T))
        return out


@dataclass(frozen=True, eq=False)
class GraspCandidate:
    """One parallel-jaw grasp.

    T_world_tcp: (4, 4) TCP pose; its z column is the approach, its x column the closing axis.
    width: object width between the contacts along x [m]; the fingers open to ``opening``.
    approach: (3,) unit approach direction (gripper motion towards the object) in world.
    top_down: −approach · z_world ∈ [−1, 1]; the paper's g · z with g pointing from the object
        up to the gripper; 1 = straight down.
    com_distance: distance [m] from the TCP to the target SQ's centre of mass.
    quality: min over both contact regions of the mean SQ quality C̄_k (NaN if not available).
    q_pregrasp, q_grasp, q_lift: (6,) UR5e joint angles [rad] of one consistent IK branch,
        None when reachability was not evaluated (e.g. no T_world_base given).
    source: "sq", "cloud" (the SQ planner's fallback read off the measured cloud,
        :mod:`rgbsq.grasping.cloud_grasps`), "box" (its fallback on the cloud's box,
        ``GraspPlannerConfig.box_fallback``) or a baseline name.
    """

    T_world_tcp: np.ndarray
    width: float
    opening: float
    approach: np.ndarray
    instance_id: int
    top_down: float
    com_distance: float
    quality: float = float("nan")
    q_pregrasp: np.ndarray | None = None
    q_grasp: np.ndarray | None = None
    q_lift: np.ndarray | None = None
    source: str = "sq"

    def T_world_pregrasp(self, standoff: float) -> np.ndarray:
        """Pre-grasp TCP pose (4, 4): backed off by ``standoff`` [m] along −approach."""
        T = self.T_world_tcp.copy()
        T[:3, 3] -= standoff * self.approach
        return T

    def T_world_lift(self, lift: float) -> np.ndarray:
        """Lift TCP pose (4, 4): raised by ``lift`` [m] along world +z."""
        T = self.T_world_tcp.copy()
        T[2, 3] += lift
        return T


@dataclass(frozen=True)
class PlanResult:
    """Output of a planner.

    best: the first of ``ranked`` or None.
    ranked: valid grasps, best first (top-down, then centre-of-mass distance).
    rejections: count per reason of :data:`REJECTION_REASONS` (every key present).
    n_candidates: sampled candidates; n_evaluated: those that went through every test until
        accepted or rejected (the rest were not needed once ``max_ranked`` were found).
    timings_ms: wall time per stage [ms].
    notes: human-readable remarks (e.g. objects without quality).
    """

    best: GraspCandidate | None
    ranked: tuple[GraspCandidate, ...]
    rejections: dict[str, int]
    n_candidates: int
    n_evaluated: int
    timings_ms: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
