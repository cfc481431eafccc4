"""A MoveIt-like planning scene in python-fcl for checking gripper poses (no arm links).

World objects are named (``bin/floor``, ``obj/<id>/sq``, ``obj/<id>/cloud`` …); their FCL
geometry is built once (boxes, the convex hull of an SQ mesh — exact for ε ≤ 2 —, one box per
occupied voxel of an observed cloud) and ``move`` only updates transforms (ros2.md §8–9). A
cloud's voxel boxes share its name (one named object, several FCL elements); building one box per
voxel is ~100× faster in python-fcl than a BVH mesh of the voxels (whose ``addSubModel`` costs
~20 µs per triangle here).

The gripper is the 2F-85 of :class:`GripperGeometry`: ``gripper/palm``, ``gripper/wrist``,
``gripper/finger_left`` (−x) and ``gripper/finger_right`` (+x), opened to the requested width,
each padded. By default every part is swept along its approach from the pre-grasp
(``standoff`` back along −z_tcp) to the grasp pose, and, when ``lift > 0``, checked at
``lift_samples`` poses raised along world +z with the ``attached`` objects ignored (they move
with the gripper; the held object's own sweep through the scene is not modelled).

Allowed collisions (:meth:`set_allowed`, MoveIt's ACM: ``True`` = contact ignored) match names
or prefixes ending in ``/`` (``obj/3/`` matches ``obj/3/sq`` and ``obj/3/cloud``). The grasp
planner allows ``obj/<target>/`` ↔ both fingers (the pads must touch the target) but never the
palm or wrist.

Broad phase: world AABBs in numpy, vectorised over candidates; narrow phase: ``fcl.collide``
only for AABB-overlapping, not-allowed pairs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np
from scipy.spatial import ConvexHull

from rgbsq.errors import InvalidInputError
from rgbsq.grasping.config import GripperGeometry
from rgbsq.sq import Superquadric

GRIPPER_PARTS: tuple[str, ...] = (
    "gripper/palm",
    "gripper/wrist",
    "gripper/finger_left",
    "gripper/finger_right",
)
_FINGERS = (2, 3)
_CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


@dataclass(frozen=True)
class CollisionReport:
    """Result of one gripper check.

    in_collision: any not-allowed contact.
    contacts: {(gripper part, world object): number of contacts} of not-allowed pairs.
    min_clearance: smallest distance [m] between gripper parts and not-allowed objects
        (0 in contact; NaN unless requested).
    """

    in_collision: bool
    contacts: dict[tuple[str, str], int]
    min_clearance: float = float("nan")


@dataclass
class _WorldObject:
    """One FCL element of a named object; ``T_obj_elem`` places it in the object frame."""

    name: str
    obj: fcl.CollisionObject
    local_vertices: np.ndarray  # (V, 3) in the element frame, for the AABB
    T_obj_elem: np.ndarray
    T_world_obj: np.ndarray
    aabb: np.ndarray  # (2, 3)

    @property
    def T_world_elem(self) -> np.ndarray:
        return self.T_world_obj @ self.T_obj_elem


def _to_fcl_transform(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def voxel_centres(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Centres (n, 3) [m] of the voxels of edge ``voxel_size`` occupied by ``points`` (N, 3)."""
    cells = np.unique(
        np.floor(np.asarray(points, dtype=float) / voxel_size).astype(np.int64), axis=0
    )
    return (cells + 0.5) * voxel_size


class PlanningScene:
    """Named world objects, an allowed-collision matrix and a padded 2F-85 to check."""

    def __init__(
        self,
        gripper: GripperGeometry | None = None,
        standoff: float = 0.10,
        lift: float = 0.0,
        lift_samples: int = 3,
    ) -> None:
        self.gripper = gripper or GripperGeometry()
        if standoff < 0 or lift < 0 or lift_samples < 0:
            raise InvalidInputError(
                "standoff, lift, lift_samples must be >= 0, got "
                f"{standoff}, {lift}, {lift_samples}"
            )
        self.standoff, self.lift, self.lift_samples = (
            float(standoff),
            float(lift),
            int(lift_samples),
        )
        self._objects: dict[str, _WorldObject] = {}
        self._allowed: dict[tuple[str, str], bool] = {}
        self._cache: tuple[list[_WorldObject], np.ndarray] | None = None
        self._pattern_rows: dict[str, np.ndarray] = {}  # name matches, valid with _cache
        self._parts = {sweep: self._build_parts(sweep) for sweep in (False, True)}
        self._request = fcl.CollisionRequest()

    # ----- gripper ---------------------------------------------------------------------------
    def _build_parts(
        self, sweep: bool
    ) -> list[tuple[fcl.CollisionObject, np.ndarray, np.ndarray]]:
        """(object, full size (3,), centre in TCP (3,) at zero opening) per part."""
        g, pad = self.gripper, self.gripper.padding
        ext = self.standoff if sweep else 0.0
        palm_z0 = g.tip_ahead - g.finger_length
        specs = [
            (g.palm_size, (0.0, 0.0, palm_z0 - g.palm_size[2] / 2)),
            (g.wrist_size, (0.0, 0.0, palm_z0 - g.palm_size[2] - g.wrist_size[2] / 2)),
            (
                (g.finger_thickness, g.finger_width, g.finger_length),
                (-g.finger_thickness / 2, 0.0, g.tip_ahead - g.finger_length / 2),
            ),
            (
                (g.finger_thickness, g.finger_width, g.finger_length),
                (g.finger_thickness / 2, 0.0, g.tip_ahead - g.finger_length / 2),
            ),
        ]
        parts = []
        for size, centre in specs:
            s = np.array(size, dtype=float) + 2 * pad
            c = np.array(centre, dtype=float)
            s[2] += ext
            c[2] -= ext / 2
            s = np.maximum(s, 1e-6)
            parts.append((fcl.CollisionObject(fcl.Box(*s), fcl.Transform()), s, c))
        return parts

    def part_poses(
        self, T_world_tcp: np.ndarray, opening: np.ndarray, sweep: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Part centres (K, P, 3) and half-size AABB corners (K, P, 8, 3) in world."""
        parts = self._parts[sweep]
        K = len(T_world_tcp)
        centres = np.zeros((K, len(parts), 3))
        for p, (_, _, c) in enumerate(parts):
            centres[:, p] = c
        half = 0.5 * np.asarray(opening, dtype=float)
        centres[:, _FINGERS[0], 0] -= half
        centres[:, _FINGERS[1], 0] += half
        R = T_world_tcp[:, :3, :3]
        world_c = np.einsum("kij,kpj->kpi", R, centres) + T_world_tcp[:, None, :3, 3]
        sizes = np.stack([s for _, s, _ in parts])  # (P, 3)
        corners_local = centres[:, :, None, :] + _CUBE[None, None] * sizes[None, :, None, :]
        corners = np.einsum("kij,kpcj->kpci", R, corners_local) + T_world_tcp[:, None, None, :3, 3]
        return world_c, corners

    # ----- world -----------------------------------------------------------------------------
    def _add(
        self,
        name: str,
        elems: list[tuple[fcl.CollisionGeometry, np.ndarray, np.ndarray]],
        T_world_obj: np.ndarray,
    ) -> None:
        """Add object ``name`` made of (geometry, local vertices, T_obj_elem) elements."""
        if not name or name.startswith("gripper/"):
            raise InvalidInputError(
                f"object names must be non-empty and not gripper/*, got {name!r}"
            )
        T = np.asarray(T_world_obj, dtype=float)
        if T.shape != (4, 4):
            raise InvalidInputError(f"T_world_{name} must be (4, 4), got {T.shape}")
        out = []
        for geom, verts, T_oe in elems:
            wo = _WorldObject(
                name,
                fcl.CollisionObject(geom, fcl.Transform()),
                np.asarray(verts, dtype=float),
                np.asarray(T_oe, dtype=float),
                T.copy(),
                np.zeros((2, 3)),
            )
            self._place(wo)
            out.append(wo)
        self._objects[name] = out
        self._cache = None

    def _place(self, wo: _WorldObject) -> None:
        T = wo.T_world_elem
        wo.obj.setTransform(_to_fcl_transform(T))
        v = wo.local_vertices @ T[:3, :3].T + T[:3, 3]
        wo.aabb = np.stack([v.min(0), v.max(0)])

    def add_box(self, name: str, size: np.ndarray, T_world_box: np.ndarray) -> None:
        """A box of full ``size`` (3,) [m] centred at ``T_world_box``."""
        s = np.asarray(size, dtype=float)
        if s.shape != (3,) or np.any(s <= 0):
            raise InvalidInputError(f"box size must be 3 positive lengths, got {size}")
        self._add(name, [(fcl.Box(*s), _CUBE * s, np.eye(4))], T_world_box)

    def add_superquadric(self, name: str, sq: Superquadric, resolution: int = 24) -> None:
        """The SQ as the convex hull of its mesh (exact up to tessellation for ε ≤ 2)."""
        V, F = sq.mesh(resolution)
        V_local = sq.to_local(V)
        if float(np.max(sq.shapes)) <= 2.0:
            hull = ConvexHull(V_local)
            faces = np.hstack([np.full((len(hull.simplices), 1), 3), hull.simplices]).ravel()
            geom = fcl.Convex(V_local, len(hull.simplices), faces)
        else:
            geom = fcl.BVHModel()
            geom.beginModel(len(V_local), len(F))
            geom.addSubModel(V_local, F)
            geom.endModel()
        self._add(name, [(geom, V_local, np.eye(4))], sq.T_parent_sq)

    def add_cloud(
        self,
        name: str,
        points_world: np.ndarray,
        voxel_size: float = 0.01,
        covered_by: Superquadric | Sequence[Superquadric] | None = None,
    ) -> int:
        """The occupied voxels of a cloud (N, 3) [m] as boxes; returns how many were added.

        covered_by: voxels whose centre lies inside this SQ (or any of these SQs) or within
        half a voxel of its surface (radial distance) are left out, so only the cloud's excess
        over the SQs is added. Nothing is added (0) for an empty cloud or when every voxel is
        covered.
        """
        pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
        if len(pts) == 0:
            return 0
        centres = voxel_centres(pts, voxel_size)
        covering = [covered_by] if isinstance(covered_by, Superquadric) else covered_by or []
        for sq in covering:
            centres = centres[sq.radial_distance(centres) > 0.5 * voxel_size]
        if len(centres) == 0:
            return 0
        box = fcl.Box(voxel_size, voxel_size, voxel_size)
        verts = _CUBE * voxel_size
        elems = []
        for c in centres:
            T = np.eye(4)
            T[:3, 3] = c
            elems.append((box, verts, T))
        self._add(name, elems, np.eye(4))
        return len(centres)

    def remove(self, name: str) -> None:
        if self._objects.pop(name, None) is None:
            raise InvalidInputError(
                f"no object {name!r} in the scene (have {sorted(self._objects)})"
            )
        self._cache = None

    def move(self, name: str, T_world_obj: np.ndarray) -> None:
        """Set an object's pose; the geometry is kept (transform update only)."""
        elems = self._objects.get(name)
        if elems is None:
            raise InvalidInputError(
                f"no object {name!r} in the scene (have {sorted(self._objects)})"
            )
        T = np.asarray(T_world_obj, dtype=float)
        if T.shape != (4, 4):
            raise InvalidInputError(f"T_world_obj must be (4, 4), got {T.shape}")
        for wo in elems:
            wo.T_world_obj = T.copy()
            self._place(wo)
        self._cache = None

    @property
    def names(self) -> list[str]:
        return sorted(self._objects)

    # ----- allowed collisions ----------------------------------------------------------------
    def set_allowed(self, a: str, b: str, allowed: bool = True) -> None:
        """Allow (True) or forbid (False) contact between names / prefixes ``a`` and ``b``."""
        self._allowed[(a, b)] = bool(allowed)
        self._allowed[(b, a)] = bool(allowed)
        self._cache = None

    def clear_allowed(self) -> None:
        self._allowed.clear()
        self._cache = None

    def is_allowed(self, a: str, b: str) -> bool:
        """Most specific matching entry wins (exact name over prefix); default: not allowed."""
        best, best_len = False, -1
        for (ka, kb), v in self._allowed.items():
            if _match(ka, a) and _match(kb, b):
                n = len(ka) + len(kb)
                if n > best_len:
                    best, best_len = v, n
        return best

    def _tables(self) -> tuple[list[_WorldObject], np.ndarray, np.ndarray, np.ndarray]:
        """(elements, element names (E,), allowed (P, E), AABBs (2, E, 3)), cached."""
        if self._cache is None:
            objs = [wo for n in sorted(self._objects) for wo in self._objects[n]]
            names = np.array([wo.name for wo in objs], dtype=object)
            uniq = sorted(self._objects)
            table = {n: [self.is_allowed(p, n) for p in GRIPPER_PARTS] for n in uniq}
            allowed = np.array([table[n] for n in names], dtype=bool).reshape(len(objs), -1).T
            aabb = (
                np.stack(
                    [np.stack([o.aabb[0] for o in objs]), np.stack([o.aabb[1] for o in objs])]
                )
                if objs
                else np.zeros((2, 0, 3))
            )
            self._cache = (objs, names, allowed.reshape(len(GRIPPER_PARTS), len(objs)), aabb)
            self._pattern_rows = {}
        return self._cache

    def _name_mask(self, patterns: str | Sequence[str | None] | None, k: int) -> np.ndarray | None:
        """(K, E) bool: element names matching each candidate's pattern; None if no patterns."""
        if patterns is None:
            return None
        pats = [patterns] * k if isinstance(patterns, str) else list(patterns)
        if len(pats) != k:
            raise InvalidInputError(f"{k} poses but {len(pats)} touch/attached entries")
        _, names, _, _ = self._tables()
        none = np.zeros(len(names), bool)
        rows = []
        for p in pats:
            if p is None:
                rows.append(none)
                continue
            if p not in self._pattern_rows:  # once per pattern while the scene is unchanged
                self._pattern_rows[p] = np.array([_match(p, n) for n in names], bool)
            rows.append(self._pattern_rows[p])
        return np.stack(rows) if rows else np.zeros((0, len(names)), bool)

    # ----- queries ---------------------------------------------------------------------------
    def check(
        self,
        T_world_tcp: np.ndarray,
        opening: float,
        *,
        sweep: bool = True,
        width: float | None = None,
        touch: str | None = None,
        attached: str | None = None,
        clearance: bool = False,
    ) -> CollisionReport:
        """Check one gripper pose (4, 4) opened to ``opening`` [m] (see :meth:`check_batch`);
        ``clearance`` also computes the smallest distance to not-allowed objects (slower)."""
        T = np.asarray(T_world_tcp, dtype=float)
        if T.shape != (4, 4):
            raise InvalidInputError(f"T_world_tcp must be (4, 4), got {T.shape}")
        w = None if width is None else np.array([width])
        rep = self.check_batch(
            T[None], np.array([opening]), sweep=sweep, width=w, touch=touch, attached=attached
        )[0]
        if clearance:
            return CollisionReport(
                rep.in_collision, rep.contacts, self._clearance(T, opening, sweep, touch)
            )
        return rep

    def check_batch(
        self,
        T_world_tcp: np.ndarray,
        opening: np.ndarray,
        *,
        sweep: bool = True,
        width: np.ndarray | None = None,
        touch: str | Sequence[str | None] | None = None,
        attached: str | Sequence[str | None] | None = None,
        first_contact: bool = False,
    ) -> list[CollisionReport]:
        """Check K gripper poses (K, 4, 4) with openings (K,) [m].

        sweep: approach sweep from the pre-grasp (``standoff``) to the pose.
        touch: per candidate (or one for all) a name / ``prefix/`` allowed to touch the fingers
            (not the palm or wrist), in addition to the ACM (MoveIt's touch_links).
        width: closed widths (K,) for the lift check (default: ``opening``). The lift is checked
            when ``lift > 0``, only for poses free at the grasp, with objects matching
            ``attached`` ignored; a vertical approach with lift ≤ standoff needs no extra check
            (the lift runs inside the approach sweep).
        first_contact: stop at each pose's first contact (bin elements are tested first), so
            ``contacts`` holds one pair; the collision verdict is the same, only faster.
        """
        T = np.asarray(T_world_tcp, dtype=float).reshape(-1, 4, 4)
        op = np.asarray(opening, dtype=float).reshape(-1)
        if len(op) != len(T):
            raise InvalidInputError(f"{len(T)} poses but {len(op)} openings")
        if np.any(op < 0) or np.any(op > self.gripper.stroke + 1e-9):
            raise InvalidInputError(
                f"openings must lie in [0, {self.gripper.stroke}] m, got {op.min()}..{op.max()}"
            )
        K = len(T)
        contacts: list[dict[tuple[str, str], int]] = [{} for _ in range(K)]
        touch_mask = self._name_mask(touch, K)
        self._collide(T, op, sweep, touch_mask, None, contacts, first_contact)
        if self.lift > 0 and self.lift_samples > 0:
            closed = (
                op if width is None else np.minimum(np.asarray(width, dtype=float).reshape(-1), op)
            )
            vertical = (
                (T[:, 2, 2] < -np.cos(np.radians(0.5))) & (self.lift <= self.standoff) & sweep
            )
            todo = np.array([not c for c in contacts], dtype=bool) & ~vertical
            if np.any(todo):
                idx = np.nonzero(todo)[0]
                att = self._name_mask(attached, K)
                sub = [contacts[i] for i in idx]
                for j in range(1, self.lift_samples + 1):
                    Tl = T[idx].copy()
                    Tl[:, 2, 3] += self.lift * j / self.lift_samples
                    self._collide(
                        Tl,
                        closed[idx],
                        False,
                        None if touch_mask is None else touch_mask[idx],
                        None if att is None else att[idx],
                        sub,
                        first_contact,
                    )
        return [CollisionReport(bool(c), c) for c in contacts]

    def _collide(
        self,
        T: np.ndarray,
        op: np.ndarray,
        sweep: bool,
        touch: np.ndarray | None,
        ignore: np.ndarray | None,
        contacts: list[dict[tuple[str, str], int]],
        first_only: bool = False,
    ) -> None:
        objs, names, allowed, aabb = self._tables()
        if not objs or len(T) == 0:
            return
        parts = self._parts[sweep]
        world_c, corners = self.part_poses(T, op, sweep)
        pmin, pmax = corners.min(axis=2), corners.max(axis=2)  # (K, P, 3)
        # elements near each candidate (the AABB of all its parts), then part by part for
        # those pairs only: most of the thousands of cloud voxels are near no candidate
        cmin, cmax = pmin.min(axis=1), pmax.max(axis=1)  # (K, 3)
        near = np.all((cmin[:, None] <= aabb[1][None]) & (cmax[:, None] >= aabb[0][None]), axis=-1)
        k_near, o_near = np.nonzero(near)  # candidate-major, then element
        overlap = np.all(
            (pmin[k_near] <= aabb[1][o_near][:, None])
            & (pmax[k_near] >= aabb[0][o_near][:, None]),
            axis=-1,
        )  # (pairs, P)
        overlap &= ~allowed[:, o_near].T
        if touch is not None:
            for f in _FINGERS:
                overlap[:, f] &= ~touch[k_near, o_near]
        if ignore is not None:
            overlap &= ~ignore[k_near, o_near][:, None]
        # candidate-major, then world element (the bin's names sort first), then part
        pair, p_idx = np.nonzero(overlap)
        k_idx, o_idx = k_near[pair], o_near[pair]
        for k, p, o in zip(k_idx, p_idx, o_idx, strict=True):
            if first_only and contacts[k]:
                continue
            part = parts[p][0]
            part.setTransform(fcl.Transform(np.ascontiguousarray(T[k, :3, :3]), world_c[k, p]))
            n = fcl.collide(part, objs[o].obj, self._request, fcl.CollisionResult())
            if n:
                key = (GRIPPER_PARTS[p], names[o])
                contacts[k][key] = contacts[k].get(key, 0) + int(n)

    def _clearance(self, T: np.ndarray, opening: float, sweep: bool, touch: str | None) -> float:
        objs, names, allowed, _ = self._tables()
        parts = self._parts[sweep]
        world_c, _ = self.part_poses(T[None], np.array([opening]), sweep)
        best = float("inf")
        for p, (part, _, _) in enumerate(parts):
            part.setTransform(fcl.Transform(np.ascontiguousarray(T[:3, :3]), world_c[0, p]))
            for o, wo in enumerate(objs):
                touched = touch is not None and p in _FINGERS and _match(touch, names[o])
                if not allowed[p, o] and not touched:
                    d = fcl.distance(part, wo.obj, fcl.DistanceRequest(), fcl.DistanceResult())
                    best = min(best, max(0.0, float(d)))
        return best


def _match(pattern: str, name: str) -> bool:
    return name.startswith(pattern) if pattern.endswith("/") else name == pattern
