"""Pure-superquadric synthetic scenes: SQ objects in a bin seen by near-top-down cameras.

A stand-in source for PCD-SQ pairs that needs no physics: objects come from a fixed catalogue
(object identity = catalogue index, so train and test objects can be kept apart), are posed at
random in the bin, tessellated, and rendered exactly with Open3D's ray-casting scene (Embree):
one ray per pixel gives depth and instance segmentation, like the cell's camera. Each object's
partial cloud is the back-projection of its mask, so occlusion by other objects (clutter) and
self-occlusion are real.

Camera defaults follow :class:`rgbsq.sim.config.CameraConfig` (640x480, f = 600 px, 0.70 m
above the bin). Six views per scene: one top-down, five with the optical centre moved by up to
+-6 cm and the look-at point by +-3 cm (tilts of a few degrees), as in the paper (Sec. III-A).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from rgbsq.errors import ConfigError
from rgbsq.fitting.dataset import PLACEMENTS
from rgbsq.sq.implicit import inside_outside
from rgbsq.sq.sampling import sample_surface_local

BIN_INNER = (0.40, 0.30)  # bin inner x, y size [m], centred on the world origin here
CAMERA_HEIGHT = 0.70  # [m] above the bin floor
IMAGE_SIZE = (640, 480)
FOCAL = 600.0


@dataclass(frozen=True)
class CatalogueObject:
    """One synthetic object: an SQ in its own frame (scales [m], shapes)."""

    object_id: int
    scales: np.ndarray  # (3,)
    shapes: np.ndarray  # (2,)


def make_catalogue(n_objects: int, seed: int = 1234) -> list[CatalogueObject]:
    """Deterministic catalogue: boxes, cylinders, ellipsoids and general SQs, 2-24 cm."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n_objects):
        kind = rng.integers(4)
        if kind == 0:  # box-like
            shapes = rng.uniform(0.1, 0.35, 2)
        elif kind == 1:  # cylinder-like
            shapes = np.array([rng.uniform(0.1, 0.35), rng.uniform(0.8, 1.1)])
        elif kind == 2:  # ellipsoid-like
            shapes = rng.uniform(0.8, 1.2, 2)
        else:
            shapes = rng.uniform(0.1, 1.9, 2)
        scales = np.exp(rng.uniform(np.log(0.01), np.log(0.12), 3))
        out.append(CatalogueObject(i, scales, shapes))
    return out


def radial_surface(dirs: np.ndarray, scales: np.ndarray, shapes: np.ndarray) -> np.ndarray:
    """Map unit directions (M, 3) onto the SQ surface in its frame (M, 3) [m] (log-domain F)."""
    e1, e2 = shapes
    lsq = np.log(np.maximum(dirs * dirs, 1e-12))
    lxy = np.logaddexp(lsq[:, 0] / e2, lsq[:, 1] / e2) * (e2 / e1)
    log_f = np.logaddexp(lxy, lsq[:, 2] / e1)
    return dirs * np.exp(-0.5 * e1 * log_f)[:, None] * scales


_SPHERE_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _unit_sphere(resolution: int) -> tuple[np.ndarray, np.ndarray]:
    if resolution not in _SPHERE_CACHE:
        import open3d as o3d

        m = o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=resolution)
        _SPHERE_CACHE[resolution] = (
            np.asarray(m.vertices, dtype=np.float64),
            np.asarray(m.triangles, dtype=np.int32),
        )
    return _SPHERE_CACHE[resolution]


def sq_mesh(scales: np.ndarray, shapes: np.ndarray, resolution: int = 32):
    """Tessellated SQ in its frame: vertices (V, 3) [m], triangles (F, 3)."""
    v, f = _unit_sphere(resolution)
    return radial_surface(v, scales, shapes), f


def look_at_pose(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_world_camera (4, 4), optical frame (z forward, y down, image-up = world +y)."""
    z = target - position
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 1.0, 0.0])
    x = x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = position
    return T


def view_poses(rng: np.random.Generator, n_views: int = 6) -> list[np.ndarray]:
    """One top-down camera over the bin centre plus ``n_views - 1`` perturbed ones."""
    top = np.array([0.0, 0.0, CAMERA_HEIGHT])
    poses = [look_at_pose(top, np.zeros(3))]
    for _ in range(n_views - 1):
        pos = top + np.r_[rng.uniform(-0.06, 0.06, 2), rng.uniform(-0.05, 0.05)]
        tgt = np.r_[rng.uniform(-0.03, 0.03, 2), 0.0]
        poses.append(look_at_pose(pos, tgt))
    return poses


@dataclass(frozen=True)
class SceneObject:
    object_id: int
    scales: np.ndarray
    shapes: np.ndarray
    T_world_sq: np.ndarray  # (4, 4)


#: vertical step of the stacking search [m]: a stacked object rests within this of what holds it
STACK_STEP_M = 0.002
_STACK_RANGE_M = 0.6  # highest lift searched above the floor contact [m]


def random_scene(
    rng: np.random.Generator,
    catalogue: list[CatalogueObject],
    ids: np.ndarray,
    n_objects: int,
    placement: str = "stacked",
) -> list[SceneObject]:
    """Place ``n_objects`` catalogue objects (drawn from ``ids``) at random poses in the bin.

    Orientation and xy position are uniform. ``placement``:

    - ``"stacked"`` (default): each object in turn is lowered vertically from above until it
      rests on the floor (z = 0) or on an object placed before it (within ``STACK_STEP_M``), so
      no two objects overlap, as in a bin objects were dropped into (the pile is not settled by
      physics: an object may balance on an edge);
    - ``"overlapping"``: the object's lowest point on the floor plus a random lift of up to
      4 cm in clutter, ignoring the others: objects interpenetrate (how the data of the
      committed checkpoints was made; kept to reproduce it). In the 500-pair unseen evaluation
      set made this way, 28 % of the clutter pairs had more than 30 % of their surface inside
      another object (58 % more than 10 %).

    Both draw the same random numbers, so a seed gives the same objects, orientations and xy
    positions in either placement.
    """
    if placement not in PLACEMENTS:
        raise ConfigError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    out: list[SceneObject] = []
    placed: list[_Samples] = []
    for oid in rng.choice(ids, size=n_objects, replace=True):
        obj = catalogue[int(oid)]
        R = Rotation.random(random_state=rng).as_matrix()
        half = np.array(BIN_INNER) / 2 - 0.03
        lift = rng.uniform(0.0, 0.04) if n_objects > 1 else 0.0
        t = np.r_[rng.uniform(-half, half), 0.0]
        if placement == "stacked":
            samples = _Samples.of(obj, R)
            t[2] = _resting_height(samples, t[:2], placed)
            placed.append(samples.moved(t))
        else:
            t[2] = lift - (sq_mesh(obj.scales, obj.shapes, 12)[0] @ R.T)[:, 2].min()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        out.append(SceneObject(obj.object_id, obj.scales, obj.shapes, T))
    return out


def surface_inside_shares(sqs: list, n_samples: int = 800) -> np.ndarray:
    """Per SQ of ``sqs`` (:class:`rgbsq.sq.Superquadric`, one frame): the share of ``n_samples``
    near-uniform samples of its surface that lie inside any of the others (F − 1 < 0), (n,)."""
    out = np.zeros(len(sqs))
    for k, sq in enumerate(sqs):
        pts = sq.to_parent(sample_surface_local(sq.scales, sq.shapes, n_samples))
        inside = np.zeros(len(pts), dtype=bool)
        for j, other in enumerate(sqs):
            if j != k:
                inside |= other.implicit(pts) < 0.0
        out[k] = inside.mean()
    return out


@dataclass(frozen=True)
class _Samples:
    """An object's surface samples for the overlap tests of the stacked placement.

    coarse: (Vc, 3) mesh vertices, dense: (Vd, 3) near-uniform surface points [m] (rotated, about
    ``centre``); scales, shapes, R: the SQ; centre: (3,) [m] where it is (zeros until placed).
    """

    coarse: np.ndarray
    dense: np.ndarray
    scales: np.ndarray
    shapes: np.ndarray
    R: np.ndarray
    centre: np.ndarray

    @staticmethod
    def of(obj: CatalogueObject, R: np.ndarray) -> _Samples:
        coarse = sq_mesh(obj.scales, obj.shapes, 16)[0] @ R.T
        dense = sample_surface_local(obj.scales, obj.shapes, _DENSE_SAMPLES) @ R.T
        return _Samples(coarse, dense, obj.scales, obj.shapes, R, np.zeros(3))

    def moved(self, centre: np.ndarray) -> _Samples:
        c = np.asarray(centre, dtype=float)
        return _Samples(
            self.coarse + c, self.dense + c, self.scales, self.shapes, self.R, c.copy()
        )

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Which points (..., 3) [m] lie inside this (placed) SQ."""
        local = (points - self.centre) @ self.R
        F = inside_outside(local.reshape(-1, 3), self.scales, self.shapes)
        return (F < 1.0).reshape(points.shape[:-1])


_DENSE_SAMPLES = 1500  # spacing below 1 cm on the largest catalogue objects


def _collides(
    new: _Samples, centres: np.ndarray, placed: list[_Samples], dense: bool
) -> np.ndarray:
    """For candidate centres (Z, 3) [m] of ``new``: does it overlap any of ``placed``? (Z,)

    Overlap = a surface sample of one inside the other, tested both ways on the coarse
    (mesh vertices) or the dense samples."""
    pts_new = new.dense if dense else new.coarse
    hit = np.zeros(len(centres), dtype=bool)
    for other in placed:
        pts_other = other.dense if dense else other.coarse
        # only heights at which the two vertical extents meet can overlap
        z = centres[:, 2]
        near = (z + pts_new[:, 2].max() >= pts_other[:, 2].min()) & (
            z + pts_new[:, 2].min() <= pts_other[:, 2].max()
        )
        near &= ~hit
        if not near.any():
            continue
        c = centres[near]
        h = other.inside(pts_new[None] + c[:, None]).any(axis=1)
        h |= new.inside(pts_other[None] - c[:, None]).any(axis=1)  # new is at the origin
        hit[np.flatnonzero(near)[h]] = True
    return hit


def _resting_height(new: _Samples, xy: np.ndarray, placed: list[_Samples]) -> float:
    """Lowest centre height [m], from the lowest point on the floor upwards in steps of
    ``STACK_STEP_M``, at which ``new`` (centred at ``xy``) overlaps none of ``placed``: screened
    on the mesh vertices at every height, confirmed on the dense samples."""
    z_floor = -float(new.dense[:, 2].min())
    zs = z_floor + np.arange(0.0, _STACK_RANGE_M, STACK_STEP_M)
    centres = np.column_stack([np.broadcast_to(xy, (len(zs), 2)), zs])
    if not placed:
        return z_floor
    for k in np.flatnonzero(~_collides(new, centres, placed, dense=False)):
        if not _collides(new, centres[k : k + 1], placed, dense=True)[0]:
            return float(zs[k])
    return float(zs[-1])


_RAYS: list[np.ndarray] = []


def _pixel_rays() -> np.ndarray:
    """(H * W, 3) camera-frame ray directions with unit z (row-major pixels)."""
    if _RAYS:
        return _RAYS[0]
    w, h = IMAGE_SIZE
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack(
        [(u - (w - 1) / 2) / FOCAL, (v - (h - 1) / 2) / FOCAL, np.ones_like(u, float)], axis=-1
    ).reshape(-1, 3)
    _RAYS.append(rays)
    return rays


def render_partial_clouds(
    objects: list[SceneObject], T_world_camera: np.ndarray, min_points: int = 1
) -> dict[int, np.ndarray]:
    """Ray-cast one view; returns {scene index: (N, 3) visible points in the camera frame [m]}."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    R, o = T_world_camera[:3, :3], T_world_camera[:3, 3]
    verts = []
    for obj in objects:
        v, f = sq_mesh(obj.scales, obj.shapes)
        v = v @ obj.T_world_sq[:3, :3].T + obj.T_world_sq[:3, 3]
        verts.append(v)
        scene.add_triangles(v.astype(np.float32), f.astype(np.uint32))
    # only cast the pixels inside the objects' projected bounding box (exact, much faster)
    v_cam = (np.concatenate(verts) - o) @ R
    uv = v_cam[:, :2] / np.maximum(v_cam[:, 2:3], 1e-3) * FOCAL
    w, h = IMAGE_SIZE
    c = np.array([(w - 1) / 2, (h - 1) / 2])
    u0, v0 = np.floor(uv.min(0) + c).astype(int) - 1
    u1, v1 = np.ceil(uv.max(0) + c).astype(int) + 1
    u0, u1, v0, v1 = max(u0, 0), min(u1, w - 1), max(v0, 0), min(v1, h - 1)
    if u1 < u0 or v1 < v0:
        return {}
    d_cam = _pixel_rays().reshape(h, w, 3)[v0 : v1 + 1, u0 : u1 + 1].reshape(-1, 3)
    rays = np.concatenate([np.broadcast_to(o, d_cam.shape), d_cam @ R.T], axis=1)
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    depth = hit["t_hit"].numpy()  # ray direction has unit z, so t_hit is the z depth
    gid = hit["geometry_ids"].numpy().astype(np.int64)
    valid = np.isfinite(depth) & (gid < len(objects))
    pts = d_cam[valid] * depth[valid, None]
    gid = gid[valid]
    order = np.argsort(gid, kind="stable")
    gid, pts = gid[order], pts[order]
    bounds = np.searchsorted(gid, np.arange(len(objects) + 1))
    return {
        k: pts[bounds[k] : bounds[k + 1]]
        for k in range(len(objects))
        if bounds[k + 1] - bounds[k] >= min_points
    }
