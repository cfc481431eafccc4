"""Scene sources for the dataset writer: one function per source, ``(job, cfg, ids) -> arrays``.

``synth_shard`` renders pure-SQ scenes (:mod:`rgbsq.fitting.dataset_synth`). A shard first fills
``isolated_fraction`` of its pairs from single-object scenes, then the rest from cluttered
scenes of ``clutter_objects`` objects; each scene is seen from ``n_views`` cameras.
"""

from __future__ import annotations

import numpy as np

from rgbsq.errors import MissingResourceError


def _empty_lists() -> dict[str, list]:
    from rgbsq.fitting.dataset import ARRAY_KEYS

    return {k: [] for k in ARRAY_KEYS}


def _finish(rows: dict[str, list], n: int) -> dict[str, np.ndarray]:
    dtypes = {
        "points": np.float32,
        "scales": np.float32,
        "shapes": np.float32,
        "rotation": np.float32,
        "translation": np.float32,
        "object_id": np.int32,
        "n_raw": np.int32,
        "clutter": bool,
        "scene": np.int32,
        "view": np.int8,
        "floor": np.float32,
    }
    return {k: np.asarray(v[:n], dtype=dtypes[k]) for k, v in rows.items()}


def floor_in_camera(T_world_camera: np.ndarray, floor_z: float) -> np.ndarray:
    """The horizontal plane world z = ``floor_z`` [m] in the camera frame, ``[n, d]`` (4,): a
    camera-frame point p lies ``n · p + d`` above it (n: world +z seen from the camera)."""
    T = np.asarray(T_world_camera, dtype=float)
    return np.r_[T[2, :3], T[2, 3] - floor_z]


def synth_shard(job, cfg, ids: list[int]) -> dict[str, np.ndarray]:
    """Pairs for one shard from pure-SQ ray-cast scenes (deterministic in ``job.seed``)."""
    from rgbsq.fitting import dataset_synth as ds
    from rgbsq.fitting.dataset import fps_fixed

    rng = np.random.default_rng(job.seed)
    catalogue = ds.make_catalogue(cfg.n_catalogue, seed=cfg.seed + 1234)
    id_arr = np.asarray(ids)
    rows = _empty_lists()
    n_iso = round(cfg.isolated_fraction * job.n_pairs)
    scene_i = 0
    while len(rows["points"]) < job.n_pairs:
        clutter = len(rows["points"]) >= n_iso
        n_obj = (
            int(rng.integers(cfg.clutter_objects[0], cfg.clutter_objects[1] + 1)) if clutter else 1
        )
        objects = ds.random_scene(rng, catalogue, id_arr, n_obj, cfg.placement)
        for v, T_wc in enumerate(ds.view_poses(rng, cfg.n_views)):
            clouds = ds.render_partial_clouds(objects, T_wc, cfg.min_points)
            T_cw = np.linalg.inv(T_wc)
            floor = floor_in_camera(T_wc, 0.0)
            for k, pts in clouds.items():
                obj = objects[k]
                T_cs = T_cw @ obj.T_world_sq
                rows["points"].append(fps_fixed(pts, cfg.n_points, rng))
                rows["scales"].append(obj.scales)
                rows["shapes"].append(obj.shapes)
                rows["rotation"].append(T_cs[:3, :3])
                rows["translation"].append(T_cs[:3, 3])
                rows["object_id"].append(obj.object_id)
                rows["n_raw"].append(len(pts))
                rows["clutter"].append(clutter)
                rows["scene"].append(scene_i)
                rows["view"].append(v)
                rows["floor"].append(floor)
        scene_i += 1
        if not clutter and len(rows["points"]) > n_iso:  # trim the isolated block exactly
            for lst in rows.values():
                del lst[n_iso:]
    return _finish(rows, job.n_pairs)


def _cell_views(base, rng: np.random.Generator, n_views: int) -> list:
    """The cell camera plus ``n_views - 1`` perturbed copies (+-6 cm position, +-3 cm look-at)."""
    import dataclasses

    views = [base]
    for _ in range(n_views - 1):
        pos = np.add(base.position, np.r_[rng.uniform(-0.06, 0.06, 2), rng.uniform(-0.05, 0.05)])
        tgt = np.add(base.look_at, np.r_[rng.uniform(-0.03, 0.03, 2), 0.0])
        views.append(dataclasses.replace(base, position=tuple(pos), look_at=tuple(tgt)))
    return views


def backproject(depth: np.ndarray, mask: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Points (N, 3) in the optical frame [m] of the finite-depth pixels of ``mask`` (H, W)."""
    v, u = np.nonzero(mask & np.isfinite(depth))
    z = depth[v, u].astype(np.float64)
    return np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)


def cell_shard(job, cfg, ids: list[int]) -> dict[str, np.ndarray]:
    """Pairs from the PyBullet cell: objects of ``cfg.object_set`` dropped into the source bin
    (physics), six near-top-down views, masks from the instance segmentation, GT SQ from
    ``ObjectSpec.gt_superquadric`` (exact for SQ objects, fitted to the full mesh otherwise)."""
    try:
        from rgbsq.sim.cell import Cell
        from rgbsq.sim.config import CellConfig
        from rgbsq.sim.objects import get_object_set
    except ImportError as exc:
        raise MissingResourceError(
            f"the PyBullet cell (rgbsq.sim.cell) is not available ({exc}); use --source synth"
        ) from exc
    from rgbsq.fitting.dataset import fps_fixed

    rng = np.random.default_rng(job.seed)
    objects = get_object_set(cfg.object_set)
    specs = [objects[i] for i in ids]  # only this split's objects can appear
    name_to_id = {objects[i].name: i for i in ids}
    cell = Cell(CellConfig(robot="off"))
    floor_z = float(cell.config.source_bin.T_world_bin[2, 3])
    rows = _empty_lists()
    n_iso = round(cfg.isolated_fraction * job.n_pairs)
    scene_i = 0
    try:
        while len(rows["points"]) < job.n_pairs:
            clutter = len(rows["points"]) >= n_iso
            lo, hi = cfg.clutter_objects
            n_obj = int(rng.integers(lo, hi + 1)) if clutter else 1
            cell.reset_scene(int(rng.integers(2**31)), specs, n_obj)
            gts = cell.gt_superquadrics_world()
            for v, cam in enumerate(_cell_views(cell.config.camera, rng, cfg.n_views)):
                frame = cell.render_from(cam)
                T_cw = np.linalg.inv(frame.T_world_camera)
                floor = floor_in_camera(frame.T_world_camera, floor_z)
                for inst in cell.instances():
                    pts = backproject(frame.depth, frame.segmentation == inst.id, frame.K)
                    if len(pts) < cfg.min_points:
                        continue
                    gt = gts[inst.id].transformed(T_cw)
                    rows["points"].append(fps_fixed(pts, cfg.n_points, rng))
                    rows["scales"].append(gt.scales)
                    rows["shapes"].append(gt.shapes)
                    rows["rotation"].append(gt.rotation)
                    rows["translation"].append(gt.translation)
                    rows["object_id"].append(name_to_id[inst.spec_name])
                    rows["n_raw"].append(len(pts))
                    rows["clutter"].append(clutter)
                    rows["scene"].append(scene_i)
                    rows["view"].append(v)
                    rows["floor"].append(floor)
            scene_i += 1
            if not clutter and len(rows["points"]) > n_iso:
                for lst in rows.values():
                    del lst[n_iso:]
    finally:
        cell.close()
    return _finish(rows, job.n_pairs)
