"""SQ fitting metrics of the paper (Table I/II): mCD [mm²], mTE [mm], mRE [deg].

* **mCD** – the paper's Chamfer distance (eq. 1): mean squared nearest-neighbour distance from
  each point set to the other, *summed* over both directions, on ``n_points`` = 2000 near-uniform
  surface samples of each SQ (deterministic sampler), reported in mm².
* **mTE** – Euclidean distance of the SQ centres, in mm.
* **mRE** – geodesic rotation angle in degrees, minimised over the symmetry of *both* SQs
  (:mod:`rgbsq.sq.symmetry`): the pair is first canonicalised (exact parameter ambiguities), then

  - if either SQ is sphere-like, mRE = 0 (orientation is undefined);
  - if either SQ is a surface of revolution about its axis k, mRE = the angle between that axis
    (either sign) and the other SQ's axis k, minimised over the other SQ's discrete group;
  - otherwise mRE = min over g ∈ G_pred, h ∈ G_gt of angle((R_pred g)ᵀ R_gt h), with G the
    4/8/24-element discrete groups.

  Using both groups keeps the metric symmetric in its arguments.

  Before that, each SQ is expanded into its near-equivalent parametrisations
  (:func:`rgbsq.sq.symmetry.near_equivalent_parametrisations`: the cyclic axis permutations and
  45° turns about an axis, with semi-axes and exponents refitted to the SQ's surface, that
  describe the same surface within 3 % of the size) and the minimum over the pairs is taken
  (``near_equivalent=False`` disables this).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rgbsq.sq.superquadric import Superquadric
from rgbsq.sq.symmetry import (
    SCALE_RTOL,
    SHAPE_ATOL,
    canonicalize,
    continuous_symmetry_axis,
    near_equivalent_parametrisations,
    symmetry_rotations,
)

N_POINTS = 2000
_AXIS = {"x": 0, "y": 1, "z": 2}


def chamfer_distance(points_a: np.ndarray, points_b: np.ndarray) -> float:
    """The paper's Chamfer distance [unit²] between point sets (N, 3) and (M, 3)."""
    a = np.asarray(points_a, dtype=float)
    b = np.asarray(points_b, dtype=float)
    d_ab, _ = cKDTree(b).query(a, k=1)
    d_ba, _ = cKDTree(a).query(b, k=1)
    return float(np.mean(d_ab**2) + np.mean(d_ba**2))


def mcd_mm2(pred: Superquadric, gt: Superquadric, n_points: int = N_POINTS) -> float:
    """Chamfer distance [mm²] between ``n_points`` surface samples of each SQ."""
    return chamfer_distance(pred.sample_surface(n_points), gt.sample_surface(n_points)) * 1e6


def mte_mm(pred: Superquadric, gt: Superquadric) -> float:
    """Distance between the SQ centres [mm]."""
    return float(np.linalg.norm(pred.translation - gt.translation) * 1e3)


def _angle_deg(cos_val: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(cos_val, -1.0, 1.0)))


def _axis_error(sym: Superquadric, axis: int, other: Superquadric, g_other: np.ndarray) -> float:
    u = sym.rotation[:, axis]
    cand = np.einsum("ij,gj->gi", other.rotation, g_other[:, :, axis])  # (G, 3) other's axis k
    return float(_angle_deg(np.abs(cand @ u)).min())


def mre_deg(
    pred: Superquadric,
    gt: Superquadric,
    scale_rtol: float = SCALE_RTOL,
    shape_atol: float = SHAPE_ATOL,
    near_equivalent: bool = True,
) -> float:
    """Symmetry-aware rotation error [deg] (see module docstring for the exact rule)."""
    if not near_equivalent:
        return _mre_core(pred, gt, scale_rtol, shape_atol)
    return min(
        _mre_core(p, g, scale_rtol, shape_atol)
        for p in near_equivalent_parametrisations(pred)
        for g in near_equivalent_parametrisations(gt)
    )


def _mre_core(pred: Superquadric, gt: Superquadric, scale_rtol: float, shape_atol: float) -> float:
    p, g = canonicalize(pred, shape_atol), canonicalize(gt, shape_atol)
    cp = continuous_symmetry_axis(p, scale_rtol, shape_atol)
    cg = continuous_symmetry_axis(g, scale_rtol, shape_atol)
    if "all" in (cp, cg):
        return 0.0
    gp = symmetry_rotations(p, scale_rtol, shape_atol)
    gg = symmetry_rotations(g, scale_rtol, shape_atol)
    if cg != "none":
        return _axis_error(g, _AXIS[cg], p, gp)
    if cp != "none":
        return _axis_error(p, _AXIS[cp], g, gg)
    m = p.rotation.T @ g.rotation
    # trace(gpᵀ m gg) for all pairs
    tr = np.einsum("aji,jk,bki->ab", gp, m, gg)
    return float(_angle_deg((tr.max() - 1.0) / 2.0))


@dataclass(frozen=True)
class SQErrors:
    """Errors of one predicted SQ against ground truth: mcd [mm²], mte [mm], mre [deg]."""

    mcd_mm2: float
    mte_mm: float
    mre_deg: float

    def to_dict(self) -> dict[str, float]:
        return {"mcd_mm2": self.mcd_mm2, "mte_mm": self.mte_mm, "mre_deg": self.mre_deg}


def sq_errors(pred: Superquadric, gt: Superquadric, n_points: int = N_POINTS) -> SQErrors:
    """All three metrics for one pair (both SQs in the same frame)."""
    return SQErrors(mcd_mm2(pred, gt, n_points), mte_mm(pred, gt), mre_deg(pred, gt))


def mean_errors(errors: Iterable[SQErrors]) -> SQErrors:
    """Per-metric mean over instances (the paper averages over all objects of a scene)."""
    e = list(errors)
    if not e:
        raise ValueError("mean_errors needs at least one SQErrors")
    arr = np.array([[x.mcd_mm2, x.mte_mm, x.mre_deg] for x in e])
    return SQErrors(*(float(v) for v in arr.mean(axis=0)))
