"""Pushes that free an object lying against a bin wall or a neighbour, when no grasp is left.

A parallel gripper cannot take an object pressed against a wall when the only lines across it
run through the wall: a finger needs ~19 mm beside the object (the 2F-85's finger plus padding).
Real cells then nudge the object. :func:`push_candidates` plans that nudge from the SQ scene:
the closed fingers come down (leaning away from the wall if the palm needs it) onto the
object's top, on its wall side, press a couple of
millimetres into it and drag it horizontally away from the wall(s) it touches (a lying cylinder
rolls, a box slides on the friction of the pads), then retreat straight up. Every pose is
checked in the same planning scene as a grasp (the closed gripper may touch only the target with
its fingers; palm and wrist touch nothing; bin walls and other objects stay clear along the
vertical approach, the drag and the lift), so a push never runs the palm into a wall. The bin
content no instance holds (:mod:`rgbsq.perception.unsegmented`), where given, is in that scene
as it is for a grasp, and the target must not be dragged into it either: a push cannot drive
an object into one the masks missed.

Nothing here attaches the object to the gripper: it moves only by contact and friction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rgbsq.errors import ConfigError
from rgbsq.grasping.config import GraspPlannerConfig, _check_range
from rgbsq.grasping.planner import build_scene, owners_of_unsegmented
from rgbsq.grasping.ranking import flagged_last
from rgbsq.grasping.types import BinGeometry, SceneObject
from rgbsq.grasping.unsegmented import finite_points

#: the name, in :attr:`PushCandidate.walls`, of unsegmented bin content near the target
UNSEGMENTED_NEAR = "unsegmented"


@dataclass(frozen=True)
class PushConfig:
    """Tunables of the wall push (lengths [m]).

    wall_gap: objects whose surface comes nearer than this to a wall or another object are
        push targets.
    distance: length of the drag away from the wall(s).
    press_depth: how far the fingertips go below the object's top surface at the contact.
        The arm is position controlled, so a rigid object cannot give way: in the PyBullet
        cell it is driven down into the bin floor (``rgbsq eval push --json``, 6 seeded
        12-object scenes, 3 wall / neighbour pushes each on the true SQs: median sinking under
        the press 2.9 mm at 2 mm, 6.7 mm at 6 mm), and a real arm would meet its force limit.
        At 6 mm a standing box_small in the cell controller's node test toppled backwards
        against the drag (about 10 mm, once 33 mm, of a 35 mm push); at 2 mm it slid forwards.
        The same eval, 2 mm against 6 mm: median progress 0.47 against 0.29 of the drag,
        moved backwards 4 of 18 (worst 10.1 mm) against 1 of 17 (9.2 mm), turned over 5 of 18
        against 3 of 17.
    contact_fractions: contact points tried, from the object's centre towards the wall, as
        fractions of its horizontal extent on that side (the first collision-free one is kept).
    tilts_deg: approach tilts tried, the gripper body leaning away from the wall / neighbour
        (so that the palm clears a wall top next to a low object).
    path_samples: poses checked along the drag (both ends included).
    nudge_open: when no object is cramped (or none of their pushes is free), also nudge the
        objects that lie in the open towards the bin centre (their SQ may be off, e.g. a
        channel or a cup fitted badly in the pose it fell in; moved, it is seen and fitted
        anew). Listed after every cramped push, walls named ``("open",)``.
    floor_clearance: the fingertips stay this far above the bin floor.
    n_surface_samples: SQ surface samples used for the extents and the top height.
    own_fringe: unsegmented points no SQ owns whose nearest instance-cloud point is the
        target's and lies within this distance are the target's own fringe (mask-edge pixels
        its SQ does not reach), not a neighbour it is pushed away from or must not be dragged
        into. Without it, a can against a wall whose fringe stood 10 mm off its SQ on the
        free side was pushed 50° off the wall's normal and 3/10 as far; with it, straight
        and the full distance (a fringe 20 mm off still blocks the push)
        (``test/unit/test_grasping_push.py``).
    """

    wall_gap: float = 0.022
    distance: float = 0.07
    press_depth: float = 0.002
    contact_fractions: tuple[float, ...] = (0.5, 0.3, 0.0)
    tilts_deg: tuple[float, ...] = (0.0, 20.0, 35.0)
    path_samples: int = 5
    nudge_open: bool = True
    floor_clearance: float = 0.003
    n_surface_samples: int = 600
    own_fringe: float = 0.012

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("wall_gap", 0.0, 0.2),
            ("distance", 0.005, 0.3),
            ("press_depth", 0.0, 0.03),
            ("floor_clearance", 0.0, 0.05),
            ("own_fringe", 0.0, 0.05),
        ):
            _check_range(self, name, lo, hi)
        fr = tuple(self.contact_fractions)
        if not fr or not all(isinstance(f, int | float) and 0.0 <= f <= 1.0 for f in fr):
            raise ConfigError(f"PushConfig.contact_fractions must lie in [0, 1], got {fr}")
        tilts = tuple(self.tilts_deg)
        if not tilts or not all(isinstance(t, int | float) and 0.0 <= t <= 60.0 for t in tilts):
            raise ConfigError(f"PushConfig.tilts_deg must lie in [0, 60] deg, got {tilts}")
        if not isinstance(self.path_samples, int) or not 2 <= self.path_samples <= 50:
            raise ConfigError(
                f"PushConfig.path_samples must be an int in [2, 50], got {self.path_samples!r}"
            )
        if not isinstance(self.n_surface_samples, int) or self.n_surface_samples < 50:
            raise ConfigError("PushConfig.n_surface_samples must be an int >= 50")


@dataclass(frozen=True, eq=False)
class PushCandidate:
    """One collision-checked push (world frame).

    T_world_start: (4, 4) TCP with the closed fingertips ``press_depth`` below the top surface
        (z = approach, down, possibly leaning); T_world_end: (4, 4) the same after the drag.
    direction: (3,) unit horizontal drag direction; distance [m]; wall_gap: the target's
    smallest gap to a wall or neighbour before the push [m]; walls: names of the walls
    (``bin/wall_x+`` …), neighbours (``obj/<id>``) and unsegmented content
    (:data:`UNSEGMENTED_NEAR`) it is near.
    """

    instance_id: int
    T_world_start: np.ndarray
    T_world_end: np.ndarray
    direction: np.ndarray
    distance: float
    wall_gap: float
    walls: tuple[str, ...]


def wall_gaps(points_world: np.ndarray, bin_geometry: BinGeometry) -> dict[str, float]:
    """Gap [m] between the points (N, 3) and each inner wall face (negative = through it)."""
    T = bin_geometry.T_world_bin
    local = (points_world - T[:3, 3]) @ T[:3, :3]
    hx, hy = 0.5 * float(bin_geometry.inner_size[0]), 0.5 * float(bin_geometry.inner_size[1])
    return {
        "bin/wall_x+": hx - float(local[:, 0].max()),
        "bin/wall_x-": hx + float(local[:, 0].min()),
        "bin/wall_y+": hy - float(local[:, 1].max()),
        "bin/wall_y-": hy + float(local[:, 1].min()),
    }


_INWARD_LOCAL = {
    "bin/wall_x+": np.array([-1.0, 0.0, 0.0]),
    "bin/wall_x-": np.array([1.0, 0.0, 0.0]),
    "bin/wall_y+": np.array([0.0, -1.0, 0.0]),
    "bin/wall_y-": np.array([0.0, 1.0, 0.0]),
}


def _pose(tip: np.ndarray, x_axis: np.ndarray, lean: np.ndarray, tilt: float, ahead: float):
    """TCP pose (4, 4) whose fingertips are at ``tip`` (3,), approach down and leaning by
    ``tilt`` [rad] so that the gripper body sits towards the horizontal unit ``lean``."""
    z = -math.cos(tilt) * np.array([0.0, 0.0, 1.0]) - math.sin(tilt) * lean
    x = x_axis - (x_axis @ z) * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = tip - ahead * z
    return T


def _directions(
    pts: np.ndarray,
    gaps: dict[str, float],
    others: list[tuple[str, np.ndarray]],
    R_bin: np.ndarray,
    cfg: PushConfig,
) -> tuple[list[np.ndarray], float, tuple[str, ...]]:
    """(unit horizontal push directions to try, smallest gap [m], what is near) of an object
    with surface samples ``pts`` (N, 3).

    Each near wall and each near neighbour (its samples above the object's lowest point: what
    it rests on does not count) pushes the object away from it; the directions are their sum,
    each of them alone, and the sum turned by ±30°, in that order (empty when nothing is near).
    """
    away_dirs, names, smallest = [], [], np.inf
    for w, gap in gaps.items():
        if gap < cfg.wall_gap:
            away_dirs.append(R_bin @ _INWARD_LOCAL[w])
            names.append(w)
            smallest = min(smallest, gap)
    floor_of_object = float(pts[:, 2].min()) + 0.005
    for name, other_pts in others:
        lateral = other_pts[other_pts[:, 2] > floor_of_object]
        if not len(lateral):
            continue
        dist, idx = cKDTree(lateral).query(pts, k=1)
        k = int(np.argmin(dist))
        if dist[k] >= cfg.wall_gap:
            continue
        away = pts[k] - lateral[idx[k]]
        away[2] = 0.0
        if np.linalg.norm(away) < 1e-6:
            continue
        away_dirs.append(away / np.linalg.norm(away))
        names.append(name)
        smallest = min(smallest, float(dist[k]))
    out = []
    total = np.sum(away_dirs, axis=0) if away_dirs else np.zeros(3)
    total[2] = 0.0
    if np.linalg.norm(total) > 1e-6:
        total = total / np.linalg.norm(total)
        out.append(total)
    out += [np.array([v[0], v[1], 0.0]) / np.linalg.norm(v[:2]) for v in away_dirs]
    if len(out) and np.linalg.norm(total) > 0.5:
        for turn in (math.radians(30.0), -math.radians(30.0)):
            c, s_ = math.cos(turn), math.sin(turn)
            out.append(np.array([c * total[0] - s_ * total[1], s_ * total[0] + c * total[1], 0.0]))
    return out, float(smallest), tuple(names)


def _free_to_move(
    pts: np.ndarray, shift: np.ndarray, bin_geometry: BinGeometry, others_tree, margin: float
) -> bool:
    """True when the object's samples ``pts`` moved by ``shift`` (3,) stay ``margin`` [m] inside
    the bin walls and away from every other object's samples."""
    moved = pts + shift
    if min(wall_gaps(moved, bin_geometry).values()) < margin:
        return False
    return others_tree is None or float(others_tree.query(moved, k=1)[0].min()) >= margin


def _push_along(
    obj: SceneObject,
    pts: np.ndarray,
    d: np.ndarray,
    gap: float,
    near: tuple[str, ...],
    bin_geometry: BinGeometry,
    tree,
    scene,
    cfg: PushConfig,
    g,
    floor_z: float,
) -> PushCandidate | None:
    """The first collision-free push of ``obj`` along ``d`` over the contact fractions."""
    distance = next(
        (
            dist
            for dist in (cfg.distance, 0.5 * cfg.distance, 0.3 * cfg.distance)
            if _free_to_move(pts, dist * d, bin_geometry, tree, 0.003)
        ),
        None,
    )
    if distance is None:
        return None
    centre = np.asarray(obj.sq.translation, dtype=float)
    extent_back = float(np.max((pts[:, :2] - centre[:2]) @ -d[:2]))
    side = np.array([-d[1], d[0], 0.0])
    prefix = f"obj/{obj.instance_id}/"
    for frac in cfg.contact_fractions:
        xy = centre[:2] - frac * extent_back * d[:2]
        close = np.linalg.norm(pts[:, :2] - xy, axis=1) < 0.008
        if not np.any(close):
            continue
        top = float(pts[close, 2].max())
        tip = np.array([xy[0], xy[1], max(top - cfg.press_depth, floor_z + cfg.floor_clearance)])
        tips = [tip + s * distance * d for s in np.linspace(0.0, 1.0, cfg.path_samples)]
        for tilt_deg in cfg.tilts_deg:
            for x_axis in (side, d) if tilt_deg == 0.0 else (side,):
                tilt = math.radians(tilt_deg)
                poses = np.stack([_pose(t, x_axis, d, tilt, g.tip_ahead) for t in tips])
                first = scene.check_batch(
                    poses[:1], np.zeros(1), touch=prefix, attached=prefix, first_contact=True
                )
                if first[0].in_collision:
                    continue
                rest = scene.check_batch(
                    poses[1:],
                    np.zeros(len(poses) - 1),
                    sweep=False,
                    touch=prefix,
                    attached=prefix,
                    first_contact=True,
                )
                if not any(r.in_collision for r in rest):
                    return PushCandidate(
                        obj.instance_id, poses[0], poses[-1], d, distance, gap, near
                    )
    return None


def _nearest_cloud(
    points: np.ndarray, objects: Sequence[SceneObject]
) -> tuple[np.ndarray, np.ndarray]:
    """(index into ``objects`` of the instance cloud nearest each point (N, 3), -1 where no
    object has a cloud; the distance to it [m], inf there)."""
    clouds = [np.asarray(o.cloud, float).reshape(-1, 3) for o in objects]
    labels = np.concatenate([np.full(len(c), k) for k, c in enumerate(clouds)] or [[]]).astype(int)
    if not len(points) or not len(labels):
        return np.full(len(points), -1), np.full(len(points), np.inf)
    dist, idx = cKDTree(np.concatenate(clouds)).query(points, k=1)
    return labels[idx], dist


def push_candidates(
    objects: Sequence[SceneObject],
    bin_geometry: BinGeometry,
    planner_config: GraspPlannerConfig | None = None,
    config: PushConfig | None = None,
    targets: Sequence[int] | None = None,
    unsegmented: np.ndarray | None = None,
) -> list[PushCandidate]:
    """Collision-free pushes, at most one per object that lies within ``wall_gap`` of a wall or
    a neighbour, most cramped first; when there is none, nudges of the objects in the open
    (``PushConfig.nudge_open``).

    Directions are tried in the order of :func:`_directions` (away from the near walls and
    neighbours); the object, moved by the drag, must stay inside the bin and clear of the
    other objects (else 1/2 and then 3/10 of ``distance`` are tried). objects: the scene (SQs
    and clouds in the world frame, as for the grasp planner); targets: instance ids allowed as
    targets (default: all). unsegmented: (N, 3) [m, world] the bin content in no instance, as
    for :meth:`rgbsq.grasping.GraspPlanner.plan`: an obstacle to the gripper, and what does not
    belong to the target (:func:`rgbsq.grasping.unsegmented.unsegmented_owners`) is a
    neighbour it is pushed away from and must not be dragged into, except the target's own
    fringe (``PushConfig.own_fringe``); NaN rows are dropped.
    Reachability is not checked here: the caller's motion planner tries them in order.
    """
    pcfg = planner_config or GraspPlannerConfig()
    cfg = config or PushConfig()
    g = pcfg.gripper
    objects = list(objects)
    loose = finite_points(unsegmented)
    scene = build_scene(objects, bin_geometry, pcfg, unsegmented=loose)
    owner = owners_of_unsegmented(loose, objects, pcfg)
    cloud_owner, cloud_dist = _nearest_cloud(loose, objects)
    unowned_near = np.where((owner < 0) & (cloud_dist < cfg.own_fringe), cloud_owner, -1)
    R_bin = bin_geometry.T_world_bin[:3, :3]
    floor_z = float(bin_geometry.T_world_bin[2, 3])
    allowed = None if targets is None else {int(t) for t in targets}
    rng = np.random.default_rng(0)
    samples = {o.instance_id: o.sq.sample_surface(cfg.n_surface_samples, rng=rng) for o in objects}
    found: list[PushCandidate] = []
    open_objects = []  # (object, samples, smallest gap, neighbour tree) with nothing near
    for k, obj in enumerate(objects):
        if allowed is not None and obj.instance_id not in allowed:
            continue
        pts = samples[obj.instance_id]
        others = [(f"obj/{i}", p) for i, p in samples.items() if i != obj.instance_id]
        not_own = (owner != k) & (unowned_near != k)
        if np.any(not_own):
            others.append((UNSEGMENTED_NEAR, loose[not_own]))
        dirs, gap, near = _directions(pts, wall_gaps(pts, bin_geometry), others, R_bin, cfg)
        floor_of_object = float(pts[:, 2].min()) + 0.005
        lateral = [p[p[:, 2] > floor_of_object] for _, p in others]
        lateral = [p for p in lateral if len(p)]
        tree = cKDTree(np.concatenate(lateral)) if lateral else None
        if not dirs:
            open_objects.append((obj, pts, gap, tree))
        for d in dirs:
            push = _push_along(obj, pts, d, gap, near, bin_geometry, tree, scene, cfg, g, floor_z)
            if push is not None:
                found.append(push)
                break
    found.sort(key=lambda c: c.wall_gap)
    if found or not cfg.nudge_open:
        return found
    centre = bin_geometry.T_world_bin[:3, 3]
    for obj, pts, gap, tree in open_objects:
        for d in _nudge_directions(np.asarray(obj.sq.translation, float), centre, R_bin):
            push = _push_along(
                obj, pts, d, gap, ("open",), bin_geometry, tree, scene, cfg, g, floor_z
            )
            if push is not None:
                found.append(push)
                break
    return found


def _nudge_directions(
    centre: np.ndarray, bin_centre: np.ndarray, R_bin: np.ndarray
) -> list[np.ndarray]:
    """Horizontal unit directions to nudge an object lying in the open: towards the bin centre
    (or the bin's x axis when it lies within 2 cm of it), then that turned by ±90°."""
    d = np.array([bin_centre[0] - centre[0], bin_centre[1] - centre[1], 0.0])
    if np.linalg.norm(d) < 0.02:
        d = np.array([R_bin[0, 0], R_bin[1, 0], 0.0])
    d /= np.linalg.norm(d)
    return [d, np.array([-d[1], d[0], 0.0]), np.array([d[1], -d[0], 0.0])]


def fresh_pushes_first(
    candidates: Sequence[PushCandidate],
    earlier: Sequence[PushCandidate],
    radius: float = 0.02,
    max_turn_deg: float = 45.0,
) -> list[PushCandidate]:
    """``candidates`` with those that repeat an ``earlier`` push moved to the end (order kept).

    A repeat starts within ``radius`` [m] (horizontally) of an earlier push's start and drags
    within ``max_turn_deg`` of its direction: the same push planned again from the same place did
    not free its object (it was pushed and is still where it was, or it came back), so another
    object's push, if any, goes first. earlier: the pushes since the last grasp was found.
    """
    cos_max = math.cos(math.radians(max_turn_deg))

    def repeats(c: PushCandidate) -> bool:
        start = c.T_world_start[:2, 3]
        return any(
            np.linalg.norm(start - e.T_world_start[:2, 3]) <= radius
            and float(np.dot(c.direction, e.direction)) >= cos_max
            for e in earlier
        )

    return [candidates[i] for i in flagged_last([repeats(c) for c in candidates])]


def push_summary(push: PushCandidate) -> dict:
    """JSON-friendly description of a push (for pick logs)."""
    return {
        "instance": int(push.instance_id),
        "start": push.T_world_start[:3, 3].tolist(),
        "direction": push.direction.tolist(),
        "distance": push.distance,
        "wall_gap_mm": round(1e3 * push.wall_gap, 1),
        "walls": list(push.walls),
        "angle_deg": round(math.degrees(math.atan2(push.direction[1], push.direction[0])), 1),
    }
