"""PCD-SQ pair dataset: sharded .npz writer (parallel, resumable, atomic) and in-memory reader.

Layout of a dataset directory::

    manifest.json                  written atomically after every finished shard
    train/shard_00000.npz ...      one file per work unit (deterministic seed per shard)
    test/shard_00000.npz ...

Each shard holds M pairs: ``points`` (M, P, 3) float32 partial cloud in the camera optical frame
[m] (FPS to P points, padded by repetition when fewer were visible; ``n_raw`` keeps the true
count), the ground-truth SQ in the same frame (``scales`` (M, 3) [m], ``shapes`` (M, 2),
``rotation`` (M, 3, 3) R_camera_sq, ``translation`` (M, 3) [m]), ``object_id`` (M,), ``clutter``
(M,) (True when other objects were in the scene), ``scene``/``view`` indices and ``floor`` (M, 4)
float32, the plane the objects rest on in the camera frame: a point p lies ``floor[:3] · p +
floor[3]`` [m] above it (shards written before it existed load as NaN: unknown).

Train and test splits are disjoint by object identity: the catalogue is split once (seeded) and
scenes of a split only contain that split's objects.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rgbsq.errors import ConfigError, MissingResourceError

#: how a synthetic scene's clutter is placed (:func:`rgbsq.fitting.dataset_synth.random_scene`)
PLACEMENTS = ("stacked", "overlapping")

ARRAY_KEYS = (
    "points",
    "scales",
    "shapes",
    "rotation",
    "translation",
    "object_id",
    "n_raw",
    "clutter",
    "scene",
    "view",
    "floor",
)


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate. ``pairs_per_shard`` pairs per file; counts are per split."""

    source: str = "synth"  # "synth" (pure SQ, ray-cast) or "cell" (PyBullet cell)
    object_set: str = "builtin"  # cell source only: rgbsq.sim.objects.get_object_set name
    n_train: int = 36000
    n_test: int = 2000
    pairs_per_shard: int = 500
    n_points: int = 1024
    n_views: int = 6
    min_points: int = 50
    n_catalogue: int = 500
    test_fraction: float = 0.2
    isolated_fraction: float = 0.5  # share of pairs from single-object scenes
    clutter_objects: tuple[int, int] = (4, 10)
    # synth source: "stacked" (no two objects overlap) or "overlapping" (the committed
    # checkpoints' data); see rgbsq.fitting.dataset_synth.random_scene
    placement: str = "stacked"
    seed: int = 0  # object catalogue + split + scenes
    scene_seed: int = 0  # != 0: other scenes of the same objects and split (evaluation sets)

    def __post_init__(self) -> None:
        if self.source not in ("synth", "cell"):
            raise ConfigError(f"source must be 'synth' or 'cell', got {self.source!r}")
        if not 0.0 < self.test_fraction < 1.0:
            raise ConfigError(f"test_fraction must be in (0, 1), got {self.test_fraction}")
        if self.placement not in PLACEMENTS:
            raise ConfigError(f"placement must be one of {PLACEMENTS}, got {self.placement!r}")
        if self.pairs_per_shard < 1 or self.n_points < 8:
            raise ConfigError("pairs_per_shard must be >= 1 and n_points >= 8")


def split_object_ids(n_objects: int, test_fraction: float, seed: int) -> dict[str, list[int]]:
    """Seeded partition of object ids 0..n-1 into disjoint train / test lists."""
    perm = np.random.default_rng(seed + 7919).permutation(n_objects)
    n_test = max(1, round(test_fraction * n_objects))
    return {"train": sorted(perm[n_test:].tolist()), "test": sorted(perm[:n_test].tolist())}


def fps_fixed(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Farthest-point sample (Open3D) to exactly ``n`` points; pads by repetition if fewer."""
    if len(points) > 3 * n:  # pixel-dense clouds: thin at random first (FPS is O(N n))
        points = points[rng.choice(len(points), 3 * n, replace=False)]
    if len(points) > n:
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
        out = np.asarray(pc.farthest_point_down_sample(n).points)
        if len(out) == n:
            return out
        points = out
    extra = rng.integers(0, len(points), n - len(points))
    return np.concatenate([points, points[extra]], axis=0)


def _atomic_write_json(path: Path, data: dict) -> None:
    # one temporary per process: readers that find nothing to do may run side by side
    tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _n_objects(cfg: DatasetConfig) -> int:
    """Catalogue size: the synthetic catalogue, or the cell's object set."""
    if cfg.source == "synth":
        return cfg.n_catalogue
    from rgbsq.sim.objects import get_object_set

    return len(get_object_set(cfg.object_set))


#: what a manifest written before a config key existed means by leaving it out
_LEGACY_KEYS = {"placement": "overlapping"}


def _json_config(cfg: DatasetConfig) -> dict:
    d = asdict(cfg)
    d["clutter_objects"] = list(cfg.clutter_objects)
    return d


@dataclass(frozen=True)
class ShardJob:
    split: str
    index: int
    seed: int
    n_pairs: int
    path: str


ShardFn = Callable[[ShardJob, DatasetConfig, list[int]], dict[str, np.ndarray]]


def _source_fn(cfg: DatasetConfig) -> ShardFn:
    if cfg.source == "synth":
        from rgbsq.fitting.dataset_sources import synth_shard

        return synth_shard
    from rgbsq.fitting.dataset_sources import cell_shard

    return cell_shard


def _run_job(args: tuple[ShardJob, DatasetConfig, list[int]]) -> tuple[ShardJob, int, float]:
    job, cfg, ids = args
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    arrays = _source_fn(cfg)(job, cfg, ids)
    _atomic_savez(Path(job.path), arrays)
    return job, len(arrays["points"]), time.perf_counter() - t0


def _shard_ok(path: Path) -> int | None:
    try:
        with np.load(path) as z:
            return len(z["points"])
    except (OSError, ValueError, KeyError):
        return None


def generate(
    out_dir: str | Path,
    cfg: DatasetConfig,
    workers: int = 2,
    progress: bool = True,
    max_shards: int | None = None,
) -> dict:
    """Generate (or resume) the dataset under ``out_dir``; returns the manifest dict.

    Finished shards (listed in the manifest or present and readable) are skipped, so an
    interrupted run continues where it stopped. ``max_shards`` stops after that many new
    shards (for tests). A changed config in an existing directory raises :class:`ConfigError`.
    """
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    man_path = out / "manifest.json"
    ids = split_object_ids(_n_objects(cfg), cfg.test_fraction, cfg.seed)
    cfg_dict = _json_config(cfg)
    if man_path.exists():
        manifest = json.loads(man_path.read_text())
        # keys added to DatasetConfig later take their defaults in older manifests, except
        # the placement: datasets written before it existed are "overlapping"
        old = {**_json_config(DatasetConfig()), **_LEGACY_KEYS, **manifest["config"]}
        if old != cfg_dict:
            raise ConfigError(
                f"{out} holds a dataset with config {old}, asked for {cfg_dict}; "
                "use another directory"
            )
    else:
        manifest = {"version": 1, "config": cfg_dict, "object_ids": ids, "shards": {}}
    n_listed = len(manifest["shards"])
    jobs = []
    for split, total, base in (("train", cfg.n_train, 0), ("test", cfg.n_test, 1_000_000)):
        (out / split).mkdir(exist_ok=True)
        n_shards = -(-total // cfg.pairs_per_shard) if total > 0 else 0
        for i in range(n_shards):
            n = min(cfg.pairs_per_shard, total - i * cfg.pairs_per_shard)
            rel = f"{split}/shard_{i:05d}.npz"
            if rel in manifest["shards"]:
                continue
            done = _shard_ok(out / rel)
            if done is not None:
                manifest["shards"][rel] = {"split": split, "n_pairs": done}
                continue
            seed = cfg.seed * 10_000_019 + cfg.scene_seed * 100_000_007 + base + i
            jobs.append(ShardJob(split, i, seed, n, str(out / rel)))
    if max_shards is not None:
        jobs = jobs[:max_shards]
    if not jobs and man_path.exists() and len(manifest["shards"]) == n_listed:
        return manifest  # complete: read only (parallel evaluation workers load it at once)
    _atomic_write_json(man_path, manifest)
    t0 = time.perf_counter()
    bar = tqdm(total=len(jobs), desc="dataset shards", disable=not progress, unit="shard")
    args = [(j, cfg, ids[j.split]) for j in jobs]
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            results = pool.imap_unordered(_run_job, args)
            for job, n, _dt in results:
                _record(manifest, man_path, out, job, n)
                bar.update(1)
    else:
        for a in args:
            job, n, _dt = _run_job(a)
            _record(manifest, man_path, out, job, n)
            bar.update(1)
    bar.close()
    wall = time.perf_counter() - t0
    manifest.setdefault("runs", []).append({"new_shards": len(jobs), "wall_s": round(wall, 2)})
    _atomic_write_json(man_path, manifest)
    return manifest


def _record(manifest: dict, man_path: Path, out: Path, job: ShardJob, n: int) -> None:
    rel = str(Path(job.path).relative_to(out))
    manifest["shards"][rel] = {"split": job.split, "n_pairs": n}
    _atomic_write_json(man_path, manifest)


@dataclass(frozen=True)
class PairArrays:
    """All pairs of one split in memory (see the module docstring for the fields)."""

    points: np.ndarray
    scales: np.ndarray
    shapes: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    object_id: np.ndarray
    n_raw: np.ndarray
    clutter: np.ndarray
    scene: np.ndarray
    view: np.ndarray
    floor: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, index: np.ndarray) -> PairArrays:
        return PairArrays(**{k: getattr(self, k)[index] for k in ARRAY_KEYS})


def load_split(root: str | Path, split: str) -> PairArrays:
    """Concatenate every shard of ``split`` listed in ``root``/manifest.json."""
    root = Path(root)
    man_path = root / "manifest.json"
    if not man_path.exists():
        raise MissingResourceError(
            f"no dataset at {root} (manifest.json missing); run `rgbsq dataset generate`"
        )
    manifest = json.loads(man_path.read_text())
    files = sorted(k for k, v in manifest["shards"].items() if v["split"] == split)
    if not files:
        raise MissingResourceError(f"dataset {root} has no shards for split {split!r}")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ARRAY_KEYS}
    for rel in files:
        with np.load(root / rel) as z:
            for k in ARRAY_KEYS:
                if k == "floor" and k not in z:  # written before the floor was stored
                    parts[k].append(np.full((len(z["points"]), 4), np.nan, dtype=np.float32))
                else:
                    parts[k].append(z[k])
    return PairArrays(**{k: np.concatenate(v) for k, v in parts.items()})
