"""PyBullet body helpers: spawning object specs, fixture geometry, link poses and meshes.

PyBullet reports a base pose at the body's *inertial* frame; everything here converts to the
link frame (the URDF link / the frame the render mesh is given in), so
``T_world_object = T_world_inertial @ inv(T_link_inertial)``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rgbsq.geometry.transforms import (
    as_transform,
    invert_transform,
    quat_xyzw_from_matrix,
    rotation_from_quat_xyzw,
)
from rgbsq.sim import meshes
from rgbsq.sim.config import BinConfig
from rgbsq.sim.objects import ObjectSpec


def _pose_T(pos, orn) -> np.ndarray:
    return as_transform(rotation_from_quat_xyzw(orn), pos)


def base_T_world_link(p, client: int, body: int) -> np.ndarray:
    """Pose (4, 4) of a body's base link frame in the world."""
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    dyn = p.getDynamicsInfo(body, -1, physicsClientId=client)
    return _pose_T(pos, orn) @ invert_transform(_pose_T(dyn[3], dyn[4]))


def link_T_world(p, client: int, body: int, link: int) -> np.ndarray:
    """Pose (4, 4) of link ``link`` (-1 = base) in the world (URDF link frame)."""
    if link < 0:
        return base_T_world_link(p, client, body)
    st = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    return _pose_T(st[4], st[5])


def spawn_object(p, client: int, spec: ObjectSpec, T_world_object: np.ndarray) -> int:
    """Create a dynamic body for ``spec`` with its object frame at ``T_world_object``."""
    T = np.asarray(T_world_object, float)
    pos, orn = T[:3, 3].tolist(), quat_xyzw_from_matrix(T[:3, :3]).tolist()
    if spec.urdf_path:
        body = p.loadURDF(spec.urdf_path, pos, orn, physicsClientId=client)
    else:
        if spec.collision_primitive:
            kind, dims = spec.collision_primitive
            if kind == "box":
                col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(dims),
                                             physicsClientId=client)  # fmt: skip
            elif kind == "cylinder":
                col = p.createCollisionShape(p.GEOM_CYLINDER, radius=dims[0], height=dims[1],
                                             physicsClientId=client)  # fmt: skip
            else:
                col = p.createCollisionShape(p.GEOM_SPHERE, radius=dims[0],
                                             physicsClientId=client)  # fmt: skip
        elif spec.collision_file:
            col = p.createCollisionShape(
                p.GEOM_MESH,
                fileName=spec.collision_file,
                meshScale=[spec.collision_scale] * 3,
                physicsClientId=client,
            )
        elif len(spec.collision_parts) == 1:
            col = p.createCollisionShape(
                p.GEOM_MESH, vertices=spec.collision_parts[0].tolist(), physicsClientId=client
            )
        else:  # compound: PyBullet makes one convex hull per OBJ object group
            col = p.createCollisionShape(
                p.GEOM_MESH, fileName=str(parts_obj_file(spec.collision_parts)),
                physicsClientId=client,
            )  # fmt: skip
        body = p.createMultiBody(
            baseMass=spec.mass,
            baseCollisionShapeIndex=col,
            basePosition=pos,
            baseOrientation=orn,
            baseInertialFramePosition=list(spec.centre_of_mass),
            physicsClientId=client,
        )
    p.changeDynamics(
        body,
        -1,
        lateralFriction=spec.friction,
        rollingFriction=2e-3,
        spinningFriction=2e-3,
        physicsClientId=client,
    )
    return body


def parts_obj_file(parts: tuple[np.ndarray, ...]) -> Path:
    """OBJ file (cached by content) holding the convex hull of each part as its own object."""
    import hashlib
    import os

    from scipy.spatial import ConvexHull

    from rgbsq.sim.mesh_sources import cache_dir

    h = hashlib.sha1()
    for v in parts:
        h.update(np.ascontiguousarray(v, np.float64).tobytes())
    path = cache_dir() / "parts" / f"{h.hexdigest()[:20]}.obj"
    if path.exists():
        return path
    lines, base = [], 1
    for k, v in enumerate(parts):
        hull = ConvexHull(v)
        used = np.unique(hull.simplices)
        remap = {int(u): i for i, u in enumerate(used)}
        lines.append(f"o part{k}")
        lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in v[used]]
        lines += [f"f {remap[a] + base} {remap[b] + base} {remap[c] + base}"
                  for a, b, c in hull.simplices]  # fmt: skip
        base += len(used)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}.obj")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)
    return path


def bin_boxes(
    cfg: BinConfig, floor_thickness: float | None = None
) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """Boxes (full extents, centre) [m] of a bin in its own frame (origin: inner floor centre).

    floor_thickness: the floor box's thickness below the inner floor surface (default the
    wall thickness). The physics body takes a thicker one: a floor box only 1 cm thick lets a
    thin object pressed into it from above (a finger pushing a 6 mm plate) be resolved out
    through its underside, whereas a real floor rests on the table and cannot be passed.
    """
    lx, ly, h = cfg.inner_size
    w = cfg.wall
    t = w if floor_thickness is None else float(floor_thickness)
    if not t > 0:
        raise ValueError(f"floor_thickness must be > 0 m, got {t}")
    ox, oy = lx + 2 * w, ly + 2 * w
    return [
        ((ox, oy, t), (0.0, 0.0, -t / 2)),
        ((w, oy, h), (-(lx + w) / 2, 0.0, h / 2)),
        ((w, oy, h), ((lx + w) / 2, 0.0, h / 2)),
        ((lx, w, h), (0.0, -(ly + w) / 2, h / 2)),
        ((lx, w, h), (0.0, (ly + w) / 2, h / 2)),
    ]


def spawn_static_boxes(p, client: int, boxes, T_world_frame: np.ndarray, friction=0.6) -> int:
    """One static multibody made of boxes (extents, centre) given in ``T_world_frame``."""
    T = np.asarray(T_world_frame, float)
    col = p.createCollisionShapeArray(
        [p.GEOM_BOX] * len(boxes),
        halfExtents=[[e / 2 for e in ext] for ext, _ in boxes],
        collisionFramePositions=[list(c) for _, c in boxes],
        physicsClientId=client,
    )
    body = p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=col,
        basePosition=T[:3, 3].tolist(),
        baseOrientation=quat_xyzw_from_matrix(T[:3, :3]).tolist(),
        physicsClientId=client,
    )
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def boxes_mesh(boxes) -> meshes.Mesh:
    return meshes.merge([meshes.box_mesh(e, c) for e, c in boxes])


def body_visual_meshes(p, client: int, body: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Render meshes of every link of a URDF body (e.g. the robot): ``(link, V_link, F)``.

    Uses ``getVisualShapeData`` (frames relative to the URDF link frame). Mesh files are read
    as OBJ directly, other formats (STL, DAE, PLY) through Open3D; unreadable ones are skipped.
    """
    out = []
    for vis in p.getVisualShapeData(body, physicsClientId=client):
        link, gtype, dims, fname, lpos, lorn = vis[1], vis[2], vis[3], vis[4], vis[5], vis[6]
        if gtype == p.GEOM_BOX:
            V, F = meshes.box_mesh(tuple(dims))
        elif gtype == p.GEOM_SPHERE:
            r = dims[0]
            V, F = meshes.superquadric_mesh((r, r, r), (1.0, 1.0), 12, 24)
        elif gtype in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
            h, r = dims[0], dims[1]
            e1 = 0.05 if gtype == p.GEOM_CYLINDER else 0.6
            V, F = meshes.superquadric_mesh((r, r, h / 2 + (r if e1 > 0.1 else 0)), (e1, 1.0),
                                            12, 24)  # fmt: skip
        elif gtype == p.GEOM_MESH:
            path = Path(fname.decode() if isinstance(fname, bytes) else fname)
            mesh = _read_any_mesh(path)
            if mesh is None:
                continue
            V, F = mesh
            V = V * np.asarray(dims, float)
        else:
            continue
        out.append((link, *meshes.transform((V, F), _pose_T(lpos, lorn))))
    return out


def _read_any_mesh(path: Path) -> meshes.Mesh | None:
    from rgbsq.sim.mesh_sources import read_obj

    try:
        if path.suffix.lower() == ".obj":
            return read_obj(path)
        import open3d as o3d

        m = o3d.io.read_triangle_mesh(str(path))
        if len(m.triangles) == 0:
            return None
        return np.asarray(m.vertices, float), np.asarray(m.triangles, np.int64)
    except (OSError, ValueError):
        return None
