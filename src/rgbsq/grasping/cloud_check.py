"""Does the observed cloud agree that a grasp closes on something?

A grasp is planned on the fitted SQ; when the fit is off by a centimetre the pads can close
beside the real object or above its top ("nothing held after closing"). The observed cloud of
the target is measured, not fitted, so each candidate is checked against it: enough cloud
points must lie in the closing region between the pads, and the first of them along the
approach must be at least ``min_pad_overlap`` above the fingertips (the pads reach that far
down the real object), and they must lie on both sides of the closing centre (not just the
object's edge). Nor may the open fingers come down through the measured object: a fit much
smaller than the object it shows (a transparent bottle seen in a few depth pixels) put the
fingers onto the bottle; at most a few stray points may lie more than ``FINGER_TOL_M`` inside
a finger. The check is a cheap box test in the TCP frame, vectorised over candidates and
points.

Before the check the fingers are given room from the same cloud (:func:`cloud_opening`): the
opening is the SQ width plus a fixed margin, and a fit narrower or off-centre by more than half
that margin put a finger onto the object's edge. In the simulator a U-channel lying on its side
(walls 6 mm thick, fitted 5.5 mm narrow and 3 mm off-centre) had a finger land 0.6 mm onto a
wall's top, within the 3 mm allowed into a finger; the channel flipped up onto the finger,
was carried to the target bin and hung on the open finger there. Such grasps now open wider
when the stroke allows.
"""

from __future__ import annotations

import numpy as np

from rgbsq.grasping.config import GraspPlannerConfig

#: at most this many cloud points per object are tested (a random subset)
MAX_POINTS = 1500
#: the measured points between the pads must reach this far [m] on both sides of the closing
#: centre (at most a quarter of the opening): a grasp on the object's edge squeezes it out
STRADDLE_M = 0.005
#: measured points may reach this far [m] into a finger beyond its pad face (contact, noise)
FINGER_TOL_M = 0.003
#: ... and this share of the points between the pads (at least 2 points) may lie deeper
FINGER_STRAY_SHARE = 0.05


def check_grasps(
    T_world_tcp: np.ndarray,
    opening: np.ndarray,
    cloud_world: np.ndarray,
    cfg: GraspPlannerConfig,
    clearance: float | None = None,
    min_points: int = 8,
    chunk: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """(openings (K,) [m], supported (K,) bool) of K grasps (K, 4, 4) with ``opening`` (K,)
    against the target's measured cloud (N, 3) [m], in one pass over the cloud per chunk of
    grasps: first each opening is widened (:func:`cloud_opening`, ``clearance`` [m], default
    ``cfg.finger_clearance``; 0 keeps the openings), then the widened grasp is checked
    (:func:`closing_region_agreement`). An empty cloud keeps the openings and vetoes nothing.
    """
    T = np.asarray(T_world_tcp, dtype=float).reshape(-1, 4, 4)
    op = np.array(opening, dtype=float).reshape(-1)
    pts = np.asarray(cloud_world, dtype=float).reshape(-1, 3)
    if len(pts) == 0 or len(T) == 0:
        return op, np.ones(len(T), dtype=bool)
    need = min_points
    if len(pts) > MAX_POINTS:
        pick = np.random.default_rng(0).choice(len(pts), MAX_POINTS, replace=False)
        need = max(3, round(min_points * MAX_POINTS / len(pts)))
        pts = pts[pick]
    c = cfg.finger_clearance if clearance is None else float(clearance)
    ok = np.zeros(len(T), dtype=bool)
    for a in range(0, len(T), chunk):
        R, t = T[a : a + chunk, :3, :3], T[a : a + chunk, :3, 3]
        local = (pts[None] - t[:, None]) @ R  # R^T (p - t) per grasp, (k, N, 3)
        if c > 0.0:
            op[a : a + chunk] = _widened(local, op[a : a + chunk], cfg, c)
        ok[a : a + chunk] = _supported(local, op[a : a + chunk], cfg, need)
    return op, ok


def cloud_opening(
    T_world_tcp: np.ndarray,
    opening: np.ndarray,
    cloud_world: np.ndarray,
    cfg: GraspPlannerConfig,
    clearance: float | None = None,
) -> np.ndarray:
    """(K,) openings [m], each at least ``opening`` (K,) and at most the stroke, wide enough that
    the fingers of the K grasps (K, 4, 4) come down ``clearance`` [m] (default
    ``cfg.finger_clearance``, 4 mm: less than half the default opening margin, so a good fit
    keeps its opening) beside the target's measured points (N, 3) [m] that lie in their path:
    in the TCP frame |y| < finger_width / 2, above the fingertips (z < tip_ahead) and within
    reach of a fully opened finger (|x| < stroke / 2 + finger_thickness). The outermost points,
    as many as the finger test of :func:`closing_region_agreement` tolerates
    (FINGER_STRAY_SHARE, at least 2), are ignored (noise, flying pixels). An empty cloud leaves
    the openings as they are. (The planner calls :func:`check_grasps`, which does this and the
    check in one pass.)
    """
    return check_grasps(T_world_tcp, opening, cloud_world, cfg, clearance)[0]


def closing_region_agreement(
    T_world_tcp: np.ndarray,
    opening: np.ndarray,
    cloud_world: np.ndarray,
    cfg: GraspPlannerConfig,
    min_points: int = 8,
) -> np.ndarray:
    """(K,) True where the cloud (N, 3) [m] supports the K grasps (K, 4, 4) with openings (K,).

    Closing region in the TCP frame (x closing, y pad width, z approach): |x| < opening / 2,
    |y| < finger_width / 2, and z between the palm face and the fingertips. Supported when at
    least ``min_points`` points (scaled down when the cloud was subsampled) are in it, they
    reach ``STRADDLE_M`` past the closing centre on both sides (along x), and the smallest z
    among them is ≤ tip_ahead − min_pad_overlap, and few points lie inside a finger (more than
    FINGER_TOL_M beyond its pad face, see the module docstring). An empty cloud cannot be checked
    against: every grasp passes (the planner notes it).
    """
    return check_grasps(T_world_tcp, opening, cloud_world, cfg, 0.0, min_points)[1]


def _widened(local: np.ndarray, op: np.ndarray, cfg: GraspPlannerConfig, c: float) -> np.ndarray:
    """:func:`cloud_opening` for cloud points ``local`` (k, N, 3) in the TCP frames of k grasps
    with openings ``op`` (k,)."""
    g = cfg.gripper
    ax = np.abs(local[..., 0])
    in_path = (np.abs(local[..., 1]) < 0.5 * g.finger_width) & (local[..., 2] < g.tip_ahead)
    in_path &= ax < 0.5 * g.stroke + g.finger_thickness
    ax = np.where(in_path, ax, -np.inf)
    n = in_path.sum(axis=1)
    stray = np.maximum(2, np.floor(FINGER_STRAY_SHARE * n)).astype(int)
    # the (stray + 1)-th largest |x| per grasp: partition off the largest few, sort only those
    kth = np.minimum(stray, ax.shape[1] - 1)
    top = int(kth.max())
    largest = -np.sort(np.partition(-ax, top, axis=1)[:, : top + 1], axis=1)
    outer = largest[np.arange(len(largest)), kth]
    need = np.where(n > stray, 2.0 * (outer + c), 0.0)
    return np.minimum(np.maximum(op, need), g.stroke)


def _supported(
    local: np.ndarray, op: np.ndarray, cfg: GraspPlannerConfig, need: int
) -> np.ndarray:
    """:func:`closing_region_agreement` for cloud points ``local`` (k, N, 3) in the TCP frames
    of k grasps with openings ``op`` (k,); ``need``: points required between the pads."""
    g = cfg.gripper
    inside = (
        (np.abs(local[..., 0]) < 0.5 * op[:, None])
        & (np.abs(local[..., 1]) < 0.5 * g.finger_width)
        & (local[..., 2] > -g.palm_behind)
        & (local[..., 2] < g.tip_ahead)
    )
    count = inside.sum(axis=1)
    first = np.where(inside, local[..., 2], np.inf).min(axis=1)
    x_lo = np.where(inside, local[..., 0], np.inf).min(axis=1)
    x_hi = np.where(inside, local[..., 0], -np.inf).max(axis=1)
    straddle = np.minimum(STRADDLE_M, 0.25 * op)
    beyond_pad = np.abs(local[..., 0]) - 0.5 * op[:, None]
    in_finger = (
        (beyond_pad > FINGER_TOL_M)
        & (beyond_pad < g.finger_thickness)
        & (np.abs(local[..., 1]) < 0.5 * g.finger_width)
        & (local[..., 2] > g.tip_ahead - g.finger_length)
        & (local[..., 2] < g.tip_ahead)
    ).sum(axis=1)
    fingers_clear = in_finger <= np.maximum(2, FINGER_STRAY_SHARE * count)
    return (
        (count >= need)
        & (first <= g.tip_ahead - cfg.min_pad_overlap)
        & (x_lo < -straddle)
        & (x_hi > straddle)
        & fingers_clear
    )
