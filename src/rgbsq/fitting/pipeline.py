"""Scene fitting: per-instance clouds -> superquadrics (paper Sec. III-C).

``SceneFitter(config).fit_instances([(instance_id, points, viewpoint), ...])`` runs, per scene:

1. validation (:func:`rgbsq.fitting.preprocess.validate_cloud`); a bad cloud gives an
   :class:`InstanceFit` with ``error`` set and the other instances are still fitted;
2. pre-processing (support plane + outlier removal + FPS, :mod:`rgbsq.fitting.preprocess`);
   ``no_pre`` only drops non-finite rows and sub-samples at random;
3. the network, **batched over all instances of the scene**, in a view-aligned frame (origin
   at the camera, z towards the cloud centroid: the frame the network was trained in; any roll
   about z is a valid input, because training rolls the camera at random, though the network's
   guesses differ between rolls: see the second look below);
4. post-processing: rigid ICP of the SQ surface to the cloud (:func:`refine.icp_refine`), then
   the partial-aware 11-parameter refinement (:mod:`rgbsq.fitting.optim_fitter`): the ICP'd
   network SQ and the guesses its parameter ambiguities make equally plausible
   (:func:`rgbsq.fitting.hypotheses.network_hypotheses`: other axis assignments, a 90° turn
   about the view ray, the fitter's 2 PCA starts) are screened together by a batched LM and
   the best 3 polished; the other instances' clouds (and ``context``) mark occluded SQ
   samples. ``no_post`` skips both.

   **Second look** (``second_look_deg``, off by default; 90° is the measured setting): the
   network also predicts from each cloud turned about the viewing ray (same batch), and that
   prediction, turned back, adds its own hypotheses to the screening. The network is not
   equivariant to that roll, so the second guess is a fresh one: where the first led the
   refinement into a wrong minimum, the partial-aware cost, which does prefer the right SQ,
   can pick the second. Cases seen on the stacked unseen set: fits with 2 300 mm² Chamfer
   whose cost on their own cloud was about 5x that of the true SQ. It lowers the unseen means
   of ``rgbsq eval fit --second-look-deg 90`` and costs about 20 ms per instance on ``bench
   fit``, but in the cell's graph the refinement took 1.3x (``ideal`` depth) to 1.6x (``tof``)
   as long per round for no gain in picks; hence off by default (model card, "Second look").

Pre-processing keeps every piece of a cloud after statistical outlier removal (an occluder
often splits an object in two; ``keep_largest_cluster`` restores the DBSCAN largest-cluster
step of :func:`rgbsq.fitting.preprocess.preprocess_cloud`).

With ``FitterConfig.reuse`` set (the fitting node's default; off everywhere else) the fitter is
stateful: an instance whose view is unchanged since an earlier call fitted it gets that fit back
and skips the network and the refinement (:mod:`rgbsq.fitting.reuse`); ``forget`` drops them.

Methods: ``full``, ``no_pre``, ``no_post``, ``no_global``, ``no_local`` (ablation checkpoints),
``optim_only`` (no network: :func:`rgbsq.fitting.optim_fitter.fit_superquadric` alone).

Points may be in any frame; ``viewpoint`` is the camera centre in that frame [m] (None = the
frame is the camera frame, camera at the origin). Results are in the input frame.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rgbsq.errors import ConfigError, MissingResourceError
from rgbsq.fitting.refine import QUALITY_SCALE_M
from rgbsq.fitting.reuse import FitMemory, ReuseConfig
from rgbsq.sq import Superquadric, orthonormalize

METHODS = ("full", "no_pre", "no_post", "no_global", "no_local", "optim_only")
#: outlier removal for clouds cut from a monocular depth estimate (Depth Pro: the one-RGB-camera
#: cell; the fitting node's default). The estimate blurs each silhouette into a skirt of points
#: between the object and what lies behind it; FitterConfig's 5, right for a depth sensor's
#: clouds, keeps more of such sparse points. Under mono depth eval pick's SQs read mTE 10.4 mm /
#: mCD 265 mm² at 5 against 5.1 / 70 at 2, the same session; under ToF 5 read better (picks and
#: means; MODEL_CARD.md, "Outlier removal")
MONOCULAR_OUTLIER_STD_RATIO = 2.0
CHECKPOINTS = {
    "full": "sqnet_full.pt",
    "no_pre": "sqnet_full.pt",
    "no_post": "sqnet_full.pt",
    "no_global": "sqnet_no_global.pt",
    "no_local": "sqnet_no_local.pt",
}


def default_model_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "models"


@dataclass(frozen=True)
class FitterConfig:
    """method: one of METHODS; checkpoint_dir: where sqnet_*.pt live (default rgbsq/models)."""

    method: str = "full"
    checkpoint_dir: str | None = None
    min_points: int = 50
    max_extent: float = 1.0
    # a larger raw cloud is first thinned to this many points (seeded random choice): the
    # network sees 256 FPS points and the refinement 512, while the plane fit, the outlier
    # removal (46 ms at 20 000 points, timed by hand) and the FPS grow with the raw count (up
    # to 30 000 points per object at 640 x 480). 4 000 was cheaper still but fitted the cell's
    # first frames worse (model card, "bench fit"); 0 keeps every point
    max_raw_points: int = 8000
    remove_support_plane: bool = True
    icp_max_distance: tuple[float, float] = (0.003, 0.02)  # [m] clamp of 0.25 * cloud size
    icp_samples: int = 500
    icp_iterations: int = 20
    icp_max_shift: float = 0.25  # reject ICP moves beyond this fraction of the cloud size
    icp_max_turn_deg: float = 30.0  # ... or turns beyond this angle
    refine_nfev: int = 30
    refine_points: int = 512  # FPS of the filtered cloud the refinement fits (network: 256)
    refine_prior_weight: float = 0.002
    optim_nfev: int = 40
    # refinement starts: the network SQ and its ambiguity hypotheses (fitting.hypotheses),
    # screened together (batched LM on screen_points points), the best n_polish refined.
    # Five screening steps on 96 points rank the starts poorly (a start that polishes to the
    # right fit can come below the third). 6 against 3 on eval fit's 500 unseen / 100 seen
    # pairs, two noise seeds, lowered all twelve means (unseen, seed 0: 2.5° / 2.74 mm /
    # 55.9 mm² to 2.1 / 2.63 / 53.4) for about a third more time (MODEL_CARD.md)
    hypotheses: bool = True
    screen_points: int = 96
    screen_iterations: int = 5
    n_polish: int = 6
    polish_iterations: int = 10  # > 0: batched LM polish of the survivors; 0: scipy each
    polish_rtol: float = 3e-4  # a survivor leaves the polish once a step gains < this (relative)
    refine_grid: tuple[int, int] = (13, 22)  # (η, ω) counts of the coverage samples
    screen_grid: tuple[int, int] = (9, 12)
    pca_all_depths: bool = False
    pca_all_shapes: bool = False  # also the fitter's fixed shape seeds (0.3, 0.3), (0.3, 1)
    pca_starts: bool = True  # add the optimisation fitter's 2 view-aligned PCA starts
    # the network's second look: the cloud turned by this angle about the viewing ray [deg]
    # (0: one look, the default; see the module docstring)
    second_look_deg: float = 0.0
    # the other instances' clouds mark SQ samples hidden behind them (clutter occlusion)
    use_occluders: bool = True
    # weight of the refinement's floor term when fit_instances is given the floor plane
    # (optim_fitter.FLOOR_WEIGHT; 0: the floor is ignored, as the cell's fitting node does by
    # default: MODEL_CARD.md, "with the floor term")
    floor_weight: float = 2.0
    # preprocess: keep only the largest DBSCAN cluster (drops pieces of an object split by an
    # occluder: off by default; statistical outlier removal always runs)
    keep_largest_cluster: bool = False
    # preprocess: statistical outlier removal drops points whose mean distance to their 20
    # nearest neighbours exceeds the cloud's mean by this many standard deviations. 5 keeps
    # faces seen at grazing angles, which 2 thinned by about a fifth, and still drops nine in
    # ten flying pixels: right for clouds from a depth sensor (eval fit's, ToF). A monocular
    # estimate smears the edges: see MONOCULAR_OUTLIER_STD_RATIO (MODEL_CARD.md, "Outlier
    # removal")
    outlier_std_ratio: float = 5.0
    threads: int = 2
    # instances refined at once (threads; 1: one after the other). Each instance's result does
    # not depend on it: every refinement draws from its own seeded generator
    refine_workers: int = 2
    seed: int = 0
    # stateful: hand back the previous request's fit of an instance whose view is unchanged
    # (rgbsq.fitting.reuse; None: fit every instance afresh, as every evaluation does)
    reuse: ReuseConfig | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.refine_workers, int) or self.refine_workers < 1:
            raise ConfigError(f"refine_workers must be an int >= 1, got {self.refine_workers!r}")
        if not (np.isfinite(self.second_look_deg) and 0.0 <= self.second_look_deg < 360.0):
            raise ConfigError(f"second_look_deg must be in [0, 360), got {self.second_look_deg!r}")
        if self.method not in METHODS:
            raise ConfigError(f"method must be one of {METHODS}, got {self.method!r}")
        if not (np.isfinite(self.floor_weight) and 0.0 <= self.floor_weight <= 100.0):
            raise ConfigError(f"floor_weight must be in [0, 100], got {self.floor_weight!r}")
        if not (np.isfinite(self.outlier_std_ratio) and 0.5 <= self.outlier_std_ratio <= 100.0):
            raise ConfigError(
                f"outlier_std_ratio must be in [0.5, 100], got {self.outlier_std_ratio!r}"
            )
        if self.max_raw_points < 0 or 0 < self.max_raw_points < 2 * self.refine_points:
            raise ConfigError(
                f"max_raw_points must be 0 (keep all) or >= 2 * refine_points "
                f"({2 * self.refine_points}), got {self.max_raw_points}"
            )


@dataclass(frozen=True)
class InstanceFit:
    """Result for one instance. superquadric is None when ``error`` is set.

    quality: mean over the observed points of exp(-|radial distance| / 5 mm), in (0, 1];
    timings_ms: per stage (the batched network time is divided by the batch size);
    reused: the SQ is an earlier request's fit of the same, unchanged view
    (:mod:`rgbsq.fitting.reuse`); its quality is recomputed on this cloud.
    data_costs: only for an instance given an SQ to score (``fit_instances(score=...)``):
    (the fit's, the scored SQ's) data cost under the full method's refinement objective on
    this cloud (:func:`rgbsq.fitting.optim_fitter.data_costs`); None otherwise.
    """

    instance_id: int
    superquadric: Superquadric | None
    quality: float
    n_points: int
    error: str | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    reused: bool = False
    data_costs: tuple[float, float] | None = None


def view_frame(points: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """T_frame_view (4, 4): origin at the viewpoint, z axis towards the cloud centroid."""
    z = points.mean(axis=0) - viewpoint
    z = z / max(np.linalg.norm(z), 1e-9)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = viewpoint
    return T


class SceneFitter:
    """Fits one SQ per instance cloud; see the module docstring."""

    def __init__(self, config: FitterConfig | None = None) -> None:
        self.config = cfg = config or FitterConfig()
        self._net = None
        if cfg.method != "optim_only":
            import torch

            from rgbsq.fitting.train import load_model

            torch.set_num_threads(cfg.threads)
            d = Path(cfg.checkpoint_dir) if cfg.checkpoint_dir else default_model_dir()
            path = d / CHECKPOINTS[cfg.method]
            if not path.exists():
                raise MissingResourceError(
                    f"no checkpoint {path} for method {cfg.method!r}; train one with "
                    f"`rgbsq train --ablation ...` or use method 'optim_only'"
                )
            self._net = load_model(path)
        self._memory = FitMemory(cfg.reuse) if cfg.reuse is not None else None

    def forget(self) -> None:
        """Drop the remembered fits (``config.reuse``): the next request fits every instance."""
        if self._memory is not None:
            self._memory.clear()

    @property
    def n_points(self) -> int:
        return self._net.config.n_points if self._net is not None else 1000

    def _prepare(self, points: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Network cloud (n_points, 3) and, where ``refine_points`` asks for more, a denser FPS
        (M, 3) of the same filtered cloud for the refinement (else None)."""
        from rgbsq.fitting import preprocess as pre

        cfg = self.config
        if 0 < cfg.max_raw_points < len(points):  # every path: see FitterConfig.max_raw_points
            rng = np.random.default_rng(cfg.seed)
            points = points[np.sort(rng.choice(len(points), cfg.max_raw_points, replace=False))]
        if not cfg.keep_largest_cluster and cfg.method != "no_pre":
            import open3d as o3d

            p = pre.validate_cloud(points, cfg.min_points, cfg.max_extent, allow_non_finite=True)
            if cfg.remove_support_plane:
                p = pre.remove_support_plane(p, up)
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
            _, keep = pc.remove_statistical_outlier(
                nb_neighbors=min(20, len(p) - 1), std_ratio=cfg.outlier_std_ratio
            )
            p = p[np.asarray(keep, dtype=int)]
            if len(p) < cfg.min_points:
                raise pre.BadCloudError(
                    "too_few_points", f"{len(p)} points left after outlier removal"
                )
            dense = None
            if cfg.refine_points > self.n_points and len(p) > self.n_points:
                dense = pre.farthest_point_sample(p, min(cfg.refine_points, len(p)))
            return pre.farthest_point_sample(p, self.n_points), dense
        if cfg.method == "no_pre":
            p = pre.validate_cloud(points, cfg.min_points, cfg.max_extent, allow_non_finite=True)
            rng = np.random.default_rng(cfg.seed)
            if len(p) >= self.n_points:
                return p[rng.choice(len(p), self.n_points, replace=False)], None
            return p[np.resize(np.arange(len(p)), self.n_points)], None
        res = pre.preprocess_cloud(
            points,
            n_points=self.n_points,
            up=up if cfg.remove_support_plane else None,
            min_points=cfg.min_points,
            max_extent=cfg.max_extent,
            std_ratio=cfg.outlier_std_ratio,
        )
        return res.points, None

    def _looks(
        self, clouds: list[np.ndarray]
    ) -> tuple[list[Superquadric], list[Superquadric | None]]:
        """Network SQs of view-frame clouds (n, 3) and their second looks, from one batch: the
        second-look clouds are turned by ``second_look_deg`` about the viewing ray (the view
        frame's z axis) and their SQs turned back. None each when off or unused (no_post, or
        no hypotheses to screen)."""
        from rgbsq.fitting.hypotheses import turn_about

        cfg = self.config
        if not cfg.second_look_deg or cfg.method == "no_post" or not cfg.hypotheses:
            return self._network(clouds), [None] * len(clouds)  # nothing would screen it
        R_turn = turn_about(np.array([0.0, 0.0, 1.0]), np.radians(cfg.second_look_deg))
        out = self._network(list(clouds) + [c @ R_turn.T for c in clouds])
        back = [
            q.replace(rotation=R_turn.T @ q.rotation, translation=R_turn.T @ q.translation)
            for q in out[len(clouds) :]
        ]
        return out[: len(clouds)], back

    def _network(self, clouds: list[np.ndarray]) -> list[Superquadric]:
        import torch

        with torch.inference_mode():
            x = torch.as_tensor(np.stack(clouds), dtype=torch.float32)
            p = self._net(x)
        return [
            Superquadric(
                scales=p.scales[i].double().numpy(),
                shapes=p.shapes[i].double().numpy(),
                rotation=orthonormalize(p.rotation[i].double().numpy()),  # float32 -> exact
                translation=p.translation[i].double().numpy(),
            )
            for i in range(len(clouds))
        ]

    def _post(
        self,
        sq: Superquadric,
        cloud: np.ndarray,
        timings: dict[str, float],
        occluders: np.ndarray | None = None,
        second: Superquadric | None = None,
        floor: np.ndarray | None = None,
    ):
        """ICP, then the partial-aware 11-parameter refinement started from the ICP result
        (and from ``second``, the network's second look, when given: its own hypotheses join).
        floor: the floor plane (4,) in the cloud's frame, or None.

        The refinement is :func:`optim_fitter.fit_superquadric` with ``init`` (what
        :func:`refine.refine_superquadric` runs) called directly to cap the points used.
        """
        from rgbsq.fitting import refine
        from rgbsq.fitting.optim_fitter import fit_superquadric, partial_starts

        cfg = self.config
        size = float(np.ptp(cloud, axis=0).max())
        max_d = float(np.clip(0.25 * size, *cfg.icp_max_distance))
        t0 = time.perf_counter()
        try:
            icp = refine.icp_refine(
                sq,
                cloud,
                viewpoint=np.zeros(3),
                max_distance=max_d,
                n_samples=cfg.icp_samples,
                max_iterations=cfg.icp_iterations,
            )
            # point-to-plane ICP of a wrongly shaped SQ can slide along flat faces: keep the
            # network SQ when the correction is implausibly large
            turn = np.degrees(np.arccos(np.clip((np.trace(icp.T_delta[:3, :3]) - 1) / 2, -1, 1)))
            shift = np.linalg.norm(icp.superquadric.translation - sq.translation)
            if shift <= cfg.icp_max_shift * size and turn <= cfg.icp_max_turn_deg:
                sq = icp.superquadric
        except Exception:  # ICP failing on a degenerate view keeps the network SQ
            pass
        t1 = time.perf_counter()
        from rgbsq.fitting.hypotheses import network_hypotheses

        sq = fit_superquadric(
            cloud,
            init=sq,
            inits=(
                network_hypotheses(
                    sq,
                    extra=(() if second is None else tuple(network_hypotheses(second)))
                    + tuple(
                        partial_starts(
                            cloud,
                            shapes=sq.shapes,
                            all_depths=cfg.pca_all_depths,
                            all_shapes=cfg.pca_all_shapes,
                        )
                        if cfg.pca_starts
                        else ()
                    ),
                )
                if cfg.hypotheses
                else None
            ),
            max_nfev=cfg.refine_nfev,
            screen_points=cfg.screen_points,
            screen_iterations=cfg.screen_iterations,
            n_polish=cfg.n_polish,
            polish_iterations=cfg.polish_iterations,
            polish_rtol=cfg.polish_rtol,
            screen_grid=cfg.screen_grid,
            **self._objective_kwargs(occluders, floor),
        ).superquadric
        timings["icp"] = 1e3 * (t1 - t0)
        timings["refine"] = 1e3 * (time.perf_counter() - t1)
        return sq

    def _data_costs(
        self,
        cloud: np.ndarray,
        fit: Superquadric,
        other: Superquadric,
        occluders: np.ndarray | None,
        floor: np.ndarray | None,
    ) -> tuple[float, float]:
        """(fit's, other's) data cost on ``cloud`` (view frame)."""
        from rgbsq.fitting.optim_fitter import data_costs

        c = data_costs(cloud, [fit, other], **self._objective_kwargs(occluders, floor))
        return float(c[0]), float(c[1])

    def _objective_kwargs(self, occluders: np.ndarray | None, floor: np.ndarray | None) -> dict:
        """The keywords of the refinement that define its objective (not its search), for
        :func:`optim_fitter.fit_superquadric` and :func:`optim_fitter.data_costs` alike; the
        cloud is in the instance's view frame (camera at the origin)."""
        cfg = self.config
        return {
            "partial": True,
            "viewpoint": np.zeros(3),
            "prior_weight": cfg.refine_prior_weight,
            "fit_points": cfg.refine_points,
            "grid": cfg.refine_grid,
            "occluders": occluders,
            "floor": floor,
            "floor_weight": cfg.floor_weight,
            "seed": cfg.seed,
        }

    def _for_each(self, work, n: int) -> None:
        """Run ``work(k)`` for k < n, on ``refine_workers`` threads when there are several.

        The refinement is numpy on small arrays with the GIL released inside each operation;
        BLAS is held to one thread for the whole pool (threadpoolctl's limit is process-wide,
        so per-call limits entered and left by concurrent threads would race)."""
        workers = min(self.config.refine_workers, n)
        if workers <= 1:
            for k in range(n):
                work(k)
            return
        from concurrent.futures import ThreadPoolExecutor

        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"), ThreadPoolExecutor(workers) as pool:
            for future in [pool.submit(work, k) for k in range(n)]:
                future.result()

    def _reuse_matches(
        self,
        raw: list[tuple[np.ndarray, np.ndarray]],
        context: list[np.ndarray],
        timings: list[dict[str, float]],
    ) -> dict[int, Superquadric]:
        """{index into ``raw``: remembered SQ} of the instances whose fit still holds
        (:mod:`rgbsq.fitting.reuse`); empty without ``config.reuse``. Instances seen from
        different viewpoints in one request are all fitted (and the memory cleared)."""
        memory = self._memory
        if memory is None or not raw:
            return {}
        viewpoints = np.array([vp for _, vp in raw])
        if np.ptp(viewpoints, axis=0).max() > 1e-3:
            memory.clear()
            return {}
        memory.begin([c for c, _ in raw] + list(context), viewpoints[0])
        found = {}
        for k, (cloud, _) in enumerate(raw):
            t0 = time.perf_counter()
            sq = memory.match(cloud)
            timings[k]["reuse_check"] = 1e3 * (time.perf_counter() - t0)
            if sq is not None:
                found[k] = sq
        return found

    def fit_instances(
        self,
        instances: Sequence[tuple[int, npt.ArrayLike, npt.ArrayLike | None]],
        context: Sequence[npt.ArrayLike] = (),
        floor: npt.ArrayLike | None = None,
        score: Mapping[int, Superquadric] | None = None,
    ) -> list[InstanceFit]:
        """Fit every ``(instance_id, points (N, 3) [m], viewpoint (3,) or None)``; input order.

        context: clouds (M, 3) [m] of further objects seen by the same camera (input frame) that
        are not fitted; like the other instances they only mark occluded SQ samples.
        floor: the plane the objects rest on, ``[nx, ny, nz, d]`` (4,) in the input frame (a
        point p lies n·p + d above it, n pointing into the bin; any scale): no SQ is fitted
        through it (the refinement's floor term, ``config.floor_weight``). None: no floor.
        score: {instance_id: SQ (input frame)}, e.g. the true SQs of an evaluation: each such
        instance's fit (not a reused one) gets ``data_costs``, its own and that SQ's, under the
        full method's refinement objective (whatever ``config.method``), so an evaluation can
        tell a search that missed a better minimum from an objective that prefers the fit.
        Raises :class:`InvalidInputError` for a malformed plane, before any fitting.
        """
        from rgbsq.fitting.optim_fitter import floor_plane
        from rgbsq.fitting.preprocess import BadCloudError

        cfg = self.config
        floor_in = None if floor is None else floor_plane(floor)
        results: dict[int, InstanceFit] = {}
        ready = []  # (position, id, cloud in view frame, T_frame_view, n_raw, timings)
        raw: list[tuple[np.ndarray, np.ndarray]] = []  # per ready: valid cloud, viewpoint
        dense: dict[int, np.ndarray | None] = {}  # denser refinement clouds (refine_points)
        for pos, (iid, pts, vp) in enumerate(instances):
            timings: dict[str, float] = {}
            t0 = time.perf_counter()
            arr = np.asarray(pts, dtype=float)
            n_raw = len(arr) if arr.ndim == 2 else 0
            try:
                from rgbsq.fitting.preprocess import validate_cloud

                valid = validate_cloud(arr, cfg.min_points, cfg.max_extent, allow_non_finite=True)
                viewpoint = np.zeros(3) if vp is None else np.asarray(vp, dtype=float)
                if viewpoint.shape != (3,) or not np.all(np.isfinite(viewpoint)):
                    raise BadCloudError("bad_shape", f"viewpoint must be (3,) finite, got {vp!r}")
                T_fv = view_frame(valid, viewpoint)
                local = (valid - T_fv[:3, 3]) @ T_fv[:3, :3]
                up = -np.array([0.0, 0.0, 1.0])  # against the viewing direction
                if cfg.method == "optim_only":
                    cloud = local
                else:
                    cloud, dense[pos] = self._prepare(local, up)
            except BadCloudError as exc:
                results[pos] = InstanceFit(int(iid), None, 0.0, n_raw, str(exc), timings)
                continue
            timings["preprocess"] = 1e3 * (time.perf_counter() - t0)
            ready.append((pos, int(iid), cloud, T_fv, n_raw, timings))
            raw.append((valid, viewpoint))
        # every instance's cloud in the input frame (occluders of the others)
        scene_pts = [r[2] @ r[3][:3, :3].T + r[3][:3, 3] for r in ready]
        extra = [np.asarray(c, dtype=float).reshape(-1, 3) for c in context]
        reused = self._reuse_matches(raw, extra, [r[5] for r in ready])
        to_fit = [k for k in range(len(ready)) if k not in reused]
        sqs: dict[int, Superquadric] = {}
        seconds: dict[int, Superquadric | None] = {}
        if to_fit and self._net is not None:
            t0 = time.perf_counter()
            try:
                first, second = self._looks([ready[k][2] for k in to_fit])
                sqs = dict(zip(to_fit, first, strict=True))
                seconds = dict(zip(to_fit, second, strict=True))
            except Exception as exc:  # every instance of the batch gets the error
                for k in to_fit:
                    pos, iid, _, _, n_raw, timings = ready[k]
                    results[pos] = InstanceFit(
                        iid, None, 0.0, n_raw, f"network_failed: {exc}", timings
                    )
                to_fit = []
            per = 1e3 * (time.perf_counter() - t0) / max(len(to_fit), 1)
            for k in to_fit:
                ready[k][5]["network"] = per

        def fit_one(k: int) -> None:
            pos, iid, cloud, T_fv, n_raw, timings = ready[k]
            if pos in results:  # the network failed on it
                return
            if k in reused:
                sq = reused[k]
                d = np.abs(sq.radial_distance(scene_pts[k]))
                quality = float(np.mean(np.exp(-d / QUALITY_SCALE_M)))
                results[pos] = InstanceFit(iid, sq, quality, n_raw, None, timings, reused=True)
                return
            occ = None
            if cfg.use_occluders and len(ready) + len(extra) > 1:
                others = np.concatenate([c for j, c in enumerate(scene_pts) if j != k] + extra)
                occ = (others - T_fv[:3, 3]) @ T_fv[:3, :3]
            floor_v = None  # the floor plane in the instance's view frame
            if floor_in is not None and cfg.floor_weight > 0:
                n_in, d_in = floor_in
                floor_v = np.r_[T_fv[:3, :3].T @ n_in, n_in @ T_fv[:3, 3] + d_in]
            try:
                if cfg.method == "optim_only":
                    from rgbsq.fitting.optim_fitter import fit_superquadric

                    t0 = time.perf_counter()
                    sq = fit_superquadric(
                        cloud,
                        partial=True,
                        viewpoint=np.zeros(3),
                        max_nfev=cfg.optim_nfev,
                        occluders=occ,
                        floor=floor_v,
                        floor_weight=cfg.floor_weight,
                    ).superquadric
                    timings["optim"] = 1e3 * (time.perf_counter() - t0)
                else:
                    sq = sqs[k]
                    if cfg.method != "no_post":
                        d = dense.get(pos)
                        sq = self._post(
                            sq, cloud if d is None else d, timings, occ, seconds[k], floor_v
                        )
                d = np.abs(sq.radial_distance(cloud))
                quality = float(np.mean(np.exp(-d / QUALITY_SCALE_M)))
                costs = None
                if score is not None and iid in score:
                    t0 = time.perf_counter()
                    d = dense.get(pos)
                    costs = self._data_costs(
                        cloud if d is None else d,
                        sq,
                        score[iid].transformed(np.linalg.inv(T_fv)),
                        occ,
                        floor_v,
                    )
                    timings["score"] = 1e3 * (time.perf_counter() - t0)
                results[pos] = InstanceFit(
                    iid, sq.transformed(T_fv), quality, n_raw, None, timings, data_costs=costs
                )
            except Exception as exc:  # reported per instance, the scene goes on
                results[pos] = InstanceFit(iid, None, 0.0, n_raw, f"fit_failed: {exc}", timings)

        self._for_each(fit_one, len(ready))
        if self._memory is not None:
            self._memory.remember([results[r[0]].superquadric for r in ready])
        return [results[i] for i in range(len(instances))]
