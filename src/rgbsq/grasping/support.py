"""Complete each fitted SQ down to what it rests on, where the camera cannot see.

From one camera above the bin an upright can, cup or box shows its top face and, near the
optical axis, almost none of its sides: the cloud is a disc a few millimetres thick and the SQ
fitted to it is a disc floating 8 cm above the floor. Nothing in the cloud contradicts that
disc, but nothing floats in a bin: every object rests on the floor or on another object, and the
volume between the fitted bottom and that support, directly under the visible top, is hidden
from the camera by the top itself. Grasping the floating disc puts the pads on the last few
millimetres of the can's rim (a measured cause of drops in transfer), and the SQ errors of such
fits are 10–30 mm.

:func:`rest_on_support` therefore stretches an SQ whose axis is near vertical down to its support
(keeping its top where it was seen), when

* the gap between its lowest point and the support is at least ``min_gap``; the support is the
  highest of the bin floor and every other object's SQ surface and measured point that lies
  under the SQ's footprint and below its bottom;
* the added volume is hidden: camera-facing samples of the added part may not lie in front of a
  measured point on the same camera ray (the camera saw past them; free space). If they do, a
  shorter stretch is tried (``fractions``) and the longest hidden one kept.

The converse holds too: nothing lies inside the bin floor. A fit from a noisy cloud (ToF depth
on a shiny spindle) can reach 1–2 cm below it, and then every grasp across the SQ puts a
fingertip into the floor and is rejected. An SQ whose bottom sinks more than ``min_sink`` under
the floor is trimmed from below to the floor along its near-vertical axis (top kept); an SQ of
revolution (``a1 ≈ a2``, ``e2 ≈ 1``) lying on its side is first turned about its own axis, a
symmetry, so that one cross-section axis is vertical. Only the floor trims: the other objects'
SQs are estimates themselves.

This is the planning-scene counterpart of treating unknown space as occupied. The added part is
never observed, so :func:`rgbsq.grasping.scene_assembly.scene_objects_from_fits` leaves it out of
the per-point fit quality (as it does the SQ's far side).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rgbsq.errors import ConfigError
from rgbsq.sq import InvalidSuperquadricError, Superquadric


@dataclass(frozen=True)
class SupportConfig:
    """Tunables of :func:`rest_on_support` (lengths [m]).

    max_tilt_deg: only an SQ axis within this angle of vertical is stretched.
    min_gap: gaps to the support smaller than this are left alone.
    free_space_tol: a measured point this much farther along a camera ray than an added sample
        means the camera saw past it.
    ray_radius: lateral radius around a sample's camera ray in which measured points count.
    max_seen_through: share of the added, camera-facing samples allowed to be seen through
        (noise, mask bleed) before the stretch counts as contradicted.
    min_view_cos: an added sample faces the camera when cos(normal, view) exceeds this (at
        grazing angles a surface covers less than a pixel and is not expected in the cloud).
    fractions: shares of the gap tried, longest first.
    n_samples: SQ surface samples per object.
    min_sink: an SQ reaching deeper than this under the floor is trimmed to it.
    max_trim_share: at most this share of an SQ's vertical extent is trimmed; a fit sunk deeper
        is wrong in more than its bottom and is left as it is.
    revolution_tol: relative difference of a1, a2 (and of e2 from 1) within which an SQ counts
        as one of revolution about its z axis.
    """

    max_tilt_deg: float = 20.0
    min_gap: float = 0.008
    free_space_tol: float = 0.010
    ray_radius: float = 0.002
    max_seen_through: float = 0.05
    min_view_cos: float = 0.2
    fractions: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25)
    n_samples: int = 800
    min_sink: float = 0.004
    max_trim_share: float = 0.5
    revolution_tol: float = 0.1

    def __post_init__(self) -> None:
        checks = (
            ("max_tilt_deg", 0.0, 60.0),
            ("min_gap", 0.0, 0.2),
            ("free_space_tol", 0.0, 0.1),
            ("ray_radius", 1e-4, 0.02),
            ("max_seen_through", 0.0, 1.0),
            ("min_view_cos", 0.0, 1.0),
            ("min_sink", 0.0, 0.2),
            ("max_trim_share", 0.0, 0.9),
            ("revolution_tol", 0.0, 0.5),
        )
        for name, lo, hi in checks:
            value = getattr(self, name)
            if not isinstance(value, int | float) or not lo <= value <= hi:
                raise ConfigError(f"SupportConfig.{name} must lie in [{lo}, {hi}], got {value!r}")
        fr = tuple(self.fractions)
        if not fr or not all(isinstance(f, int | float) and 0.0 < f <= 1.0 for f in fr):
            raise ConfigError(f"SupportConfig.fractions must lie in (0, 1], got {fr}")
        if not isinstance(self.n_samples, int) or not 50 <= self.n_samples <= 20000:
            raise ConfigError(
                f"SupportConfig.n_samples must be in [50, 20000], got {self.n_samples}"
            )


@dataclass(frozen=True)
class SupportedSQ:
    """An SQ after :func:`rest_on_support`.

    sq: the (possibly stretched or trimmed) SQ, world frame; added: height added at the bottom
    [m] (0 when unchanged, negative when trimmed to the floor); observed_above_z: world height
    [m] of the fitted SQ's bottom — surface below it was added, not observed (−inf when nothing
    was added); support_z: what it rests on [m].
    """

    sq: Superquadric
    added: float
    observed_above_z: float
    support_z: float


def _vertical_axis(sq: Superquadric, max_tilt_deg: float) -> int | None:
    """Index of the SQ axis within ``max_tilt_deg`` of world z, or None."""
    cz = np.abs(sq.rotation[2, :])
    k = int(np.argmax(cz))
    return k if cz[k] >= np.cos(np.radians(max_tilt_deg)) else None


def stretched_down(sq: Superquadric, axis: int, height: float) -> Superquadric:
    """``sq`` with ``height`` [m] of world-z extent added at its bottom along SQ axis ``axis``
    (near vertical; a negative height cuts it back); the top stays where it is."""
    direction = sq.rotation[:, axis]
    cz = abs(float(direction[2]))
    down = direction if direction[2] < 0 else -direction
    scales = np.array(sq.scales, dtype=float)
    scales[axis] += 0.5 * height / cz
    return sq.replace(scales=scales, translation=sq.translation + down * (0.5 * height / cz))


def _turned_upright(sq: Superquadric, tol: float) -> Superquadric:
    """``sq`` turned about its own z axis so that its x axis points as close to world z as it
    can, when that is a symmetry (``a1``, ``a2`` within ``tol`` of each other, ``e2`` within
    ``tol`` of 1: a round cross-section); ``sq`` itself otherwise."""
    a1, a2, _ = sq.scales
    if abs(a1 - a2) > tol * max(a1, a2) or abs(sq.shapes[1] - 1.0) > tol:
        return sq
    z = sq.rotation[:, 2]
    up = np.array([0.0, 0.0, 1.0]) - z[2] * z  # world z projected on the cross-section plane
    norm = float(np.linalg.norm(up))
    if norm < 1e-6:  # standing upright: z is the vertical axis already
        return sq
    new_x = up / norm
    R = np.column_stack([new_x, np.cross(z, new_x), z])
    scale = 0.5 * (a1 + a2)
    return sq.replace(rotation=R, scales=np.array([scale, scale, sq.scales[2]]))


def trimmed_to_floor(
    sq: Superquadric, surface_z: np.ndarray, floor_z: float, cfg: SupportConfig
) -> Superquadric | None:
    """``sq`` cut back from below to ``floor_z`` [m] along its near-vertical axis (its top kept),
    or None when it does not sink more than ``cfg.min_sink`` under the floor, has no axis within
    ``cfg.max_tilt_deg`` of vertical, or would lose more than ``cfg.max_trim_share`` of its
    height. surface_z: (M,) world heights [m] of samples on ``sq``'s surface."""
    sink = floor_z - float(np.min(surface_z))
    if sink <= cfg.min_sink or sink > cfg.max_trim_share * float(np.ptp(surface_z)):
        return None
    upright = (
        sq
        if _vertical_axis(sq, cfg.max_tilt_deg) is not None
        else _turned_upright(sq, cfg.revolution_tol)
    )
    axis = _vertical_axis(upright, cfg.max_tilt_deg)
    if axis is None:
        return None
    try:
        return stretched_down(upright, axis, -sink)
    except InvalidSuperquadricError:  # below the SQ's smallest scale: leave it
        return None


def _under_footprint(sq: Superquadric, points: np.ndarray) -> np.ndarray:
    """Mask (N,) of ``points`` (N, 3) whose horizontal position lies inside the SQ's
    cross-section (each point moved along world z to the SQ's centre height)."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    lifted = np.array(points, dtype=float)
    lifted[:, 2] = sq.translation[2]
    return sq.implicit(lifted) < 0.0


def _seen_through_share(
    added: np.ndarray, normals: np.ndarray, camera: np.ndarray, tree, ranges, cfg
) -> float:
    """Share of camera-facing samples of ``added`` (M, 3) that lie in front of a measured point
    on their camera ray (``tree`` over the measured points' unit ray directions)."""
    rays = added - camera
    dist = np.linalg.norm(rays, axis=1)
    view = -rays / dist[:, None]
    facing = np.einsum("ij,ij->i", normals, view) > cfg.min_view_cos
    if not np.any(facing) or tree is None:
        return 0.0
    dirs = rays[facing] / dist[facing, None]
    hits = tree.query_ball_point(dirs, cfg.ray_radius / dist[facing])
    seen = [
        bool(h) and float(np.max(ranges[h])) > r + cfg.free_space_tol
        for h, r in zip(hits, dist[facing], strict=True)
    ]
    return float(np.mean(seen))


def rest_on_support(
    fits: Sequence[tuple[int, Superquadric, np.ndarray]],
    floor_z: float,
    camera_position: np.ndarray,
    config: SupportConfig | None = None,
) -> list[SupportedSQ]:
    """Each SQ of ``fits`` (instance_id, SQ world, measured cloud (N, 3) world [m]) completed
    down to its support (see the module docstring), in the order given.

    floor_z: height of the bin floor's top [m]; camera_position: (3,) camera centre [m].
    """
    cfg = config or SupportConfig()
    camera = np.asarray(camera_position, dtype=float).reshape(3)
    clouds = [np.asarray(c, dtype=float).reshape(-1, 3) for _i, _sq, c in fits]
    clouds = [c[np.all(np.isfinite(c), axis=1)] for c in clouds]
    samples = [sq.sample_surface(cfg.n_samples) for _i, sq, _c in fits]
    measured = np.vstack(clouds) if clouds else np.zeros((0, 3))
    rays = measured - camera
    ranges = np.linalg.norm(rays, axis=1)
    tree = cKDTree(rays / ranges[:, None]) if len(measured) else None

    out = []
    for k, (_instance, sq, _cloud) in enumerate(fits):
        bottom = float(samples[k][:, 2].min())
        trimmed = trimmed_to_floor(sq, samples[k][:, 2], floor_z, cfg)
        if trimmed is not None:  # cut back by its sink under the floor
            out.append(SupportedSQ(trimmed, bottom - floor_z, -np.inf, float(floor_z)))
            continue
        axis = _vertical_axis(sq, cfg.max_tilt_deg)
        if axis is None:
            out.append(SupportedSQ(sq, 0.0, -np.inf, np.nan))
            continue
        others = [np.vstack([samples[j], clouds[j]]) for j in range(len(fits)) if j != k]
        below = np.vstack(others) if others else np.zeros((0, 3))
        below = below[below[:, 2] < bottom]
        below = below[_under_footprint(sq, below)]
        support = max(float(floor_z), float(below[:, 2].max()) if len(below) else -np.inf)
        gap = bottom - support
        chosen = SupportedSQ(sq, 0.0, -np.inf, support)
        if gap >= cfg.min_gap:
            for fraction in cfg.fractions:
                height = fraction * gap
                if height < cfg.min_gap:
                    break
                try:
                    candidate = stretched_down(sq, axis, height)
                except InvalidSuperquadricError:  # beyond the SQ's scale range: leave it
                    break
                pts = candidate.sample_surface(cfg.n_samples)
                added = pts[pts[:, 2] < bottom]
                share = _seen_through_share(
                    added, candidate.normals(added), camera, tree, ranges, cfg
                )
                if share <= cfg.max_seen_through:
                    chosen = SupportedSQ(candidate, height, bottom, support)
                    break
        out.append(chosen)
    return out
