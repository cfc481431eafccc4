"""Top-down grasps read off an object's measured cloud, for objects no SQ grasp serves.

One superquadric cannot describe a non-convex part: an upright U-channel (a 6 mm base and two
30 mm walls) is fitted as a thin plate at its inner floor, and every grasp of that plate puts
the fingertips into the bin floor. The part itself is easy to hold: across one wall's length,
or across a wall's thickness with one finger inside the channel. The cloud shows both.

:func:`cloud_grasps` samples such grasps straight from the cloud: closing lines through
``n_centres`` points spread over the cloud's footprint (farthest-point order, the centroid
first), along the two sides of the footprint's minimum-area rectangle and 15° either side of
them (``extra_yaws_deg``). Diagonal lines are left out: across a lying bottle a line 60° off
its axis meets the round surface obliquely, and six such grasps in a row (lines every 15°) let
the bottle slip during the lift in a graph evaluation; a U-channel alone over 40 seeds (with 40
px mask components) was placed 39 times with lines every 15°, 38 with these six, 34 with the
two sides only. Each line's section is the cloud within ``line_band`` of it; the grasp centres
on that section, its width is the section's extent along the line, and the TCP goes down half
the section's height above the bin floor (at most the finger length), as the OBB baseline does
(:func:`top_down_stack`). Both ends of the section must stand ``min_pad_overlap`` above the
fingertips, so that each pad closes on measured material: a line drawn diagonally over the
channel ends on its low floor plate, and closing there (the pads meeting the walls' corners at
an angle) held nothing or let the channel slip in the simulator. The planner then runs every
such grasp through the cloud check, the planning scene and reachability like any other; no SQ
quality applies to them (quality NaN). They are listed after every SQ grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from rgbsq.errors import ConfigError
from rgbsq.grasping.config import GraspPlannerConfig, _check_range
from rgbsq.grasping.sampling import CandidateSet
from rgbsq.grasping.types import BinGeometry
from rgbsq.sq.superquadric import Superquadric


@dataclass(frozen=True)
class CloudGraspConfig:
    """Sampling of :func:`cloud_grasps`.

    n_centres: closing-line centres over the cloud footprint (the centroid included).
    extra_yaws_deg: closing directions turned this much from the footprint rectangle's sides,
        besides the sides themselves [deg].
    line_band: a line's section is the cloud within this horizontal distance of it [m].
    end_zone: the section's ends are its points within this of its extremes along the line [m].
    min_section_points: cloud points a line's section needs (fewer: no grasp there).
    max_points: at most this many cloud points are used (a seeded random subset).
    max_floor_gap: with a bin, only objects whose cloud comes this close to its floor get
        grasps [m] (see :func:`cloud_grasps`).
    """

    n_centres: int = 12
    extra_yaws_deg: tuple[float, ...] = (-15.0, 15.0)
    line_band: float = 0.003
    end_zone: float = 0.004
    min_section_points: int = 8
    max_points: int = 1500
    max_floor_gap: float = 0.015

    def __post_init__(self) -> None:
        yaws = tuple(self.extra_yaws_deg)
        if not all(isinstance(a, int | float) and -90.0 < a < 90.0 for a in yaws):
            raise ConfigError(f"CloudGraspConfig.extra_yaws_deg must lie in (-90, 90), got {yaws}")
        for name in ("line_band", "end_zone", "max_floor_gap"):
            _check_range(self, name, 1e-4, 0.05)
        for name, lo, hi in (
            ("n_centres", 1, 200),
            ("min_section_points", 1, 10000),
            ("max_points", 50, 100000),
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or not lo <= value <= hi:
                raise ConfigError(
                    f"CloudGraspConfig.{name} must be an int in [{lo}, {hi}], got {value!r}"
                )


def top_down_stack(
    centre_xy: np.ndarray,
    direction_xy: np.ndarray,
    width: float,
    top: float,
    bottom: float,
    floor_z: float | None,
    com: np.ndarray,
    instance_id: int,
    cfg: GraspPlannerConfig,
    turn_deg: float = 0.0,
) -> CandidateSet:
    """Straight-down grasps on one closing line: the deepest with the TCP ``min(h / 2,
    palm_behind − palm_clearance)`` below ``top`` (h = top − bottom [m]), then up to
    ``n_depths − 1`` shallower ones ``depth_step`` apart; with a bin (``floor_z``) the
    fingertips stay ``palm_clearance`` above its floor.

    centre_xy, direction_xy: (2,) grasp centre [m] and unit closing direction; width [m]: the
    object's extent along it; com: (3,) the object's centre [m] for the ranking distance;
    turn_deg: how far the line turns from the object's faces [deg] (the ranking's tier).
    A width beyond the stroke (with ``opening_margin``) gives no grasp ("too_wide").
    """
    g = cfg.gripper
    depth = min(0.5 * (top - bottom), g.palm_behind - cfg.palm_clearance)
    z_min = -np.inf if floor_z is None else floor_z + g.tip_ahead + cfg.palm_clearance
    zs = np.unique(np.maximum(top - depth + cfg.depth_step * np.arange(cfg.n_depths), z_min))
    if width + cfg.opening_margin > g.stroke:
        return CandidateSet.empty({"too_wide": len(zs)})
    x = np.array([direction_xy[0], direction_xy[1], 0.0])
    z = np.array([0.0, 0.0, -1.0])
    n = len(zs)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:, :3, 3] = np.column_stack([np.full(n, centre_xy[0]), np.full(n, centre_xy[1]), zs])
    pos = T[:, :3, 3]
    return CandidateSet(
        T_world_tcp=T,
        width=np.full(n, width),
        opening=np.full(n, min(g.stroke, width + cfg.opening_margin)),
        contacts=np.stack([pos + 0.5 * width * x, pos - 0.5 * width * x], axis=1),
        top_down=np.ones(n),
        com_distance=np.linalg.norm(pos - com, axis=1),
        instance_id=np.full(n, instance_id),
        rejected={},
        turn_deg=np.full(n, abs(float(turn_deg))),
    )


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (2,), axes (2, 2) rows = unit sides, extents (2,) [m]) of the minimum-area
    rectangle around points (N, 2) (rotating calipers over the convex-hull edges)."""
    pts = np.asarray(xy, dtype=float)
    try:
        hull = pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        hull = pts
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    edges = edges[np.linalg.norm(edges, axis=1) > 1e-12]
    if len(edges) == 0:
        edges = np.array([[1.0, 0.0]])
    u = edges / np.linalg.norm(edges, axis=1, keepdims=True)
    v = np.column_stack([-u[:, 1], u[:, 0]])
    pu, pv = hull @ u.T, hull @ v.T  # (H, E)
    ext_u, ext_v = np.ptp(pu, axis=0), np.ptp(pv, axis=0)
    k = int(np.argmin(ext_u * ext_v))
    mid_u = 0.5 * (pu[:, k].min() + pu[:, k].max())
    mid_v = 0.5 * (pv[:, k].min() + pv[:, k].max())
    centre = mid_u * u[k] + mid_v * v[k]
    return centre, np.stack([u[k], v[k]]), np.array([ext_u[k], ext_v[k]])


def _spread(xy: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` points of ``xy`` (N, 2) in farthest-point order from the centroid."""
    chosen = [int(np.argmin(np.linalg.norm(xy - xy.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(xy - xy[chosen[0]], axis=1)
    while len(chosen) < min(k, len(xy)):
        nxt = int(np.argmax(dist))
        if dist[nxt] <= 0.0:
            break
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(xy - xy[nxt], axis=1))
    return np.array(chosen, dtype=int)


def cloud_grasps(
    cloud_world: np.ndarray,
    instance_id: int,
    cfg: GraspPlannerConfig,
    bin_geometry: BinGeometry | None,
    config: CloudGraspConfig | None = None,
) -> CandidateSet:
    """Straight-down grasp candidates of one object from its measured cloud (N, 3) [m, world]
    (see the module docstring); empty when the cloud has fewer than ``min_section_points``.

    The grasp depth is half the object's height, known only when the object stands on the bin
    floor: with a bin, an object whose measured points all stay more than ``max_floor_gap``
    above its floor (lying on others, or round and seen from above down to its widest line
    only) gets none. Bottles so grasped slipped in the pads: 41 picks in 53 attempts over 12
    scenes of bottles alone, against 39 in 39 with no fallback.
    """
    ccfg = config or CloudGraspConfig()
    pts = np.asarray(cloud_world, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < ccfg.min_section_points:
        return CandidateSet.empty()
    if len(pts) > ccfg.max_points:
        pts = pts[np.random.default_rng(0).choice(len(pts), ccfg.max_points, replace=False)]
    floor_z = None if bin_geometry is None else float(bin_geometry.T_world_bin[2, 3])
    if floor_z is not None and float(pts[:, 2].min()) - floor_z > ccfg.max_floor_gap:
        return CandidateSet.empty()
    bottom = float(pts[:, 2].min()) if floor_z is None else floor_z
    com = pts.mean(axis=0)
    xy = pts[:, :2]
    _, sides, _ = min_area_rectangle(xy)
    base = float(np.arctan2(sides[0, 1], sides[0, 0]))
    turns_deg = np.array([0.0, *ccfg.extra_yaws_deg])
    turns_deg = np.concatenate([turns_deg, turns_deg])  # per closing direction
    yaws = base + np.deg2rad(turns_deg) + np.repeat([0.0, 0.5 * np.pi], len(turns_deg) // 2)
    dirs = np.column_stack([np.cos(yaws), np.sin(yaws)])  # (Y, 2)
    normals = np.column_stack([-dirs[:, 1], dirs[:, 0]])
    tip_ahead = cfg.gripper.tip_ahead
    sets, shallow = [], 0
    for c in xy[_spread(xy, ccfg.n_centres)]:
        rel = xy - c
        along, across = rel @ dirs.T, rel @ normals.T  # (N, Y)
        for j in range(len(dirs)):
            band = np.abs(across[:, j]) < ccfg.line_band
            if np.count_nonzero(band) < ccfg.min_section_points:
                continue
            s, z = along[band, j], pts[band, 2]
            lo, hi = float(s.min()), float(s.max())
            ends_top = min(
                float(z[s < lo + ccfg.end_zone].max()), float(z[s > hi - ccfg.end_zone].max())
            )
            stack = top_down_stack(
                c + 0.5 * (lo + hi) * dirs[j],
                dirs[j],
                hi - lo,
                float(z.max()),
                bottom,
                floor_z,
                com,
                instance_id,
                cfg,
                turns_deg[j],
            )
            tips = stack.T_world_tcp[:, 2, 3] - tip_ahead
            held = ends_top - tips >= cfg.min_pad_overlap
            shallow += int(np.count_nonzero(~held))
            sets.append(stack.take(np.flatnonzero(held)))
    out = CandidateSet.concatenate(sets)
    if shallow:
        out.rejected["cloud_mismatch"] = out.rejected.get("cloud_mismatch", 0) + shallow
    return out


def wants_cloud_grasps(
    sq: Superquadric,
    cloud_world: np.ndarray,
    bin_geometry: BinGeometry | None,
    max_top: float,
    mesh_resolution: int = 24,
) -> bool:
    """Whether an object that keeps no SQ grasp should get :func:`cloud_grasps`.

    Only where the SQ's highest point stands at most ``max_top`` [m] above the bin floor
    (without a bin: above the cloud's lowest point): such an SQ is a plate the pads cannot
    close on without their tips going into the floor, while the object may stand taller than
    its fit, as an upright U-channel does, fitted as the plate of its inner floor (its tops
    seen, if at all, as mask components too small to keep). A taller SQ that keeps no grasp
    says the object is round, blocked by its neighbours or sunk in the fit; under ToF noise
    (in process, seeds 0-3) 6 of 11 cloud grasps on such objects failed, 5 on one spindle whose
    fit reached below the floor, so those objects wait for a push instead.
    """
    pts = np.asarray(cloud_world, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return False
    if bin_geometry is None:
        floor_z = float(pts[:, 2].min())
    else:
        floor_z = float(bin_geometry.T_world_bin[2, 3])
    top_z = float(sq.mesh(mesh_resolution)[0][:, 2].max())
    return top_z - floor_z <= max_top
