"""Parameter ambiguities and symmetry groups of superquadrics (used by the metrics).

Exact facts used here (superquadrics.md §7), all in the SQ frame:

* Every SQ is mapped onto itself by the proper rotations ``diag(±1, ±1, ±1)`` with det +1, i.e.
  the identity and the half-turns about x, y, z (Klein four-group, 4 elements). Reflections are
  not rotations, so the "8 sign flips" reduce to these 4 frames.
* If a1 ≈ a2, the quarter turn about z is a symmetry too (dihedral group, 8 elements).
* If ε1 ≈ ε2, F separates into three equal-exponent terms, so a quarter turn about x
  (if a2 ≈ a3) or about y (if a1 ≈ a3) is a symmetry; a cube-like SQ has the 24-element
  octahedral group.
* Continuous symmetry: about z if a1 ≈ a2 and ε2 ≈ 1 (cylinder-, ellipsoid- or spindle-like);
  about x if ε1 ≈ ε2 ≈ 1 and a2 ≈ a3; about y if ε1 ≈ ε2 ≈ 1 and a1 ≈ a3; about every axis if
  additionally all scales match (sphere).
* Equivalent parametrisations: (a1, a2) ↔ (a2, a1) with R ← R·Rz(90°) is exact; when ε1 ≈ ε2 any
  axis permutation (with a proper signed-permutation rotation) is exact as well.

"≈" means relative scale difference ≤ ``scale_rtol`` and exponent difference ≤ ``shape_atol``.
"""

from __future__ import annotations

import numpy as np

from rgbsq.sq.superquadric import Superquadric

SCALE_RTOL = 0.03
SHAPE_ATOL = 0.05

_RX90 = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
_RY90 = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
_RZ90 = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
_KLEIN = [np.diag(d).astype(float) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]


def _eq_scale(a: float, b: float, rtol: float) -> bool:
    return abs(a - b) <= rtol * max(a, b)


def symmetry_rotations(
    sq: Superquadric, scale_rtol: float = SCALE_RTOL, shape_atol: float = SHAPE_ATOL
) -> np.ndarray:
    """Discrete proper rotations (G, 3, 3) in the SQ frame that map the surface onto itself.

    G is 4 (generic), 8 (a1 ≈ a2, or another equal pair with ε1 ≈ ε2) or 24 (cube-like).
    Continuous symmetries are reported separately by :func:`continuous_symmetry_axis`.
    """
    a1, a2, a3 = sq.scales
    e1, e2 = sq.shapes
    gens = list(_KLEIN[1:])
    if _eq_scale(a1, a2, scale_rtol):
        gens.append(_RZ90)
    if abs(e1 - e2) <= shape_atol:
        if _eq_scale(a2, a3, scale_rtol):
            gens.append(_RX90)
        if _eq_scale(a1, a3, scale_rtol):
            gens.append(_RY90)
    group = [np.eye(3)]
    frontier = [np.eye(3)]
    while frontier:
        new = []
        for g in frontier:
            for h in gens:
                k = np.rint(g @ h)
                if not any(np.array_equal(k, m) for m in group):
                    group.append(k)
                    new.append(k)
        frontier = new
    return np.stack(group)


def continuous_symmetry_axis(
    sq: Superquadric, scale_rtol: float = SCALE_RTOL, shape_atol: float = SHAPE_ATOL
) -> str:
    """'all' (sphere), 'x', 'y' or 'z' (surface of revolution about that SQ axis), or 'none'."""
    a1, a2, a3 = sq.scales
    e1, e2 = sq.shapes
    ellipsoid = abs(e1 - 1.0) <= shape_atol and abs(e2 - 1.0) <= shape_atol
    eq12, eq23, eq13 = (
        _eq_scale(a1, a2, scale_rtol),
        _eq_scale(a2, a3, scale_rtol),
        _eq_scale(a1, a3, scale_rtol),
    )
    if ellipsoid and eq12 and eq23 and eq13:
        return "all"
    if eq12 and abs(e2 - 1.0) <= shape_atol:
        return "z"
    if ellipsoid and eq23:
        return "x"
    if ellipsoid and eq13:
        return "y"
    return "none"


def _perm_rotation(order: tuple[int, int, int]) -> np.ndarray:
    """Proper signed permutation P with new axis i = old axis order[i] (up to sign)."""
    P = np.zeros((3, 3))
    for i, j in enumerate(order):
        P[j, i] = 1.0
    if np.linalg.det(P) < 0:
        P[:, 2] *= -1.0
    return P


def canonicalize(sq: Superquadric, shape_atol: float = SHAPE_ATOL) -> Superquadric:
    """A unique representative of the same surface.

    1. Order the scales: a1 ≥ a2 (exact swap with R·Rz(90°)); if ε1 ≈ ε2 (any permutation is
       exact), a1 ≥ a2 ≥ a3.
    2. Among the 4 half-turn frames, pick the rotation closest to the identity (max trace).
    """
    a = np.asarray(sq.scales)
    e1, e2 = sq.shapes
    if abs(e1 - e2) <= shape_atol:
        order = tuple(int(i) for i in np.argsort(-a, kind="stable"))
    else:
        order = (0, 1, 2) if a[0] >= a[1] else (1, 0, 2)
    P = _perm_rotation(order)
    R = sq.rotation @ P
    scales = a[list(order)]
    best = max(_KLEIN, key=lambda g: float(np.trace(R @ g)))
    return sq.replace(scales=scales, rotation=R @ best)


#: a reparametrisation counts as "the same surface" when the RMS radial distance between the two
#: surfaces (both ways) is at most this fraction of the mean semi-axis
EQUIV_RTOL = 0.03


def near_equivalent_parametrisations(
    sq: Superquadric, rtol: float = EQUIV_RTOL, n_check: int = 400
) -> list[Superquadric]:
    """``sq`` plus its relabellings that describe nearly the same surface: RMS radial distance
    of each surface's samples to the other ≤ ``rtol`` × mean semi-axis.

    Relabellings (:func:`_relabellings`): the two cyclic axis permutations (ε1 ↔ ε2 swapped,
    EMS's similarity candidates; exact when ε1 = ε2), each of the three labellings turned
    45° about its own z (a cross-section near a rhombus, ε2 near 2, is a square, ε2 near 0,
    turned by 45°: ε2 → 2 − ε2, semi-axes the surface's extents in the turned frame), and the
    cyclic permutations of ``sq`` turned. Each
    takes the semi-axes and exponents that best fit ``sq``'s surface (least squares, exponents
    within ``SHAPE_BOUNDS``). Used so that mRE does not report 45°, 90° or 120° for two nearly
    identical surfaces labelled differently."""
    out = [sq]
    ref = sq.sample_surface(n_check)
    tol = rtol * float(np.mean(sq.scales))
    for start in _relabellings(sq, ref):
        if _rms(start, ref) > _SCREEN * tol:  # too far to be refitted onto the surface
            continue
        cand = _refit(start, ref[:: max(1, len(ref) // _REFIT_POINTS)])
        d1 = _rms(cand, ref)
        if d1 > tol:
            continue
        if _rms(sq, cand.sample_surface(n_check)) <= tol:
            out.append(cand)
    return out


#: a relabelling is refitted only when its starting guess is within this many tolerances of the
#: surface (on 300 SQs of ``rgbsq eval fit`` no accepted one started beyond 2.4)
_SCREEN = 4.0
_REFIT_POINTS = 150


def _rms(sq: Superquadric, points: np.ndarray) -> float:
    """RMS radial distance [m] of ``points`` (N, 3) to ``sq``'s surface."""
    return float(np.sqrt(np.mean(sq.radial_distance(points) ** 2)))


#: exponent range of the relabelled parametrisations (the fitters' range)
SHAPE_BOUNDS = (0.1, 2.0)
_RZ45 = np.array(
    [[np.sqrt(0.5), -np.sqrt(0.5), 0.0], [np.sqrt(0.5), np.sqrt(0.5), 0.0], [0.0, 0.0, 1.0]]
)


def _relabellings(sq: Superquadric, surface: np.ndarray) -> list[Superquadric]:
    """Starting guesses of the other labellings of ``sq``'s surface (samples ``surface`` (N, 3)
    [m], parent frame): its cyclic permutations, each of the three labellings turned 45° about
    its z, and the cyclic permutations of ``sq`` turned (a near-rhombus section whose square
    is the section of another axis)."""
    turned = _turned_45(sq, surface)
    cyclic = _cyclic(sq)
    return [*cyclic, turned, *(_turned_45(c, surface) for c in cyclic), *_cyclic(turned)]


def _cyclic(sq: Superquadric) -> list[Superquadric]:
    """The two cyclic axis permutations of ``sq`` (semi-axes moved, ε1 ↔ ε2)."""
    lo, hi = SHAPE_BOUNDS
    return [
        sq.replace(
            scales=np.asarray(sq.scales)[list(order)],
            shapes=np.clip(np.asarray(sq.shapes)[::-1], lo, hi),
            rotation=sq.rotation @ _perm_rotation(order),
        )
        for order in ((1, 2, 0), (2, 0, 1))
    ]


def _turned_45(sq: Superquadric, surface: np.ndarray) -> Superquadric:
    """``sq``'s frame turned 45° about its z: ε2 → 2 − ε2, semi-axes = the extents of
    ``surface`` (N, 3) [m] in the turned frame."""
    lo, hi = SHAPE_BOUNDS
    R = sq.rotation @ _RZ45
    extent = np.abs((surface - sq.translation) @ R).max(axis=0)
    e1, e2 = sq.shapes
    return sq.replace(
        scales=np.maximum(extent, 1e-4), shapes=np.clip([e1, 2.0 - e2], lo, hi), rotation=R
    )


def _refit(cand: Superquadric, surface: np.ndarray) -> Superquadric:
    """``cand`` with the semi-axes and exponents (pose kept) whose surface passes closest to
    the points ``surface`` (N, 3) [m] (least squares on the radial distance)."""
    from scipy.optimize import least_squares

    lo, hi = SHAPE_BOUNDS
    x0 = np.r_[np.log(cand.scales), cand.shapes]

    def make(x: np.ndarray) -> Superquadric:
        return cand.replace(scales=np.exp(x[:3]), shapes=x[3:])

    def residual(x: np.ndarray) -> np.ndarray:
        return make(x).radial_distance(surface)

    bounds = (np.r_[x0[:3] - 1.0, lo, lo], np.r_[x0[:3] + 1.0, hi, hi])
    fit = least_squares(residual, x0, bounds=bounds, max_nfev=25, x_scale=0.2)
    better = np.sum(fit.fun**2) < np.sum(residual(x0) ** 2)
    return make(fit.x) if better else cand
