"""``rgbsq bench fit``: per-instance latency of the fitting stages on 10-instance scenes.

Scenes are pure-SQ ray-cast scenes of unseen (test-split) objects, 10 objects each, top-down
view, with 1 mm noise; every fit is given the scene's floor plane, as in the cell. Stages
(per instance, in ms; median and 95th percentile over instances):

- ``preprocess``: validation + support plane + outlier removal + FPS;
- ``network_b1``: the network on one instance at a time (batch 1);
- ``network_batched``: one network call on all instances of the scene, divided by their count;
- ``icp``, ``refine``: post-processing of the ``full`` method, wall time of each instance's
  call (with ``FitterConfig.refine_workers`` > 1 another instance is refined beside it, so
  these read longer than on an idle core);
- ``full``: the whole ``full`` pipeline on the scene divided by its instance count (the
  figure a scene's caller waits for);
- ``optim_only``: the optimisation-only fitter per instance (fewer instances: it is slow).

``total_ms`` is the median per-instance time of ``full`` (target <= 150 ms in a 10-instance scene).
"""

from __future__ import annotations

import time

import numpy as np

from rgbsq.fitting.pipeline import FitterConfig, SceneFitter


def bench_scenes(
    n_scenes: int, n_objects: int = 10, seed: int = 77
) -> list[tuple[list[np.ndarray], np.ndarray]]:
    """``n_scenes`` of (instance clouds (camera frame, [m]), up to ``n_objects``; the floor
    plane (4,) in the camera frame, :func:`rgbsq.fitting.dataset_sources.floor_in_camera`)."""
    from rgbsq.fitting import dataset_synth as ds
    from rgbsq.fitting.dataset import DatasetConfig, split_object_ids
    from rgbsq.fitting.dataset_sources import floor_in_camera

    cfg = DatasetConfig()
    cat = ds.make_catalogue(cfg.n_catalogue, seed=cfg.seed + 1234)
    ids = np.asarray(split_object_ids(cfg.n_catalogue, cfg.test_fraction, cfg.seed)["test"])
    rng = np.random.default_rng(seed)
    scenes = []
    while len(scenes) < n_scenes:
        objs = ds.random_scene(rng, cat, ids, n_objects + 2)
        T_world_camera = ds.view_poses(rng, 1)[0]
        clouds = ds.render_partial_clouds(objs, T_world_camera, cfg.min_points)
        if len(clouds) >= n_objects:
            pts = list(clouds.values())[:n_objects]
            noisy = [p + rng.normal(size=p.shape) * 1e-3 for p in pts]
            scenes.append((noisy, floor_in_camera(T_world_camera, 0.0)))
    return scenes


def _stats(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {
        "median_ms": round(float(np.median(v)), 2),
        "p95_ms": round(float(np.percentile(v, 95)), 2),
        "n": len(v),
    }


def run_bench(
    n_scenes: int = 5,
    checkpoint_dir: str | None = None,
    n_optim: int = 10,
    refine_workers: int | None = None,
    second_look_deg: float | None = None,
) -> dict:
    """Run the benchmark; returns the ``--json`` dict (``refine_workers``,
    ``second_look_deg``: the full method's :class:`FitterConfig` values, None for its
    defaults; echoed in the result)."""
    scenes = bench_scenes(n_scenes)
    options = {} if refine_workers is None else {"refine_workers": refine_workers}
    if second_look_deg is not None:
        options["second_look_deg"] = second_look_deg
    full = SceneFitter(FitterConfig(method="full", checkpoint_dir=checkpoint_dir, **options))
    net_only = SceneFitter(FitterConfig(method="no_post", checkpoint_dir=checkpoint_dir))
    optim = SceneFitter(FitterConfig(method="optim_only", checkpoint_dir=checkpoint_dir))
    stages: dict[str, list[float]] = {
        k: [] for k in ("preprocess", "network_b1", "network_batched", "icp", "refine", "full")
    }
    stages["optim_only"] = []
    full.fit_instances([(0, scenes[0][0][0], None)], floor=scenes[0][1])  # warm-up (imports)
    for scene, floor in scenes:
        inst = [(i, p, None) for i, p in enumerate(scene)]
        t0 = time.perf_counter()
        fits = full.fit_instances(inst, floor=floor)
        per = 1e3 * (time.perf_counter() - t0) / len(inst)
        stages["full"] += [per] * len(inst)
        for f in fits:
            for k in ("preprocess", "network", "icp", "refine"):
                if k in f.timings_ms:
                    stages["network_batched" if k == "network" else k].append(f.timings_ms[k])
        for i, p in enumerate(scene):  # batch-1 network latency on the same instances
            fits1 = net_only.fit_instances([(i, p, None)])
            if "network" in fits1[0].timings_ms:
                stages["network_b1"].append(fits1[0].timings_ms["network"])
    for p, floor in [(p, floor) for scene, floor in scenes for p in scene][:n_optim]:
        f = optim.fit_instances([(0, p, None)], floor=floor)[0]
        if "optim" in f.timings_ms:
            stages["optim_only"].append(f.timings_ms["optim"] + f.timings_ms.get("preprocess", 0))
    out = {"stages": {k: _stats(v) for k, v in stages.items() if v}}
    out["total_ms"] = out["stages"]["full"]["median_ms"]
    out["instances_per_scene"] = len(scenes[0][0])
    out["n_scenes"] = len(scenes)
    out["threads"] = full.config.threads
    out["refine_workers"] = full.config.refine_workers
    out["second_look_deg"] = full.config.second_look_deg
    return out
