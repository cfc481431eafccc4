"""The grasp planner facade: sample → quality gate → rank → cloud check → collision → IK, lazily.

:class:`GraspPlanner` samples SQ grasps (:mod:`rgbsq.grasping.sampling`), drops candidates in
badly fitted regions (:mod:`rgbsq.grasping.quality_gate`), orders the rest (top-down, then
centre-of-mass distance, :mod:`rgbsq.grasping.ranking`) and checks them in that order in chunks
against the observed cloud (:mod:`rgbsq.grasping.cloud_check`), the planning scene (bin, every
object's SQ and observed cloud) and the UR5e IK until ``max_ranked`` valid grasps are found and
no unchecked candidate can still tie with the best one, or none can still enter the first
``max_ranked`` of the ranking (``exhaustive=True`` checks all). The best grasp and every grasp
tied with it are always those ``exhaustive=True`` gives; so is the whole list when that first
tie group holds ``max_ranked`` valid grasps, otherwise the alternatives after it come from the
candidates checked. Each
rejected candidate counts once, under the first test it fails (order of
:data:`rgbsq.grasping.types.REJECTION_REASONS`). With ``cloud_fallback`` (on by default),
objects that keep no SQ grasp once every SQ candidate was checked and whose SQ is a plate on
the floor (:func:`rgbsq.grasping.cloud_grasps.wants_cloud_grasps`) get straight-down grasps
read off their measured cloud (:mod:`rgbsq.grasping.cloud_grasps`), checked the same way (no
quality gate) and ranked after the SQ grasps.

Baselines (:mod:`rgbsq.grasping.baselines`) reuse the same pipeline with their own candidates.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence

import numpy as np

from rgbsq.errors import InvalidInputError
from rgbsq.grasping.cloud_box import below_box_top, boxed_objects
from rgbsq.grasping.cloud_check import check_grasps
from rgbsq.grasping.cloud_grasps import cloud_grasps, wants_cloud_grasps
from rgbsq.grasping.config import GraspPlannerConfig
from rgbsq.grasping.planning_scene import CollisionReport, PlanningScene
from rgbsq.grasping.quality_gate import RegionQuality, gate, unexplained_share
from rgbsq.grasping.ranking import places_in_group, rank
from rgbsq.grasping.reachability import check_reach
from rgbsq.grasping.sampling import CandidateSet, sample_sq_grasps
from rgbsq.grasping.types import (
    REJECTION_REASONS,
    BinGeometry,
    GraspCandidate,
    PlanResult,
    SceneObject,
    SurfaceQuality,
)
from rgbsq.grasping.unsegmented import finite_points, unsegmented_owners
from rgbsq.robot.gripper import T_TOOL0_TCP
from rgbsq.sq import Superquadric

_CHUNK = 48


def as_scene_objects(scene: Sequence[SceneObject | tuple]) -> list[SceneObject]:
    """Accept SceneObject or (instance_id, sq, cloud[, quality]) tuples; ids must be unique."""
    objs = [o if isinstance(o, SceneObject) else SceneObject(*o) for o in scene]
    ids = [o.instance_id for o in objs]
    if len(set(ids)) != len(ids):
        raise InvalidInputError(f"instance ids must be unique, got {ids}")
    return objs


def contact_misalignment_deg(cands: CandidateSet, sqs: dict[int, Superquadric]) -> np.ndarray:
    """(K,) [deg] per candidate: the larger angle between the closing axis (TCP x) and the SQ's
    surface normal at either contact (0 for a grasp square to the surface at both pads)."""
    out = np.zeros(len(cands))
    x = cands.T_world_tcp[:, :3, 0]
    for inst in np.unique(cands.instance_id):
        sel = np.nonzero(cands.instance_id == inst)[0]
        sq = sqs.get(int(inst))
        if sq is None or len(sel) == 0:
            continue
        n = sq.normals(cands.contacts[sel].reshape(-1, 3)).reshape(-1, 2, 3)
        cos = np.abs(np.einsum("kij,kj->ki", n, x[sel])).min(axis=1)
        out[sel] = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    return out


def owners_of_unsegmented(
    points: np.ndarray, objects: Sequence[SceneObject], cfg: GraspPlannerConfig
) -> np.ndarray:
    """(N,) index into ``objects`` of the object each unsegmented point (N, 3) world [m]
    belongs to, -1 for none (:func:`rgbsq.grasping.unsegmented.unsegmented_owners` with the
    config's voxel size, attach distance and over margin)."""
    return unsegmented_owners(
        points,
        [o.sq for o in objects],
        cfg.voxel_size,
        cfg.unsegmented_attach,
        cfg.unsegmented_over_margin,
    )


#: planning-scene name of the bin content in no instance (see :func:`build_scene`)
UNSEGMENTED = "unsegmented/cloud"


def build_scene(
    objects: Sequence[SceneObject],
    bin_geometry: BinGeometry | None,
    cfg: GraspPlannerConfig,
    use_sq: bool = True,
    unsegmented: np.ndarray | None = None,
) -> PlanningScene:
    """Planning scene of the bin (floor, walls), each SQ (``obj/<id>/sq``) and cloud
    (``obj/<id>/cloud``, only the voxels not covered by the SQ when ``use_sq``), and the
    unsegmented points (N, 3) world [m], the bin content the masks left out
    (:mod:`rgbsq.perception.unsegmented`). Those that belong to a fitted object
    (:func:`rgbsq.grasping.unsegmented.unsegmented_owners`: its fringe, or a piece standing
    on it) join it as ``obj/<id>/unsegmented`` (the target's may touch the fingers, as its
    cloud may); the rest are :data:`UNSEGMENTED`. The ACM is empty: the target's parts are
    allowed to touch the fingers per query (``touch``)."""
    scene = PlanningScene(
        cfg.gripper, standoff=cfg.standoff, lift=cfg.lift, lift_samples=cfg.lift_samples
    )
    if bin_geometry is not None:
        for name, size, T in bin_geometry.boxes():
            scene.add_box(name, size, T)
    for o in objects:
        if use_sq:
            scene.add_superquadric(f"obj/{o.instance_id}/sq", o.sq, cfg.sq_mesh_resolution)
        scene.add_cloud(
            f"obj/{o.instance_id}/cloud", o.cloud, cfg.voxel_size, o.sq if use_sq else None
        )
    if unsegmented is not None and len(unsegmented):
        loose = np.asarray(unsegmented, dtype=float).reshape(-1, 3)
        owner = owners_of_unsegmented(loose, objects, cfg)
        for k, o in enumerate(objects):
            scene.add_cloud(
                f"obj/{o.instance_id}/unsegmented",
                loose[owner == k],
                cfg.voxel_size,
                o.sq if use_sq else None,
            )
        scene.add_cloud(UNSEGMENTED, loose[owner < 0], cfg.voxel_size)
    return scene


def _top_settled(
    top_down: np.ndarray,
    place: np.ndarray,
    found: np.ndarray,
    unchecked: np.ndarray,
    limit: int,
    tol: float,
) -> bool:
    """Whether the first ``limit`` grasps of the final ranking are known already, whichever
    ``unchecked`` candidates turn out valid. ``found``: indices of the valid candidates so
    far; ``top_down``, ``place`` (:func:`rgbsq.grasping.ranking.places_in_group`): (N,) over all.

    The first tie group of the final ranking starts at the best valid score, somewhere
    between the best found one ``b`` and the best unchecked one ``b_up``. The ``limit`` found
    grasps with the lowest places among those scoring at least ``b_up - tol`` are in that
    group in every case; they are the first ``limit`` when nothing else that can join the
    group (score at least ``b - tol``, found or unchecked) has a lower place."""
    b = float(top_down[found].max())
    b_up = max(b, float(top_down[unchecked].max())) if len(unchecked) else b
    sure = found[top_down[found] >= b_up - tol]
    if len(sure) < limit:
        return False
    last = np.partition(place[sure], limit - 1)[limit - 1]
    rest = np.concatenate([np.setdiff1d(found, sure), unchecked])
    rivals = rest[top_down[rest] >= b - tol]
    return not len(rivals) or int(place[rivals].min()) > last


def collision_reason(report: CollisionReport, instance_id: int) -> str | None:
    """The rejection reason of a collision report (bin first, then other objects, then
    unsegmented bin content, then the target)."""
    if not report.in_collision:
        return None
    names = [b for _, b in report.contacts]
    if any(n.startswith("bin/") for n in names):
        return "collision_bin"
    if any(n.startswith("obj/") and not n.startswith(f"obj/{instance_id}/") for n in names):
        return "collision_object"
    if UNSEGMENTED in names:
        return "collision_unsegmented"
    return "collision_target"


class GraspPlanner:
    """SQ-guided grasp planner (RGB-SQ Grasp §III-D with hidden-superquadric sampling)."""

    name = "sq"
    uses_sq_obstacles = True
    offers_cloud_fallback = True  # the baselines' own candidates come from the cloud
    ranks_square_first = True  # config.square_tol_deg's tier; the baselines rank as they were

    def __init__(
        self, config: GraspPlannerConfig | None = None, T_tool0_tcp: np.ndarray = T_TOOL0_TCP
    ) -> None:
        self.config = config or GraspPlannerConfig()
        self.T_tool0_tcp = np.asarray(T_tool0_tcp, dtype=float)

    # candidates and their quality; baselines override this
    def generate(
        self, objects: Sequence[SceneObject], bin_geometry: BinGeometry | None
    ) -> CandidateSet:
        return CandidateSet.concatenate(
            [sample_sq_grasps(o.sq, o.instance_id, self.config, bin_geometry) for o in objects]
        )

    def generate_on_boxes(
        self, boxed: Sequence[SceneObject], bin_geometry: BinGeometry | None
    ) -> CandidateSet:
        """Candidates on cloud boxes (:func:`boxed_objects`), none with its grasp line near
        the top of a tall box (:func:`below_box_top`)."""
        cfg = self.config
        return CandidateSet.concatenate(
            [
                below_box_top(sample_sq_grasps(o.sq, o.instance_id, cfg, bin_geometry), o.sq, cfg)
                for o in boxed
            ]
        )

    def quality(
        self, objects: Sequence[SceneObject], cands: CandidateSet
    ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(passes (K,), quality (K,), notes) of the SQ quality gate."""
        passes = np.ones(len(cands), dtype=bool)
        qual = np.full(len(cands), np.nan)
        notes = []
        for o in objects:
            sel = cands.instance_id == o.instance_id
            if o.quality is None:
                notes.append(f"object {o.instance_id}: no quality given, quality gate skipped")
                continue
            rq = RegionQuality.build(o.quality, self.config.region_size)
            passes[sel], qual[sel] = gate(rq, cands.contacts[sel], self.config.sigma)
        return passes, qual, notes

    def plan(
        self,
        scene: Sequence[
            SceneObject
            | tuple[int, object, np.ndarray]
            | tuple[int, object, np.ndarray, SurfaceQuality | None]
        ],
        T_world_base: np.ndarray | None,
        bin_geometry: BinGeometry | None,
        q_seed: np.ndarray | None = None,
        targets: Iterable[int] | None = None,
        unsegmented: np.ndarray | None = None,
    ) -> PlanResult:
        """Plan grasps for the objects of ``scene`` (all, or those in ``targets``).

        scene: SceneObject or (instance_id, Superquadric in world, cloud (N, 3) world, quality).
        T_world_base: (4, 4) robot base pose; None skips reachability (joints stay None).
        bin_geometry: the bin, or None (no bin obstacles).
        q_seed: (6,) joints the IK solutions should stay close to (default: UR5e home).
        unsegmented: (N, 3) world [m]: bin content in no instance, an obstacle (see
            :func:`build_scene`); None or empty: none.
        """
        cfg = self.config
        timings: dict[str, float] = {}
        t_all = time.perf_counter()
        objects = as_scene_objects(scene)
        wanted = None if targets is None else {int(t) for t in targets}
        target_objs = [o for o in objects if wanted is None or o.instance_id in wanted]
        if bin_geometry is not None and not isinstance(bin_geometry, BinGeometry):
            raise InvalidInputError(
                f"bin_geometry must be a BinGeometry or None, got {type(bin_geometry).__name__}"
            )
        if T_world_base is not None:
            if not isinstance(T_world_base, (np.ndarray, list, tuple)):
                raise InvalidInputError(
                    f"T_world_base must be a (4, 4) array, got {type(T_world_base).__name__}"
                )
            T_world_base = np.asarray(T_world_base, dtype=float)
            if T_world_base.shape != (4, 4):
                raise InvalidInputError(f"T_world_base must be (4, 4), got {T_world_base.shape}")

        t = time.perf_counter()
        if unsegmented is not None:
            unsegmented = finite_points(unsegmented)
        pscene = build_scene(
            objects, bin_geometry, cfg, use_sq=self.uses_sq_obstacles, unsegmented=unsegmented
        )
        timings["scene"] = 1e3 * (time.perf_counter() - t)

        t = time.perf_counter()
        undescribed = self._undescribed(target_objs)
        cands = self.generate(
            [o for o in target_objs if o.instance_id not in undescribed], bin_geometry
        )
        timings["sampling"] = 1e3 * (time.perf_counter() - t)
        rejections = dict.fromkeys(REJECTION_REASONS, 0)
        for k, v in cands.rejected.items():
            rejections[k] += v
        n_sampled = len(cands) + sum(cands.rejected.values())

        t = time.perf_counter()
        passes, qual, notes = self.quality(target_objs, cands)
        notes += [
            f"object {i}: its SQ leaves {share:.0%} of its cloud outside: no SQ grasps"
            for i, share in sorted(undescribed.items())
        ]
        rejections["low_quality"] += int(np.count_nonzero(~passes))
        timings["quality"] = 1e3 * (time.perf_counter() - t)
        keep = np.nonzero(passes)[0]

        t = time.perf_counter()
        # inside a tie group, grasps that open the fingers fully (width within opening_margin
        # of the stroke) or close turned off the faces come last (_tier, rgbsq.grasping.ranking);
        # a sampler that knows how far its lines turn (the baselines') says so itself
        turn = (
            cands.turn_deg
            if cands.turn_deg is not None
            else contact_misalignment_deg(cands, {o.instance_id: o.sq for o in target_objs})
        )
        tier = self._tier(cands.width, turn)
        order = keep[
            rank(
                cands.top_down[keep],
                cands.com_distance[keep],
                cfg.top_down_tol,
                tier[keep],
                turn[keep],
                cfg.com_resolution,
            )
        ]
        place = np.zeros(len(cands), dtype=int)
        place[keep] = places_in_group(
            cands.top_down[keep],
            cands.com_distance[keep],
            tier[keep],
            turn[keep],
            cfg.com_resolution,
        )
        timings["ranking"] = 1e3 * (time.perf_counter() - t)

        clouds = {o.instance_id: o.cloud for o in objects}
        opening = np.array(cands.opening, dtype=float)  # widened by the cloud check
        if cfg.cloud_check:
            notes += [
                f"object {o.instance_id}: empty cloud, cloud check skipped"
                for o in target_objs
                if len(o.cloud) == 0
            ]
        stage_s = dict.fromkeys(("cloud_check", "collision", "ik"), 0.0)
        valid, n_checked = self._check(
            cands, order, opening, clouds, pscene, T_world_base, q_seed, rejections, stage_s, place
        )
        n_eval = sum(cands.rejected.values()) + int(np.count_nonzero(~passes)) + n_checked

        fb_cands, fb_valid, fb_opening = CandidateSet.empty(), [], np.zeros(0)
        served = {int(cands.instance_id[i]) for i, _, _ in valid}
        if cfg.cloud_fallback and self.offers_cloud_fallback and len(valid) < cfg.max_ranked:
            # every SQ candidate was checked (no early stop) and these objects kept none
            unserved = [
                o
                for o in target_objs
                if o.instance_id not in served
                and wants_cloud_grasps(
                    o.sq, o.cloud, bin_geometry, cfg.cloud_fallback_max_top, cfg.sq_mesh_resolution
                )
            ]
        else:
            unserved = []
        checks = (clouds, pscene, T_world_base, q_seed, rejections, stage_s)
        if unserved:
            t = time.perf_counter()
            fb_cands = CandidateSet.concatenate(
                [cloud_grasps(o.cloud, o.instance_id, cfg, bin_geometry) for o in unserved]
            )
            timings["cloud_grasps"] = 1e3 * (time.perf_counter() - t)
            n_sampled += len(fb_cands) + sum(fb_cands.rejected.values())
            fb_turn = np.zeros(len(fb_cands)) if fb_cands.turn_deg is None else fb_cands.turn_deg
            fb_valid, fb_opening, fb_evaluated = self._check_fallback(
                fb_cands, fb_turn, np.zeros(len(fb_cands)), checks, cfg.max_ranked - len(valid)
            )
            n_eval += fb_evaluated
        box_cands, box_valid, box_opening = CandidateSet.empty(), [], np.zeros(0)
        served |= {int(fb_cands.instance_id[i]) for i, _, _ in fb_valid}
        room = cfg.max_ranked - len(valid) - len(fb_valid)
        unserved_targets = {o.instance_id for o in target_objs} - served
        if cfg.box_fallback and self.offers_cloud_fallback and room > 0 and unserved_targets:
            t = time.perf_counter()
            boxed = boxed_objects(objects, bin_geometry, only=unserved_targets)
            box_cands = self.generate_on_boxes(boxed, bin_geometry)
            box_turn = contact_misalignment_deg(box_cands, {o.instance_id: o.sq for o in boxed})
            timings["box_grasps"] = 1e3 * (time.perf_counter() - t)
            n_sampled += len(box_cands) + sum(box_cands.rejected.values())
            box_valid, box_opening, box_evaluated = self._check_fallback(
                box_cands, box_turn, box_turn, checks, room
            )
            n_eval += box_evaluated
        for stage, seconds in stage_s.items():
            timings[stage] = 1e3 * seconds
        if T_world_base is None:
            notes.append("no T_world_base: reachability not checked")

        t = time.perf_counter()
        vidx = np.array([i for i, _, _ in valid], dtype=int)
        final = rank(
            cands.top_down[vidx],
            cands.com_distance[vidx],
            cfg.top_down_tol,
            tier[vidx],
            turn[vidx],
            cfg.com_resolution,
        )[: cfg.max_ranked]
        ranked = tuple(self._candidate(cands, valid[j], qual, opening) for j in final)
        nan = np.full(len(fb_cands), np.nan)
        ranked += tuple(
            self._candidate(fb_cands, entry, nan, fb_opening, source="cloud")
            for entry in fb_valid[: cfg.max_ranked - len(ranked)]
        )
        nan = np.full(len(box_cands), np.nan)
        ranked += tuple(
            self._candidate(box_cands, entry, nan, box_opening, source="box")
            for entry in box_valid[: cfg.max_ranked - len(ranked)]
        )
        timings["ranking"] += 1e3 * (time.perf_counter() - t)
        timings["total"] = 1e3 * (time.perf_counter() - t_all)
        return PlanResult(
            best=ranked[0] if ranked else None,
            ranked=ranked,
            rejections=rejections,
            n_candidates=n_sampled,
            n_evaluated=n_eval,
            timings_ms=timings,
            notes=tuple(notes),
        )

    def _undescribed(self, objects: Sequence[SceneObject]) -> dict[int, float]:
        """Instance id -> unexplained share of the objects whose SQ leaves more than
        ``unexplained_share`` of their cloud outside (:func:`unexplained_share`): they get
        no SQ grasps, only the fallbacks'. Only with the box fallback, which serves them;
        the baselines plan on their own shapes."""
        cfg = self.config
        if not (self.offers_cloud_fallback and cfg.box_fallback) or cfg.unexplained_share >= 1:
            return {}
        shares = {
            o.instance_id: unexplained_share(o.sq, o.cloud, cfg.unexplained_distance)
            for o in objects
        }
        return {i: v for i, v in shares.items() if v > cfg.unexplained_share}

    def _tier(self, width: np.ndarray, turn_deg: np.ndarray) -> np.ndarray:
        """(K,) int ranking tier inside a top-down tie group, lower first: +1 when the
        fingers open fully (width + opening_margin > stroke, widths (K,) [m]), +1 when the
        closing axis turns more than ``square_tol_deg`` off the faces (``turn_deg`` (K,))."""
        cfg = self.config
        tier = (np.asarray(width) + cfg.opening_margin > cfg.gripper.stroke).astype(int)
        if self.ranks_square_first and cfg.square_tol_deg > 0.0:
            tier += (np.asarray(turn_deg) > cfg.square_tol_deg).astype(int)
        return tier

    def _check_fallback(
        self,
        cands: CandidateSet,
        tier_turn_deg: np.ndarray,
        tie_turn_deg: np.ndarray,
        checks: tuple,
        limit: int,
    ) -> tuple[list[tuple[int, np.ndarray | None, bool]], np.ndarray, int]:
        """Rank a fallback's candidates (``_tier`` from ``tier_turn_deg`` (K,), ties broken by
        ``tie_turn_deg`` (K,)) and check them as the SQ candidates are (:meth:`_check`, up to
        ``limit`` valid). checks: (clouds, planning scene, T_world_base, q_seed, rejections,
        stage seconds), counted into. Returns (valid entries, openings (K,) [m] widened by the
        cloud check, candidates evaluated: the sampler's rejections and those checked)."""
        cfg = self.config
        clouds, pscene, T_world_base, q_seed, rejections, stage_s = checks
        for k, v in cands.rejected.items():
            rejections[k] += v
        order = rank(
            cands.top_down,
            cands.com_distance,
            cfg.top_down_tol,
            self._tier(cands.width, tier_turn_deg),
            tie_turn_deg,
            cfg.com_resolution,
        )
        opening = np.array(cands.opening, dtype=float)
        valid, checked = self._check(
            cands,
            order,
            opening,
            clouds,
            pscene,
            T_world_base,
            q_seed,
            rejections,
            stage_s,
            limit=limit,
        )
        return valid, opening, sum(cands.rejected.values()) + checked

    def _check(
        self,
        cands: CandidateSet,
        order: np.ndarray,
        opening: np.ndarray,
        clouds: dict[int, np.ndarray],
        pscene: PlanningScene,
        T_world_base: np.ndarray | None,
        q_seed: np.ndarray | None,
        rejections: dict[str, int],
        stage_s: dict[str, float],
        place: np.ndarray | None = None,
        limit: int | None = None,
    ) -> tuple[list[tuple[int, np.ndarray | None, bool]], int]:
        """Check ``cands`` in ``order`` (chunks): cloud check (widens ``opening`` in place),
        planning scene, reachability; ([(index, q (3, 6) or None, flipped)], candidates
        checked). Counts rejections and adds each stage's seconds to ``stage_s``.

        Unless ``exhaustive``, stops once ``limit`` (default ``max_ranked``) are valid and
        either no unchecked candidate can tie with the best top-down score, or (given each
        candidate's ``place`` in its tie group, :func:`rgbsq.grasping.ranking.places_in_group`)
        the first ``limit`` of the final ranking can no longer change (:func:`_top_settled`)."""
        cfg = self.config
        limit = cfg.max_ranked if limit is None else limit
        suffix_max = (
            np.maximum.accumulate(cands.top_down[order][::-1])[::-1] if len(order) else order
        )
        valid: list[tuple[int, np.ndarray | None, bool]] = []
        n_checked, pos = 0, 0
        while pos < len(order):
            chunk = order[pos : pos + _CHUNK]
            pos += len(chunk)
            if cfg.cloud_check:
                t = time.perf_counter()
                agree = np.zeros(len(chunk), dtype=bool)
                for inst in np.unique(cands.instance_id[chunk]):
                    mine = cands.instance_id[chunk] == inst
                    sel = chunk[mine]
                    opening[sel], agree[mine] = check_grasps(
                        cands.T_world_tcp[sel], cands.opening[sel], clouds[int(inst)], cfg
                    )
                rejections["cloud_mismatch"] += int(np.count_nonzero(~agree))
                n_checked += int(np.count_nonzero(~agree))
                chunk = chunk[agree]
                stage_s["cloud_check"] += time.perf_counter() - t
            t = time.perf_counter()
            prefixes = [f"obj/{i}/" for i in cands.instance_id[chunk]]
            reports = pscene.check_batch(
                cands.T_world_tcp[chunk],
                opening[chunk],
                width=cands.width[chunk],
                touch=prefixes,
                attached=prefixes,
                first_contact=True,
            )
            free = np.zeros(len(chunk), dtype=bool)
            for j, rep in enumerate(reports):
                reason = collision_reason(rep, int(cands.instance_id[chunk[j]]))
                if reason is None:
                    free[j] = True
                else:
                    rejections[reason] += 1
            stage_s["collision"] += time.perf_counter() - t
            t = time.perf_counter()
            idx = chunk[free]
            if T_world_base is not None and len(idx):
                reach = check_reach(
                    cands.T_world_tcp[idx],
                    cands.T_world_tcp[idx, :3, 2],
                    T_world_base,
                    cfg.standoff,
                    cfg.lift,
                    cfg.branch_tol_rad,
                    q_seed,
                    self.T_tool0_tcp,
                )
                rejections["unreachable"] += int(np.count_nonzero(~reach.ok))
                valid += [
                    (int(i), reach.q[j], bool(reach.flipped[j]))
                    for j, i in enumerate(idx)
                    if reach.ok[j]
                ]
            else:
                valid += [(int(i), None, False) for i in idx]
            stage_s["ik"] += time.perf_counter() - t
            n_checked += len(chunk)
            if not cfg.exhaustive and len(valid) >= limit and pos < len(order):
                found = np.array([i for i, _, _ in valid])
                best_score = float(cands.top_down[found].max())
                if suffix_max[pos] < best_score - cfg.top_down_tol:
                    break
                unchecked = order[pos:]
                if place is not None and _top_settled(
                    cands.top_down, place, found, unchecked, limit, cfg.top_down_tol
                ):
                    break
        return valid, n_checked

    def _candidate(
        self,
        cands: CandidateSet,
        entry: tuple[int, np.ndarray | None, bool],
        qual: np.ndarray,
        opening: np.ndarray,
        source: str | None = None,
    ) -> GraspCandidate:
        i, q, flipped = entry
        T = cands.T_world_tcp[i].copy()
        if flipped:
            T[:3, :2] *= -1.0  # same grasp turned by pi about the approach
        return GraspCandidate(
            T_world_tcp=T,
            width=float(cands.width[i]),
            opening=float(opening[i]),
            approach=T[:3, 2].copy(),
            instance_id=int(cands.instance_id[i]),
            top_down=float(cands.top_down[i]),
            com_distance=float(cands.com_distance[i]),
            quality=float(qual[i]),
            q_pregrasp=None if q is None else q[0].copy(),
            q_grasp=None if q is None else q[1].copy(),
            q_lift=None if q is None else q[2].copy(),
            source=self.name if source is None else source,
        )
