"""Optimisation-only SQ fitter: multi-start bounded robust least squares on all 11 parameters.

Used (a) as the baseline the learned fitter must beat on partial single-view clouds, (b) as the
learned fitter's refinement (``init=`` / ``inits=``) and (c) to fit ground-truth SQs to complete
object surfaces (``partial=False``).

Objective (points normalised to unit extent around their centroid, undone afterwards):

* **surface term** – distance of every observed point to the SQ: for partial clouds the
  first-order Euclidean distance (:func:`euclidean_residual`, radial × cos(ray, normal)); for
  complete clouds the signed radial (Gross–Boult) distance. The plain radial distance inflates
  the error of points on flat faces far from the axis, which biased noisy partial fits (thin
  plates grew by centimetres into the unseen back);
* **visible-coverage term** (``partial=True``) – a fixed (η, ω) grid of SQ surface points is
  weighted by how much it faces the camera (``sigmoid(FACING_GAIN · (n·v − FACING_OFFSET))``,
  v towards the viewpoint); each weighted point should have an observed point near it (KD-tree
  distance, the first ``COVERAGE_SLACK`` cloud spacings free: a discrete cloud never lies
  exactly on every grid point). Grid points hidden behind ``occluders`` (other objects' points on
  the same camera ray, :class:`_Occluders`) get no weight. This stops the fit from bulging
  towards the camera or collapsing to a thin cap without pulling a true SQ's silhouette rim,
  unseen back or occluded part towards the visible side (the old ``sigmoid(8 n·v)`` weight gave
  back faces up to 0.5 and moved fits started at the true SQ by ~3 mm median, far more in
  clutter);
* **coverage term** (``partial=False``) – the same for every grid point (symmetric Chamfer-like);
* **floor term** (``floor=`` given) – nothing lies inside the surface the objects rest on (a
  bin floor, a table): one residual, ``FLOOR_WEIGHT · sqrt(N) · rms`` of how far the coverage
  grid's samples reach below that plane beyond ``floor_slack``. From one camera the underside
  of an object is never seen, so without it a fit may sink through the floor (a too-thick
  plate, an upright object whose hidden height is overestimated);
* **weak prior** – log-scales and exponents pulled gently towards the start value.

Parameters: ``[log a1, log a2, log a3, ε1, ε2, rotvec (3) about the start rotation, t (3)]`` with
bounds (scales 2 mm – 0.6 m, ε ∈ [0.1, 2]), solved by scipy ``least_squares`` (TRF, soft_l1) or,
for many starts at once, by a vectorised Levenberg–Marquardt (:meth:`_Problem.solve_batch`).
Finite-difference Jacobians reuse the base point's nearest neighbours and occlusion mask, and
the batched LM takes the base point's own from the step that reached it (no search is repeated).

Initialisation: PCA of the cloud. For partial clouds the camera sees the front only, so start
frames have one axis along the viewing ray and the centre is put *behind* the visible surface by
a hidden half-depth guessed from the lateral extents; several frames × shape seeds × depths are
screened on a subsample and the best is polished on all points. ``inits=`` (several given SQs,
e.g. :func:`rgbsq.fitting.hypotheses.network_hypotheses`) are screened together by batched LM
and the best ``n_polish`` polished (batched LM with ``polish_iterations`` > 0, else scipy).

:func:`data_costs` scores any SQs under the objective a fit with the same keywords minimises
(without the start-relative prior). ``rgbsq eval fit`` scores each fit and its true SQ this
way, to tell a search that stopped in a worse minimum from an objective that prefers the fit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from rgbsq.errors import InvalidInputError
from rgbsq.sq import Superquadric
from rgbsq.sq.implicit import radial_distance

SCALE_BOUNDS_M = (0.002, 0.6)
SHAPE_BOUNDS = (0.1, 2.0)
SHAPE_SEEDS = ((1.0, 1.0), (0.3, 0.3), (0.3, 1.0))
F_SCALE = 0.02  # soft_l1 knee, in units of the cloud extent
COVERAGE_WEIGHT = 0.5
PRIOR_WEIGHT = 0.02
FACING_GAIN = 20.0  # partial coverage weight sigmoid(FACING_GAIN * (n.v - FACING_OFFSET))
FACING_OFFSET = 0.2
COVERAGE_SLACK = 1.5  # partial coverage distances below this many cloud spacings are free
EUCLIDEAN_CORRECTION = True  # partial surface term: radial distance x cos(ray, normal)
SLACK_GRAZING = 0.0
OCCLUDER_RADIUS = 2.5  # an occluder point hides rays within this many of its spacings
FLOOR_WEIGHT = 2.0  # floor term: weight of the rms penetration (per point, like the surface)
FLOOR_SLACK_M = 0.002  # penetrations of the floor up to this depth [m] are free (noise)


def point_logs(points_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The shape-independent part of :func:`euclidean_residual` for points (..., 3):
    log|coordinates| (..., 3) and the distance from the SQ centre r (...,) [m]."""
    p = np.asarray(points_local, dtype=float)
    return np.log(np.maximum(np.abs(p), 1e-12)), np.sqrt(np.einsum("...i,...i->...", p, p))


def euclidean_residual(
    points_local: np.ndarray | None,
    scales: np.ndarray,
    shapes: np.ndarray,
    logs: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """First-order Euclidean distance (N,) [m] of points in the SQ frame, signed like the radial.

    The radial (Gross–Boult) distance times cos(angle between the ray from the centre and the
    surface normal): for F^(ε1/2), homogeneous of degree 1, this is Taubin's value / gradient
    norm. The plain radial distance inflates errors of points on flat faces far from the axis
    (their ray meets the surface at a grazing angle) and so biases noisy partial fits towards
    fat SQs. Uses Euler's identity ∇F·p = (2/ε1) F, all in log space (same broadcasting as
    :mod:`rgbsq.sq.implicit`). ``logs``: :func:`point_logs` of ``points_local`` when known (the
    rows of a finite-difference batch that only change scales or exponents share them).
    """
    a = np.asarray(scales, dtype=float)
    e = np.asarray(shapes, dtype=float)
    e1, e2 = e[..., 0], e[..., 1]
    lax, r = point_logs(points_local) if logs is None else logs
    lx = (2.0 / e2) * (lax[..., 0] - np.log(a[..., 0]))
    ly = (2.0 / e2) * (lax[..., 1] - np.log(a[..., 1]))
    lz = (2.0 / e1) * (lax[..., 2] - np.log(a[..., 2]))
    lxy = np.logaddexp(lx, ly)
    lf = np.logaddexp((e2 / e1) * lxy, lz)
    d_r = r * -np.expm1(-0.5 * e1 * lf)
    common = (e2 / e1 - 1.0) * lxy
    # log |∇F| by a three-term log-sum-exp, written out (a reduction over a trailing axis of
    # length 3 is several times slower in numpy than elementwise ops on the components)
    g0, g1, g2 = common + lx - lax[..., 0], common + ly - lax[..., 1], lz - lax[..., 2]
    m = np.maximum(np.maximum(g0, g1), g2)
    log_gnorm = m + 0.5 * np.log(
        np.exp(2.0 * (g0 - m)) + np.exp(2.0 * (g1 - m)) + np.exp(2.0 * (g2 - m))
    )
    cos = np.exp(lf - log_gnorm - np.log(np.maximum(r, 1e-12)))
    return d_r * np.minimum(cos, 1.0)


def _angle_grid(n_eta: int, n_omega: int) -> tuple[np.ndarray, np.ndarray]:
    """(η, ω) (K,) of the coverage samples: ``n_eta - 2`` latitudes (no poles) × ``n_omega``."""
    eta, omega = np.meshgrid(
        np.linspace(-np.pi / 2, np.pi / 2, n_eta)[1:-1],
        np.linspace(-np.pi, np.pi, n_omega, endpoint=False),
    )
    return eta.ravel(), omega.ravel()


class _Grid:
    """Fixed (η, ω) coverage samples with their signed-power logs precomputed.

    Surface points and (parametric) normals of B SQs at these angles are then products of
    ``exp(ε · log|cos|)`` terms: no per-evaluation logs and no implicit-gradient evaluation.
    """

    def __init__(self, n_eta: int, n_omega: int) -> None:
        eta, omega = _angle_grid(n_eta, n_omega)
        self.size = len(eta)

        def split(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.sign(v), np.log(np.maximum(np.abs(v), 1e-300))

        (self.sce, self.lce), (self.sse, self.lse) = split(np.cos(eta)), split(np.sin(eta))
        (self.scw, self.lcw), (self.ssw, self.lsw) = split(np.cos(omega)), split(np.sin(omega))

    def points_and_normals(self, scales: np.ndarray, shapes: np.ndarray):
        """scales (B, 3), shapes (B, 2) -> local points (B, K, 3), unit normals (B, K, 3)."""
        a1, a2, a3 = (scales[:, i : i + 1] for i in range(3))
        e1, e2 = shapes[:, 0:1], shapes[:, 1:2]
        ce = self.sce * np.exp(e1 * self.lce)
        pts = np.stack(
            [
                a1 * ce * self.scw * np.exp(e2 * self.lcw),
                a2 * ce * self.ssw * np.exp(e2 * self.lsw),
                a3 * self.sse * np.exp(e1 * self.lse),
            ],
            axis=-1,
        )
        cn = self.sce * np.exp((2.0 - e1) * self.lce)
        n = np.stack(
            [
                cn * self.scw * np.exp((2.0 - e2) * self.lcw) / a1,
                cn * self.ssw * np.exp((2.0 - e2) * self.lsw) / a2,
                self.sse * np.exp((2.0 - e1) * self.lse) / a3,
            ],
            axis=-1,
        )
        n /= np.sqrt(np.einsum("bki,bki->bk", n, n))[..., None]
        return pts, n


_GRID = _Grid(17, 28)


@dataclass(frozen=True)
class FitResult:
    """superquadric: the fit (same frame as the input points); residual: RMS radial distance of
    the observed points [m]; n_points: points used; iterations: total residual evaluations."""

    superquadric: Superquadric
    residual: float
    n_points: int
    iterations: int


class _Problem:
    """Residuals of the objective, evaluated for a batch of parameter vectors at once.

    The Jacobian is a forward difference whose 11 perturbed residual vectors are computed in one
    broadcast numpy call (far fewer Python round trips than scipy's column-by-column '2-point').
    """

    def __init__(
        self,
        pts: np.ndarray,
        view: np.ndarray | None,
        partial: bool,
        prior_w: float,
        coverage_w: float = COVERAGE_WEIGHT,
    ):
        self.pts = pts
        self.tree = cKDTree(pts, balanced_tree=False)
        self.view = view  # viewpoint (3,) in normalised coordinates, or None
        self.partial = partial
        self.prior_w = prior_w
        self.coverage_w = coverage_w
        self.n = len(pts)
        self.scale_bounds = (0.0, np.inf)
        self.occ: _Occluders | None = None
        # floor plane (normal (3,), offset, slack) in normalised coordinates: a sample p lies
        # n·p + offset above the floor (one more residual column); None: no floor term
        self.floor: tuple[np.ndarray, float, float] | None = None
        self.floor_w = FLOOR_WEIGHT
        self.grid = _GRID
        self.spacing = (
            float(np.median(self.tree.query(pts, k=2)[0][:, 1])) if len(pts) > 1 else 0.0
        )

    @staticmethod
    def unpack(x: np.ndarray, R0: np.ndarray):
        """x (B, 11), R0 (3, 3) or (B, 3, 3) -> scales (B, 3), shapes (B, 2), R (B, 3, 3), t."""
        R = R0 @ Rotation.from_rotvec(x[:, 5:8]).as_matrix()
        return np.exp(x[:, 0:3]), x[:, 3:5], R, x[:, 8:11]

    def residuals_batch(
        self,
        x: np.ndarray,
        R0: np.ndarray,
        x_prior: np.ndarray,
        base: np.ndarray | None = None,
        search: tuple[np.ndarray, np.ndarray | None] | None = None,
        return_search: bool = False,
    ):
        """x (B, 11) -> residuals (B, M); with ``return_search`` also the search (see below).

        base (B,) int: row ``i`` reuses the coverage neighbours (nearest cloud point of each
        grid sample) and the occlusion mask found for row ``base[i]``; rows with
        ``base[i] == i`` search afresh, and every ``base[i]`` must be such a row. For
        finite-difference rows this is exact almost everywhere (the nearest point does not
        change under a 1e-6 step) and skips the KD-tree searches that dominate the cost. Rows
        that differ from their base row only in the pose share its SQ grid; rows that differ
        only in scales or exponents share its point logs.

        search: ``(nn (F, K) int, occluded (F, K) bool or None)`` of the F rows that would
        search afresh (all rows when ``base`` is None), as returned by an earlier call at the
        same parameters: the searches are skipped (:meth:`solve_batch` passes on the search
        of the step it accepted).
        """
        scales, shapes, R, t = self.unpack(x, R0)
        B = len(x)
        rows = np.arange(B)
        fresh = rows if base is None else np.flatnonzero(base == rows)

        def share(same: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Rows to compute (U,), and the position (B,) of each row's value among them."""
            own = rows if base is None else np.where(same, base, rows)
            todo = np.flatnonzero(own == rows)
            pos = np.empty(B, dtype=np.int64)
            pos[todo] = np.arange(len(todo))
            return todo, pos[own]

        same_pose = same_shape = np.zeros(B, dtype=bool)
        if base is not None:
            same_pose = np.all(x[:, 5:] == x[base, 5:], axis=1)
            if np.ndim(R0) == 3:
                same_pose &= np.all(R0 == R0[base], axis=(1, 2))
            same_shape = np.all(x[:, :5] == x[base, :5], axis=1)
        if EUCLIDEAN_CORRECTION and self.partial:
            poses, idx = share(same_pose)  # point logs: computed once per distinct pose
            local = np.matmul(self.pts[None, :, :] - t[poses, None, :], R[poses])
            lax, r = point_logs(local)
            sc, sh = scales[:, None, :], shapes[:, None, :]
            r_obs = euclidean_residual(None, sc, sh, logs=(lax[idx], r[idx]))
        else:
            local = np.matmul(self.pts[None, :, :] - t[:, None, :], R)
            r_obs = radial_distance(local, scales[:, None, :], shapes[:, None, :])
        sizes, idx = share(same_shape)  # SQ grid: computed once per distinct scales and shapes
        grid_local, grid_n = self.grid.points_and_normals(scales[sizes], shapes[sizes])
        grid_local, grid_n = grid_local[idx], grid_n[idx]  # (B, K, 3) each
        grid = np.matmul(grid_local, R.transpose(0, 2, 1)) + t[:, None, :]
        K = grid.shape[1]
        occlusion = self.partial and self.view is not None and self.occ is not None
        if search is None:
            nn_f = self.tree.query(grid[fresh].reshape(-1, 3), k=1)[1].reshape(len(fresh), K)
            occ_f = self.occ.hidden(grid[fresh]) if occlusion else None
        else:
            nn_f, occ_f = search
        nn = np.empty((B, K), dtype=np.int64)
        nn[fresh] = nn_f
        occluded = None
        if occlusion:
            occluded = np.zeros((B, K), dtype=bool)
            occluded[fresh] = occ_f
        if base is not None:
            nn = nn[base]
            occluded = None if occluded is None else occluded[base]
        diff = grid - self.pts[nn]
        d_cov = np.sqrt(np.einsum("bki,bki->bk", diff, diff))
        if self.partial and self.view is not None:
            normals = np.matmul(grid_n, R.transpose(0, 2, 1))
            to_cam = self.view - grid
            to_cam /= np.sqrt(np.einsum("bki,bki->bk", to_cam, to_cam))[..., None]
            facing = np.einsum("bki,bki->bk", normals, to_cam)
            w = 1.0 / (1.0 + np.exp(-FACING_GAIN * (facing - FACING_OFFSET)))
            if occluded is not None:
                w = w * ~occluded
            if COVERAGE_SLACK > 0:
                # a camera samples a face seen at a grazing angle sparsely (density ~ n.v):
                # the free distance grows like 1 / sqrt(n.v) there
                slack = COVERAGE_SLACK * self.spacing
                if SLACK_GRAZING:
                    slack = slack / np.sqrt(np.clip(facing, 0.05, 1.0))
                d_cov = np.maximum(d_cov - slack, 0.0)
        else:
            w = 1.0
        r_cov = self.coverage_w * np.sqrt(self.n / K) * w * d_cov
        r_prior = self.prior_w * np.sqrt(self.n) * (x[:, :5] - x_prior[..., :5])
        parts = [r_obs, r_cov, r_prior]
        if self.floor is not None:
            normal, offset, slack = self.floor
            sink = np.maximum(-(grid @ normal + offset) - slack, 0.0)  # (B, K)
            rms = np.sqrt(np.mean(sink * sink, axis=1, keepdims=True))
            parts.append(self.floor_w * np.sqrt(self.n) * rms)
        res = np.concatenate(parts, axis=1)
        return (res, (nn_f, occ_f)) if return_search else res

    def residuals(self, x: np.ndarray, R0: np.ndarray, x_prior: np.ndarray) -> np.ndarray:
        return self.residuals_batch(x[None, :], R0, x_prior)[0]

    def jacobian(self, x: np.ndarray, R0: np.ndarray, x_prior: np.ndarray) -> np.ndarray:
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        _, hi = self.bounds()
        step = np.where(x + h > hi, -h, h)  # stay inside the bounds
        xs = np.vstack([x, x + np.diag(step)])
        r = self.residuals_batch(xs, R0, x_prior, base=np.zeros(len(xs), dtype=np.int64))
        return ((r[1:] - r[0]) / step[:, None]).T

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.r_[
            [np.log(self.scale_bounds[0])] * 3, [SHAPE_BOUNDS[0]] * 2, [-np.pi] * 3, [-3.0] * 3
        ]
        hi = np.r_[
            [np.log(self.scale_bounds[1])] * 3, [SHAPE_BOUNDS[1]] * 2, [np.pi] * 3, [3.0] * 3
        ]
        return lo, hi

    def robust_cost(self, r: np.ndarray) -> np.ndarray:
        """soft_l1 cost (B,) of residuals (B, M), as scipy's ``least_squares`` reports it."""
        z = (r / F_SCALE) ** 2
        return F_SCALE**2 * np.sum(np.sqrt(1.0 + z) - 1.0, axis=-1)

    def solve_batch(
        self,
        x: np.ndarray,
        R0: np.ndarray,
        x_prior: np.ndarray,
        n_iter: int,
        rtol: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Levenberg–Marquardt (IRLS for soft_l1) on H starts at once, fully vectorised.

        x, x_prior (H, 11); R0 (H, 3, 3). Returns the improved x (H, 11), their costs (H,) and
        the number of residual vectors evaluated.
        Each iteration is one batched residual call for the H × 11 forward differences and one
        for the H trial steps, so many starts cost about as much as one scipy solve.

        rtol > 0: a start whose accepted step lowers its cost by less than ``rtol`` (relative)
        is converged and leaves the batch (later iterations cost only the starts still moving).
        """
        lo, hi = self.bounds()
        x = np.clip(x, lo + 1e-9, hi - 1e-9)
        H, P = x.shape
        cost = np.full(H, np.inf)
        lam = np.full(H, 1e-2)
        active = np.arange(H)
        n_evals = 0
        eye = np.vstack([np.zeros((1, P)), np.eye(P)])  # row 0: the point itself
        # each start's coverage search at its current x (from the step that got it there):
        # the next Jacobian's base row is that x, so it need not search again
        nn_at_x: np.ndarray | None = None
        occ_at_x: np.ndarray | None = None
        for it in range(n_iter):
            if not len(active):
                break
            A_ = len(active)
            xa = x[active]
            R_rep = np.repeat(R0[active], P + 1, axis=0)
            p_rep = np.repeat(x_prior[active], P + 1, axis=0)
            base = np.repeat(np.arange(A_) * (P + 1), P + 1)
            h = 1e-6 * np.maximum(1.0, np.abs(xa))
            step = np.where(xa + h > hi, -h, h)
            xs = (xa[:, None, :] + step[:, None, :] * eye).reshape(-1, P)
            known = None
            if nn_at_x is not None:
                known = (nn_at_x[active], None if occ_at_x is None else occ_at_x[active])
            rj, (nn_x, occ_x) = self.residuals_batch(
                xs, R_rep, p_rep, base=base, search=known, return_search=True
            )
            rj = rj.reshape(A_, P + 1, -1)
            if nn_at_x is None:  # first iteration, every start active: searched afresh
                nn_at_x, occ_at_x = nn_x, occ_x
            n_evals += A_ * (P + 2)
            r = rj[:, 0]
            if it == 0:
                cost = self.robust_cost(r)
            J = (rj[:, 1:] - r[:, None, :]) / step[:, :, None]  # (A, P, M) = Jᵀ
            w = 1.0 / np.sqrt(1.0 + (r / F_SCALE) ** 2)  # IRLS weights of soft_l1
            A = np.einsum("hpm,hm,hqm->hpq", J, w, J)
            g = np.einsum("hpm,hm->hp", J, w * r)
            damp = lam[active, None] * np.maximum(np.diagonal(A, axis1=1, axis2=2), 1e-9)
            A = A + damp[:, :, None] * np.eye(P)
            delta = -np.linalg.solve(A, g[:, :, None])[:, :, 0]
            x_new = np.clip(xa + delta, lo + 1e-9, hi - 1e-9)
            r_new, (nn_new, occ_new) = self.residuals_batch(
                x_new, R0[active], x_prior[active], return_search=True
            )
            c_new = self.robust_cost(r_new)
            c_old = cost[active]
            ok = c_new < c_old
            x[active[ok]], cost[active[ok]] = x_new[ok], c_new[ok]
            nn_at_x[active[ok]] = nn_new[ok]
            if occ_at_x is not None:
                occ_at_x[active[ok]] = occ_new[ok]
            lam[active] = np.where(ok, lam[active] * 0.3, lam[active] * 10.0)
            if rtol > 0:
                done = ok & (c_old - c_new <= rtol * c_old)
                active = active[~done]
        return x, cost, n_evals

    def solve(self, x0: np.ndarray, R0: np.ndarray, x_prior: np.ndarray, max_nfev: int):
        lo, hi = self.bounds()
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        return least_squares(
            self.residuals,
            x0,
            jac=self.jacobian,
            bounds=(lo, hi),
            loss="soft_l1",
            f_scale=F_SCALE,
            max_nfev=max_nfev,
            args=(R0, x_prior),
            x_scale=np.r_[[0.3] * 3, [0.3] * 2, [0.3] * 3, [0.1] * 3],
            ftol=1e-6,
            xtol=1e-6,
        )


class _Occluders:
    """Points of *other* objects seen by the same camera, to tell occluded SQ samples apart.

    A camera-facing SQ sample is hidden when an occluder point lies on (nearly) the same camera
    ray and in front of it: nothing can be observed there, so the coverage term must not pull
    the SQ away from it (in clutter it otherwise shrinks every partly covered object towards its
    visible part). Rays are compared by their direction's projection on the plane z = 1 of a
    frame at the viewpoint; two rays match within ``radius`` (angular, from the occluders'
    own sampling density).
    """

    def __init__(self, occluders: np.ndarray, view: np.ndarray, target: np.ndarray, margin: float):
        z = target - view
        z = z / np.linalg.norm(z)
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        self.R = np.stack([x, np.cross(z, x), z], axis=1)  # columns: ray frame axes
        self.view = view
        uv, depth = self._project(occluders)
        keep = depth > 1e-9
        self.uv, self.depth = uv[keep], depth[keep]
        self.tree = cKDTree(self.uv)
        # each occluder point covers a disc of its own sampling spacing (objects far apart in
        # size / point count differ a lot in ray density)
        nn = self.tree.query(self.uv, k=2)[0][:, 1] if len(self.uv) > 1 else np.ones(1)
        self.radius = OCCLUDER_RADIUS * np.minimum(nn, 4.0 * np.median(nn)) + 1e-9
        self.max_radius = float(self.radius.max())
        self.margin = margin

    def _project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = (pts - self.view) @ self.R
        depth = c[..., 2]
        return c[..., :2] / np.maximum(depth, 1e-9)[..., None], depth

    def hidden(self, pts: np.ndarray) -> np.ndarray:
        """Boolean mask (...,) of points (..., 3) behind an occluder point on their ray."""
        uv, depth = self._project(pts)
        d, j = self.tree.query(uv.reshape(-1, 2), k=1, distance_upper_bound=self.max_radius)
        found = j < len(self.depth)
        found[found] = d[found] < self.radius[j[found]]
        d_occ = np.full(found.shape, np.inf)
        d_occ[found] = self.depth[j[found]]
        return (d_occ < depth.reshape(-1) - self.margin).reshape(depth.shape)


def _proper(axes: np.ndarray) -> np.ndarray:
    R = np.array(axes, dtype=float)
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1.0
    return R


def _candidates(pts: np.ndarray, view: np.ndarray | None, partial: bool):
    """Yield (scales (3,), shapes (2,), R (3, 3), t (3,)) start values in normalised coords."""
    centre = pts.mean(axis=0)
    if not partial or view is None:
        _, vecs = np.linalg.eigh(np.cov((pts - centre).T))
        for z_axis in range(3):
            order = [(z_axis + 1) % 3, (z_axis + 2) % 3, z_axis]
            R = _proper(vecs[:, order])
            loc = (pts - centre) @ R
            lo, hi = np.percentile(loc, 1, axis=0), np.percentile(loc, 99, axis=0)
            t = centre + R @ (0.5 * (lo + hi))
            half = np.maximum(0.5 * (hi - lo), 0.01)
            for sh in SHAPE_SEEDS:
                yield half, np.array(sh), R, t
        return
    v = centre - view
    v /= np.linalg.norm(v)  # viewing ray, away from the camera
    lat = (pts - centre) - np.outer((pts - centre) @ v, v)
    _, vecs = np.linalg.eigh(np.cov(lat.T))
    u1, u2 = vecs[:, 2], vecs[:, 1]  # largest lateral spread first
    u1 -= (u1 @ v) * v
    u1 /= np.linalg.norm(u1)
    u2 = np.cross(v, u1)
    s1 = np.percentile(np.abs((pts - centre) @ u1), 98)
    s2 = np.percentile(np.abs((pts - centre) @ u2), 98)
    depth = (pts - centre) @ v
    front = np.percentile(depth, 2)
    d_obs = 0.5 * (np.percentile(depth, 98) - front)
    lat_c = centre + u1 * np.median((pts - centre) @ u1) + u2 * np.median((pts - centre) @ u2)
    for h in {max(d_obs, 0.5 * s2), max(d_obs, s2)}:
        t = lat_c + (front + h) * v
        # SQ z along the viewing ray (upright object seen from above) ...
        yield from (
            (np.array([s1, s2, h]), np.array(sh), _proper(np.column_stack([u1, u2, -v])), t)
            for sh in SHAPE_SEEDS
        )
        # ... or along the main lateral axis (object lying on its side)
        yield from (
            (np.array([s2, h, s1]), np.array(sh), _proper(np.column_stack([u2, -v, u1])), t)
            for sh in SHAPE_SEEDS
        )


def partial_starts(
    points: npt.ArrayLike,
    viewpoint: npt.ArrayLike | None = None,
    shapes: npt.ArrayLike | None = None,
    all_depths: bool = False,
    all_shapes: bool = False,
) -> list[Superquadric]:
    """The from-scratch fitter's view-aligned PCA starts for a partial cloud (N, 3) [m].

    One frame with the SQ z along the viewing ray and one with it along the main lateral axis,
    at the first hidden-depth guess (both guesses with ``all_depths``); exponents ``shapes``
    (2,) (default the first shape seed), plus every shape seed with ``all_shapes``. Same
    frame as the cloud; ``viewpoint`` None = origin.
    """
    p = np.asarray(points, dtype=float)
    centre = p.mean(axis=0)
    s = max(float(np.ptp(p, axis=0).max()), 1e-3)
    vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float)
    out = []
    for k, (sc, sh, R, t) in enumerate(_candidates((p - centre) / s, (vp - centre) / s, True)):
        if (k % len(SHAPE_SEEDS) and not all_shapes) or (
            k >= 2 * len(SHAPE_SEEDS) and not all_depths
        ):
            continue
        sc = np.clip(sc * s, *SCALE_BOUNDS_M)
        out.append(Superquadric(sc, sh, R, t * s + centre))
        if shapes is not None and k % len(SHAPE_SEEDS) == 0:
            out[-1] = out[-1].replace(shapes=shapes)
    return out


def floor_plane(plane: npt.ArrayLike) -> tuple[np.ndarray, float]:
    """``(normal (3,) unit, offset)`` of a floor plane ``[nx, ny, nz, d]`` (4,): a point p lies
    ``normal · p + offset`` [m] above it (the normal points away from the floor, into the bin).

    Raises :class:`InvalidInputError` for a plane that is not 4 finite numbers with a non-zero
    normal."""
    try:
        f = np.asarray(plane, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"floor plane must be 4 numbers [n, d], got {plane!r}") from exc
    if f.shape != (4,) or not np.all(np.isfinite(f)):
        raise InvalidInputError(f"floor plane must be 4 finite numbers [n, d], got {plane!r}")
    norm = float(np.linalg.norm(f[:3]))
    if norm < 1e-9:
        raise InvalidInputError(f"floor plane normal must be non-zero, got {plane!r}")
    return f[:3] / norm, float(f[3]) / norm


def fit_superquadric(points: npt.ArrayLike, **kwargs) -> FitResult:
    """Fit one SQ to a cloud (N, 3) [m]; the result is in the cloud's frame.

    Keywords (the search's: :func:`_fit`; the objective's: :func:`_setup`): partial=True,
    init=None, viewpoint=None, prior_weight, max_nfev, screen_points, fit_points, n_polish
    (screened starts polished on all points), coverage_weight, seed, floor (a plane ``[n, d]``
    (4,) in the cloud's frame, see :func:`floor_plane`), floor_weight, floor_slack [m].

    partial: the cloud is a single-view observation; ``viewpoint`` (3,) is the camera centre in
    the cloud's frame — None means the origin, i.e. the cloud is in the camera frame.
    init: start from this SQ only (no multi-start); the prior then pulls towards it.

    BLAS is limited to one thread while solving: the matrices are tiny (≤ 3000 × 11) and a
    multi-threaded OpenBLAS SVD on a busy machine was measured ~300× slower.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _fit(points, **kwargs)


@dataclass(frozen=True)
class _Setup:
    """A cloud's objective as :func:`_fit` builds it: points (N, 3) [m], normalised points q
    (N, 3) (``(p - centre) / s``), the polish problem ``full`` on ``fit_points`` of them, the
    normalisation, the viewpoint (normalised; None for complete clouds) and the seeded rng
    that drew the subsample (the screening draws from it next)."""

    p: np.ndarray
    q: np.ndarray
    full: _Problem
    centre: np.ndarray
    s: float
    view: np.ndarray | None
    rng: np.random.Generator


def _setup(
    points: npt.ArrayLike,
    *,
    partial: bool = True,
    viewpoint: npt.ArrayLike | None = None,
    prior_weight: float = PRIOR_WEIGHT,
    fit_points: int = 1000,
    coverage_weight: float = COVERAGE_WEIGHT,
    seed: int = 0,
    occluders: npt.ArrayLike | None = None,
    occlusion_margin: float = 0.003,
    grid: tuple[int, int] = (17, 28),
    floor: npt.ArrayLike | None = None,
    floor_weight: float = FLOOR_WEIGHT,
    floor_slack: float = FLOOR_SLACK_M,
) -> _Setup:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 10 or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"expected >= 10 finite points (N, 3), got {p.shape}")
    centre = p.mean(axis=0)
    s = float(np.ptp(p, axis=0).max())
    s = max(s, 1e-3)
    q = (p - centre) / s
    view = None
    if partial:
        vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float)
        view = (vp - centre) / s
    rng = np.random.default_rng(seed)
    q_fit = q if len(q) <= fit_points else q[rng.choice(len(q), size=fit_points, replace=False)]
    full = _Problem(q_fit, view, partial, prior_weight, coverage_weight)
    full.grid = _Grid(*grid)
    full.scale_bounds = (SCALE_BOUNDS_M[0] / s, SCALE_BOUNDS_M[1] / s)
    if partial and occluders is not None:
        o = np.asarray(occluders, dtype=float).reshape(-1, 3)
        o = o[np.all(np.isfinite(o), axis=1)]
        if len(o) >= 3:
            full.occ = _Occluders((o - centre) / s, view, np.zeros(3), occlusion_margin / s)
    if floor is not None and floor_weight > 0:
        normal, offset = floor_plane(floor)
        full.floor = (normal, (float(normal @ centre) + offset) / s, floor_slack / s)
        full.floor_w = floor_weight
    return _Setup(p, q, full, centre, s, view, rng)


def _search_keywords() -> frozenset[str]:
    """Keywords of :func:`fit_superquadric` that steer only the search: :func:`_fit`'s own."""
    import inspect

    params = inspect.signature(_fit).parameters.values()
    return frozenset(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY)


def data_costs(points: npt.ArrayLike, sqs: Sequence[Superquadric], **kwargs) -> np.ndarray:
    """The data cost (K,) of each SQ in ``sqs`` (the cloud's frame) under the objective that
    ``fit_superquadric(points, **kwargs)`` minimises: its surface, coverage and floor terms
    (soft_l1, in the solver's normalised units, as ``least_squares`` reports a cost), on the
    same subsample of ``points`` (N, 3) [m]. The weak prior is left out: it pulls each start
    towards itself, so it is no part of how well an SQ explains the cloud. Search keywords
    (``inits``, ``n_polish``, ...) are accepted and ignored, so a fit's own keywords can be
    passed. Lower explains the cloud better: a true SQ cheaper than the fit means the search
    missed a better minimum; a true SQ no cheaper means the objective cannot tell them apart.
    """
    kw = {k: v for k, v in kwargs.items() if k not in _search_keywords()}
    st = _setup(points, **kw)
    sqs = list(sqs)
    if not sqs:
        return np.zeros(0)
    c, s = st.centre, st.s
    x = np.stack(
        [np.r_[np.log(h.scales / s), h.shapes, np.zeros(3), (h.translation - c) / s] for h in sqs]
    )
    R0 = np.stack([h.rotation for h in sqs])
    with_prior = st.full.residuals_batch(x, R0, x)  # the prior residuals are 0 at x_prior = x
    return st.full.robust_cost(with_prior)


def _fit(
    points: npt.ArrayLike,
    *,
    init: Superquadric | None = None,
    max_nfev: int = 40,
    screen_points: int = 300,
    n_polish: int = 3,
    inits: Sequence[Superquadric] | None = None,
    screen_iterations: int = 4,
    polish_iterations: int = 0,
    polish_rtol: float = 0.0,
    screen_grid: tuple[int, int] = (11, 16),
    **objective,
) -> FitResult:
    """The search keywords are this function's own; ``objective`` (partial, viewpoint,
    prior_weight, fit_points, coverage_weight, seed, occluders, occlusion_margin, grid, floor,
    floor_weight, floor_slack) defines what it minimises (:func:`_setup`)."""
    st = _setup(points, **objective)
    partial = st.full.partial
    p, q, full, centre, s, view, rng = st.p, st.q, st.full, st.centre, st.s, st.view, st.rng
    occ = full.occ
    nfev = 0
    if inits is not None:  # several hypotheses: batched LM screening, polish the best
        return _fit_hypotheses(
            p,
            q,
            full,
            list(inits),
            centre,
            s,
            rng,
            screen_points,
            screen_iterations,
            n_polish,
            max_nfev,
            polish_iterations,
            screen_grid,
            polish_rtol,
        )
    if init is not None:
        starts = [(init.scales / s, init.shapes, init.rotation, (init.translation - centre) / s)]
    else:
        starts = list(_candidates(q, view, partial))
    xs = []
    for sc, sh, R, t in starts:
        sc = np.clip(sc, full.scale_bounds[0] * 1.01, full.scale_bounds[1] * 0.99)
        xs.append((np.r_[np.log(sc), sh, np.zeros(3), t], R))
    if len(xs) > 1:
        sub = q[rng.choice(len(q), size=min(screen_points, len(q)), replace=False)]
        screen = _Problem(sub, view, partial, full.prior_w, full.coverage_w)
        screen.scale_bounds = full.scale_bounds
        screen.occ, screen.floor, screen.floor_w = occ, full.floor, full.floor_w
        scored = []
        for x0, R in xs:
            r = screen.solve(x0, R, x0, max_nfev=8)
            nfev += r.nfev
            scored.append((r.cost, r.x, R, x0))
        scored.sort(key=lambda z: z[0])
        xs_best = [(x, R, x0) for _, x, R, x0 in scored[:n_polish]]
    else:
        xs_best = [(xs[0][0], xs[0][1], xs[0][0])]
    best = None
    for x0, R, xp in xs_best:
        r = full.solve(x0, R, xp, max_nfev=max_nfev)
        nfev += r.nfev
        if best is None or r.cost < best[0].cost:
            best = (r, R)
    res, R0 = best
    scales, shapes, R, t = (v[0] for v in full.unpack(res.x[None, :], R0))
    sq = Superquadric(scales * s, np.clip(shapes, *SHAPE_BOUNDS), R, t * s + centre)
    rms = float(np.sqrt(np.mean(sq.radial_distance(p) ** 2)))
    return FitResult(sq, rms, len(p), int(nfev))


def _fit_hypotheses(
    p: np.ndarray,
    q: np.ndarray,
    full: _Problem,
    inits: list[Superquadric],
    centre: np.ndarray,
    s: float,
    rng: np.random.Generator,
    screen_points: int,
    screen_iterations: int,
    n_polish: int,
    max_nfev: int,
    polish_iterations: int,
    screen_grid: tuple[int, int],
    polish_rtol: float = 0.0,
) -> FitResult:
    """Screen SQ hypotheses (parent frame) together on a subsample, polish the best on ``full``.

    Each hypothesis' prior is its own start (log-scales and exponents)."""
    if not inits:
        raise InvalidInputError("inits must hold at least one Superquadric")
    lo_s, hi_s = full.scale_bounds[0] * 1.01, full.scale_bounds[1] * 0.99
    x0 = np.stack(
        [
            np.r_[
                np.log(np.clip(h.scales / s, lo_s, hi_s)),
                h.shapes,
                np.zeros(3),
                (h.translation - centre) / s,
            ]
            for h in inits
        ]
    )
    R0 = np.stack([h.rotation for h in inits])
    nfev = 0
    if len(inits) > 1 and screen_iterations > 0:
        sub = q[rng.choice(len(q), size=min(screen_points, len(q)), replace=False)]
        screen = _Problem(sub, full.view, full.partial, full.prior_w, full.coverage_w)
        screen.scale_bounds, screen.occ = full.scale_bounds, full.occ
        screen.floor, screen.floor_w = full.floor, full.floor_w
        screen.grid = _Grid(*screen_grid)
        xs, cost, n_evals = screen.solve_batch(x0.copy(), R0, x0, screen_iterations)
        nfev += n_evals
        order = np.argsort(cost)[: max(n_polish, 1)]
    else:
        xs, order = x0, np.arange(min(len(inits), max(n_polish, 1)))
    if polish_iterations:  # batched LM on the survivors, all points, full grid
        xp, cp, n_evals = full.solve_batch(
            xs[order].copy(), R0[order], x0[order], polish_iterations, rtol=polish_rtol
        )
        nfev += n_evals
        k = int(np.argmin(cp))
        res_x, R = xp[k], R0[order[k]]
    else:
        best = None
        for k in order:
            r = full.solve(xs[k], R0[k], x0[k], max_nfev=max_nfev)
            nfev += r.nfev
            if best is None or r.cost < best[0].cost:
                best = (r, R0[k])
        res_x, R = best[0].x, best[1]
    scales, shapes, Rf, t = (v[0] for v in full.unpack(res_x[None, :], R))
    sq = Superquadric(scales * s, np.clip(shapes, *SHAPE_BOUNDS), Rf, t * s + centre)
    rms = float(np.sqrt(np.mean(sq.radial_distance(p) ** 2)))
    return FitResult(sq, rms, len(p), int(nfev))
