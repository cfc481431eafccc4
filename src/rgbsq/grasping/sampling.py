"""Antipodal grasp candidates from one superquadric (hidden-superquadrics style, Wu et al. 2023).

For every closing direction ``d`` through the SQ (its principal axes; for an axisymmetric SQ
also directions turned about its z axis; for a sphere-like SQ a spread of directions; for a
section pointed at its axes, ε2 > ``pointy_eps``, also the normals of its near-flat faces)
and every grasp line offset (slides along axes whose faces are flat, ε < ``flat_eps``), the
grasp line is intersected with the SQ to get the width and the two contacts. The gripper then
spins about ``d`` (``spin_step_deg``, plus the spin that makes the approach as vertical as
possible) and is placed at up to ``n_depths`` depths: deep enough that the pads overlap the
object by ``min_pad_overlap``, shallow enough that the palm stays ``palm_clearance`` from the
surface.

Everything is vectorised over candidates; :class:`CandidateSet` holds plain arrays.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from rgbsq.grasping.config import GraspPlannerConfig, GripperGeometry
from rgbsq.grasping.types import BinGeometry
from rgbsq.sq import Superquadric
from rgbsq.sq.implicit import gradient_direction, log_inside_outside

_BISECT_ITERS = 26


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """K grasp candidates (world frame) of one or several objects.

    T_world_tcp: (K, 4, 4); width, opening, top_down, com_distance: (K,) [m] / [-];
    contacts: (K, 2, 3) [m] the two contact points on the SQ surface;
    instance_id: (K,) int. rejected: counts of candidates dropped while sampling, per reason.
    turn_deg: (K,) [deg] how far each closing axis turns from the object's faces, where the
    sampler knows it (cloud grasps: from the footprint's sides); None: the planner measures it
    on the SQ (:func:`rgbsq.grasping.planner.contact_misalignment_deg`).
    """

    T_world_tcp: np.ndarray
    width: np.ndarray
    opening: np.ndarray
    contacts: np.ndarray
    top_down: np.ndarray
    com_distance: np.ndarray
    instance_id: np.ndarray
    rejected: dict[str, int] = field(default_factory=dict)
    turn_deg: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.width.shape[0])

    @staticmethod
    def empty(rejected: dict[str, int] | None = None) -> CandidateSet:
        """No candidates, optionally with sampling rejection counts."""
        return CandidateSet(
            np.zeros((0, 4, 4)),
            np.zeros(0),
            np.zeros(0),
            np.zeros((0, 2, 3)),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, dtype=int),
            dict(rejected or {}),
        )

    @staticmethod
    def concatenate(sets: list[CandidateSet]) -> CandidateSet:
        if not sets:
            return CandidateSet.empty()
        rejected: dict[str, int] = {}
        for s in sets:
            for k, v in s.rejected.items():
                rejected[k] = rejected.get(k, 0) + v
        cat = [
            np.concatenate([getattr(s, f) for s in sets])
            for f in (
                "T_world_tcp",
                "width",
                "opening",
                "contacts",
                "top_down",
                "com_distance",
                "instance_id",
            )
        ]
        turns = [s.turn_deg for s in sets if len(s)]  # an empty set knows no turn
        turn = (
            None
            if not turns or any(t is None for t in turns)
            else np.concatenate(turns).astype(float)
        )
        return CandidateSet(*cat, rejected, turn)

    def take(self, idx: np.ndarray) -> CandidateSet:
        return CandidateSet(
            self.T_world_tcp[idx],
            self.width[idx],
            self.opening[idx],
            self.contacts[idx],
            self.top_down[idx],
            self.com_distance[idx],
            self.instance_id[idx],
            dict(self.rejected),
            None if self.turn_deg is None else self.turn_deg[idx],
        )


def _inside(sq: Superquadric, p_local: np.ndarray) -> np.ndarray:
    return log_inside_outside(p_local, sq.scales, sq.shapes) < 0.0


def chord_lengths(sq: Superquadric, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distance (K,) [m] from inside points ``origins`` (K, 3) along unit ``dirs`` (K, 3) to the
    SQ surface, both in the SQ frame (bisection on the sign of log F; NaN for outside origins)."""
    lo = np.zeros(len(origins))
    hi = np.full(len(origins), 2.0 * float(np.linalg.norm(sq.scales)) + 1e-3)
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        ins = _inside(sq, origins + mid[:, None] * dirs)
        lo = np.where(ins, mid, lo)
        hi = np.where(ins, hi, mid)
    out = 0.5 * (lo + hi)
    out[~_inside(sq, origins)] = np.nan
    return out


def _fibonacci_hemisphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = k / n  # (0, 1]: one of each ±d pair
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _offsets(axes: list[int], scales: np.ndarray, cfg: GraspPlannerConfig) -> np.ndarray:
    """Grasp line offsets (M, 3) in the SQ frame: a grid over the slide ``axes``."""
    per_axis = []
    for j in axes:
        n = min(cfg.max_slides, int(max(0.0, scales[j] - cfg.slide_margin) // cfg.slide_step))
        per_axis.append([(j, k * cfg.slide_step) for k in range(-n, n + 1)])
    out = []
    for combo in itertools.product(*per_axis) if per_axis else [()]:
        o = np.zeros(3)
        for j, v in combo:
            o[j] = v
        out.append(o)
    return np.array(out)


def closing_lines(sq: Superquadric, cfg: GraspPlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """Closing directions (L, 3) and line offsets (L, 3) in the SQ frame, from its symmetries."""
    a = np.asarray(sq.scales, dtype=float)
    e1, e2 = (float(v) for v in sq.shapes)
    amax = float(a.max())
    axisym = abs(e2 - 1.0) < cfg.sym_eps and abs(a[0] - a[1]) < cfg.sym_scale_tol * max(a[0], a[1])
    sphere = axisym and abs(e1 - 1.0) < cfg.sym_eps and float(np.ptp(a)) < cfg.sym_scale_tol * amax
    flat1, flat2 = e1 < cfg.flat_eps, e2 < cfg.flat_eps
    eye = np.eye(3)
    lines: list[tuple[np.ndarray, list[int]]] = []
    if sphere:
        # any direction closes a sphere: a spread of directions plus the world-horizontal ones
        dirs = list(_fibonacci_hemisphere(16))
        for phi in np.arange(0.0, math.pi, math.radians(cfg.sym_step_deg)):
            dirs.append(sq.rotation.T @ np.array([math.cos(phi), math.sin(phi), 0.0]))
        lines = [(d, []) for d in dirs]
    elif axisym:
        for phi in np.arange(0.0, math.pi, math.radians(cfg.sym_step_deg)):
            lines.append((np.array([math.cos(phi), math.sin(phi), 0.0]), [2] if flat1 else []))
        lines.append((eye[2], [0, 1] if flat1 else []))
    else:
        lines.append((eye[0], ([2] if flat1 else []) + ([1] if flat2 else [])))
        lines.append((eye[1], ([2] if flat1 else []) + ([0] if flat2 else [])))
        lines.append((eye[2], [0, 1] if flat1 else []))
        if e2 > cfg.pointy_eps:
            # a section pointed at its x and y axes (near a rhombus at ε2 = 2: a box fitted
            # turned 45°): the axes close on its corners, so also close along its faces' normals
            for s in (1.0, -1.0):
                n = np.array([1.0 / a[0], s / a[1], 0.0])
                lines.append((n / np.linalg.norm(n), []))
    dirs_out, offs_out = [], []
    for d, slide_axes in lines:
        offs = _offsets(slide_axes, a, cfg)
        dirs_out.append(np.repeat(d[None], len(offs), axis=0))
        offs_out.append(offs)
    return np.concatenate(dirs_out), np.concatenate(offs_out)


def horizontal_lines(
    sq: Superquadric, cfg: GraspPlannerConfig, bin_geometry: BinGeometry | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World-horizontal closing directions (L, 3) and line offsets (L, 3) in the SQ frame.

    Directions: the horizontal projection of each SQ axis that is not near vertical, its
    horizontal perpendicular, and both turned by ±½ and ±1 ``sym_step_deg``, plus the bin's wall
    directions when given (near-parallel ones merged); so a tilted or lying SQ gets closing
    lines that admit a straight-down approach, and one next to a wall can close along it. Lines run
    through the centre and, for grasps near the top of low objects, at ``line_heights``
    fractions of the SQ's half height above it (along world up). They are not antipodal in
    general: :func:`antipodal` filters them.
    """
    R = np.asarray(sq.rotation, dtype=float)
    base = []
    for j in range(3):
        h = np.array([R[0, j], R[1, j]])
        if np.linalg.norm(h) > 0.2:
            phi = math.atan2(h[1], h[0])
            base += [phi, phi + 0.5 * math.pi]
    step = math.radians(cfg.sym_step_deg)
    turns = (0.0, 0.5 * step, -0.5 * step, step, -step)
    turned = [(phi + turn) % math.pi for phi in base for turn in turns]
    if bin_geometry is not None:
        bx = bin_geometry.T_world_bin[:3, 0]
        wall = math.atan2(bx[1], bx[0])
        turned = [wall % math.pi, (wall + 0.5 * math.pi) % math.pi, *turned]
    if not turned:
        return np.zeros((0, 3)), np.zeros((0, 3))
    phis: list[float] = []
    for a in turned:
        if all(min(abs(a - b), math.pi - abs(a - b)) > math.radians(3.0) for b in phis):
            phis.append(a)
    ph = np.array(phis)
    d_world = np.column_stack([np.cos(ph), np.sin(ph), np.zeros(len(ph))])
    d_local = d_world @ R  # R^T d per row
    up = R[2]  # world +z in the SQ frame
    half_h = float(chord_lengths(sq, np.zeros((1, 3)), up[None])[0])
    offs = np.array([f * half_h * up for f in cfg.line_heights])
    dirs = np.repeat(d_local, len(offs), axis=0)
    return dirs, np.tile(offs, (len(d_local), 1))


def diagonal_lines(sq: Superquadric) -> tuple[np.ndarray, np.ndarray]:
    """For a pointed SQ (both ε > 1.2, octahedron-like, whose axis tips are vertices): the four
    lines (L, 3) through the centre along the normals (±1/a1, ±1/a2, 1/a3) of its faces (SQ
    frame; offsets zero). Not antipodal in general: :func:`antipodal` filters them."""
    if float(np.min(sq.shapes)) <= 1.2:
        return np.zeros((0, 3)), np.zeros((0, 3))
    inv = 1.0 / np.asarray(sq.scales, dtype=float)
    d = np.array([[sx * inv[0], sy * inv[1], inv[2]] for sx in (1, -1) for sy in (1, -1)])
    return d / np.linalg.norm(d, axis=1, keepdims=True), np.zeros((4, 3))


def antipodal(
    sq: Superquadric, contacts_local: np.ndarray, dirs: np.ndarray, max_angle_deg: float
) -> np.ndarray:
    """(K,) True where both contacts (K, 2, 3) (SQ frame; first along +dirs) have outward
    normals within ``max_angle_deg`` of ±dirs (K, 3): the line lies in both friction cones."""
    n = gradient_direction(contacts_local.reshape(-1, 3), sq.scales, sq.shapes).reshape(-1, 2, 3)
    c = math.cos(math.radians(max_angle_deg))
    return (np.einsum("ki,ki->k", n[:, 0], dirs) >= c) & (
        np.einsum("ki,ki->k", n[:, 1], -dirs) >= c
    )


def _plane_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (L, 3) completing each unit ``d`` (L, 3) to an orthonormal basis."""
    helper = np.where(
        np.abs(d[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]])
    )
    u = np.cross(d, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(d, u)


def _gripper_boxes(g: GripperGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (P, 3) in TCP at zero opening, padded half sizes (P, 3), finger sign (P,)) of
    the palm, wrist and both fingers (as :class:`rgbsq.grasping.planning_scene.PlanningScene`)."""
    palm_z0 = g.tip_ahead - g.finger_length
    sizes = [
        g.palm_size,
        g.wrist_size,
        (g.finger_thickness, g.finger_width, g.finger_length),
        (g.finger_thickness, g.finger_width, g.finger_length),
    ]
    centres = [
        (0.0, 0.0, palm_z0 - g.palm_size[2] / 2),
        (0.0, 0.0, palm_z0 - g.palm_size[2] - g.wrist_size[2] / 2),
        (-g.finger_thickness / 2, 0.0, g.tip_ahead - g.finger_length / 2),
        (g.finger_thickness / 2, 0.0, g.tip_ahead - g.finger_length / 2),
    ]
    half = 0.5 * np.array(sizes, dtype=float) + g.padding
    return np.array(centres, dtype=float), half, np.array([0.0, 0.0, -1.0, 1.0])


def floor_depth(
    sq: Superquadric,
    centre: np.ndarray,
    closing: np.ndarray,
    approach: np.ndarray,
    opening: np.ndarray,
    bin_geometry: BinGeometry,
    gripper: GripperGeometry,
    margin: float,
) -> np.ndarray:
    """Smallest depth s (K,) [m] (TCP = centre − s·approach) at which every padded gripper box
    lies ``margin`` above the bin's floor plane; −inf where the approach does not descend.

    centre, closing, approach: (K, 3) grasp-line centres and unit axes in the SQ frame;
    opening: (K,) finger opening [m]. The approach sweep and the lift only move the gripper
    away from the floor, so the grasp pose is the lowest one.
    """
    R = np.asarray(sq.rotation, dtype=float)
    T_bin = bin_geometry.T_world_bin
    n_local = R.T @ T_bin[:3, 2]  # floor normal in the SQ frame
    h_local = float(T_bin[:3, 2] @ (T_bin[:3, 3] - sq.translation))  # floor height over SQ origin
    x, z = closing, approach
    y = np.cross(z, x)
    nx, ny, nz = x @ n_local, y @ n_local, z @ n_local  # floor normal in the TCP frame (K,)
    centres, half, sign = _gripper_boxes(gripper)
    cx = centres[None, :, 0] + sign[None] * 0.5 * opening[:, None]  # (K, P)
    low = (
        nx[:, None] * cx
        + nz[:, None] * centres[None, :, 2]
        - np.abs(nx)[:, None] * half[None, :, 0]
        - np.abs(ny)[:, None] * half[None, :, 1]
        - np.abs(nz)[:, None] * half[None, :, 2]
    ).min(axis=1)  # lowest padded point over the TCP, along the floor normal
    descend = -nz  # height gained per metre of depth
    need = h_local + margin - (centre @ n_local) - low
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(descend > 1e-6, need / descend, -np.inf)


def sample_sq_grasps(
    sq: Superquadric,
    instance_id: int,
    cfg: GraspPlannerConfig,
    bin_geometry: BinGeometry | None = None,
) -> CandidateSet:
    """All candidates of one SQ (world frame, as ``sq``), with the sampling rejections.

    bin_geometry: when given, each candidate's depth range starts where the padded gripper
    clears the bin floor by ``floor_margin`` (:func:`floor_depth`); lines with no such depth
    count as ``collision_bin``.
    """
    g = cfg.gripper
    R = np.asarray(sq.rotation, dtype=float)
    dirs, offs = closing_lines(sq, cfg)
    n_axes = len(dirs)
    if cfg.horizontal_lines:
        h_dirs, h_offs = horizontal_lines(sq, cfg, bin_geometry)
        g_dirs, g_offs = diagonal_lines(sq)
        dirs = np.concatenate([dirs, h_dirs, g_dirs])
        offs = np.concatenate([offs, h_offs, g_offs])
    # --- grasp lines: width, centre, contacts ------------------------------------------------
    t_pos = chord_lengths(sq, offs, dirs)
    t_neg = chord_lengths(sq, offs, -dirs)
    ok = np.isfinite(t_pos) & np.isfinite(t_neg)
    extra = np.arange(len(dirs)) >= n_axes
    if np.any(extra & ok):
        e = np.nonzero(extra & ok)[0]
        ends = np.stack(
            [offs[e] + t_pos[e, None] * dirs[e], offs[e] - t_neg[e, None] * dirs[e]], axis=1
        )
        ok[e] &= antipodal(sq, ends, dirs[e], cfg.max_contact_angle_deg)
    dirs, offs, t_pos, t_neg = dirs[ok], offs[ok], t_pos[ok], t_neg[ok]
    width = t_pos + t_neg
    centre = offs + 0.5 * (t_pos - t_neg)[:, None] * dirs
    # --- spins about each closing direction ----------------------------------------------------
    u, v = _plane_basis(dirs)
    down_local = R.T @ np.array([0.0, 0.0, -1.0])
    thetas = np.arange(0.0, 2.0 * math.pi - 1e-9, math.radians(cfg.spin_step_deg))
    best = np.arctan2(v @ down_local, u @ down_local)  # spin whose approach is most vertical
    theta = np.concatenate([np.broadcast_to(thetas, (len(dirs), len(thetas))), best[:, None]], 1)
    n_l, n_s = theta.shape
    line = np.repeat(np.arange(n_l), n_s)
    th = theta.reshape(-1)
    app = np.cos(th)[:, None] * u[line] + np.sin(th)[:, None] * v[line]  # SQ frame
    app_w = app @ R.T
    top_down = -app_w[:, 2]
    rejected = {"approach_limit": 0, "too_wide": 0, "collision_target": 0}
    keep = top_down >= math.cos(math.radians(cfg.max_tilt_deg)) - 1e-9
    rejected["approach_limit"] = int(np.count_nonzero(~keep))
    wide = width[line] + cfg.min_opening_margin > g.stroke
    rejected["too_wide"] = int(np.count_nonzero(keep & wide))
    keep &= ~wide
    line, app, app_w, top_down = line[keep], app[keep], app_w[keep], top_down[keep]
    # --- depths along the approach -----------------------------------------------------------
    t_back = chord_lengths(sq, centre[line], -app)
    s_lo = np.maximum(0.0, t_back + cfg.palm_clearance - g.palm_behind)
    # shallowest: tips min_pad_overlap past the near surface, where the pads then hold the
    # surface that far up (near-vertical sides there: a puck's rim, a box's face) of an object
    # at most shallow_max_height tall along the approach; otherwise
    # (a round cross-section) the pads must cover the grasp line itself
    s_hi = t_back + g.tip_ahead - cfg.min_pad_overlap
    s_cap = g.tip_ahead - cfg.line_on_pad
    over = np.nonzero(s_hi > s_cap)[0]
    if len(over):
        up = centre[line[over]] - (s_hi[over] - s_cap)[:, None] * app[over]
        d = dirs[line[over]]
        tp, tn = chord_lengths(sq, up, d), chord_lengths(sq, up, -d)
        # only low objects: a tall one held by its top few millimetres twists out on the lift
        height = t_back[over] + chord_lengths(sq, centre[line[over]], app[over])
        held = np.isfinite(tp) & np.isfinite(tn) & (height <= cfg.shallow_max_height)
        ends = np.stack([up + tp[:, None] * d, up - tn[:, None] * d], axis=1)
        held[held] = antipodal(sq, ends[held], d[held], cfg.max_contact_angle_deg)
        s_hi[over[~held]] = s_cap
    feasible = s_lo <= s_hi
    rejected["collision_target"] = int(np.count_nonzero(~feasible))
    line, app, app_w, top_down = line[feasible], app[feasible], app_w[feasible], top_down[feasible]
    s_lo, s_hi = s_lo[feasible], s_hi[feasible]
    if bin_geometry is not None:
        # deepest placement whose padded gripper stays floor_margin above the bin floor
        opening = np.minimum(g.stroke, width[line] + cfg.opening_margin)
        s_floor = floor_depth(
            sq, centre[line], dirs[line], app, opening, bin_geometry, cfg.gripper, cfg.floor_margin
        )
        s_lo = np.maximum(s_lo, s_floor)
        above = s_lo <= s_hi
        rejected["collision_bin"] = int(np.count_nonzero(~above))
        line, app, app_w, top_down = line[above], app[above], app_w[above], top_down[above]
        s_lo, s_hi = s_lo[above], s_hi[above]
    ks = np.arange(cfg.n_depths)
    s = s_lo[:, None] + ks[None] * cfg.depth_step
    valid = (ks[None] == 0) | (s <= s_hi[:, None])
    # the shallowest placement (tips min_pad_overlap past the near surface) when the grid
    # stops more than half a step short of it
    last = s_lo + (np.sum(valid, axis=1) - 1) * cfg.depth_step
    s = np.concatenate([s, s_hi[:, None]], axis=1)
    valid = np.concatenate([valid, (s_hi - last > 0.5 * cfg.depth_step)[:, None]], axis=1)
    rows, cols = np.nonzero(valid)
    line, app, app_w, top_down = line[rows], app[rows], app_w[rows], top_down[rows]
    depth = s[rows, cols]
    # --- poses -------------------------------------------------------------------------------
    x = dirs[line]
    z = app
    y = np.cross(z, x)
    R_sq_tcp = np.stack([x, y, z], axis=-1)  # columns
    p_local = centre[line] - depth[:, None] * z
    T = np.zeros((len(line), 4, 4))
    T[:, :3, :3] = R @ R_sq_tcp
    T[:, :3, 3] = p_local @ R.T + sq.translation
    T[:, 3, 3] = 1.0
    c_local = np.stack(
        [centre[line] + 0.5 * width[line, None] * x, centre[line] - 0.5 * width[line, None] * x], 1
    )
    contacts = c_local @ R.T + sq.translation
    # the extra "most vertical" spin and symmetric directions can repeat a pose: drop repeats
    key = np.round(np.concatenate([T[:, :3, 3] / 1e-4, T[:, :3, :3].reshape(-1, 9) / 1e-4], 1))
    _, first = np.unique(key, axis=0, return_index=True)
    uniq = np.sort(first)
    T, line, top_down, contacts = T[uniq], line[uniq], top_down[uniq], contacts[uniq]
    com = np.asarray(sq.centre_of_mass(), dtype=float)
    return CandidateSet(
        T_world_tcp=T,
        width=width[line],
        opening=np.minimum(g.stroke, width[line] + cfg.opening_margin),
        contacts=contacts,
        top_down=top_down,
        com_distance=np.linalg.norm(T[:, :3, 3] - com, axis=1),
        instance_id=np.full(len(line), int(instance_id)),
        rejected=rejected,
    )
